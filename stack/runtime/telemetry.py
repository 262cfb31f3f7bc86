"""Compact, replayable trial logs: JSON lines, one record per event, flushed as it goes.

Records (``kind``): ``header`` (trial spec, world, configs), ``poses`` (a batch of 50 Hz states,
the simulator's truth or the car's estimate, and commands), ``map`` / ``prediction`` (grids at
their update rate, PNG-compressed), ``plan`` (each replan's RRT path, smoothed path and DT
trajectory), ``event`` and ``result``; stack/runtime/recorder.py writes them. A field holding an
OccupancyGrid is written as ``encode_grid``'s dict.
A crash leaves every record written so far readable: nothing before the last flush is lost.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np

from stack.core import OccupancyGrid, Pose2D

# The header's ``schema_version``: bump it when a record's fields change meaning (docs/log_format.md).
LOG_SCHEMA_VERSION = 1


def encode_grid(grid: OccupancyGrid) -> dict[str, Any]:
    """An OccupancyGrid as a JSON-able dict with a lossless PNG of its codes."""
    img = (grid.data.astype(np.int16) + 1).astype(np.uint8)  # -1..100 -> 0..101
    ok, png = cv2.imencode(".png", img)
    if not ok:
        raise RuntimeError("PNG encoding of an occupancy grid failed")
    o = grid.origin
    return {"resolution": grid.resolution, "origin": [o.x, o.y, o.yaw],
            "png": base64.b64encode(png.tobytes()).decode("ascii")}


def decode_grid(d: dict[str, Any]) -> OccupancyGrid:
    """Inverse of ``encode_grid``."""
    buf = np.frombuffer(base64.b64decode(d["png"]), dtype=np.uint8)
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError("the grid's PNG does not decode")
    data = (img.astype(np.int16) - 1).astype(np.int8)
    x, y, yaw = d["origin"]
    return OccupancyGrid(data, float(d["resolution"]), Pose2D(x, y, yaw))


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, OccupancyGrid):  # encoded where the record is written (a writer thread on the car)
        return encode_grid(obj)
    if isinstance(obj, np.ndarray):
        return np.round(obj.astype(np.float64), 4).tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


class TelemetryWriter:
    """Appends records to a JSON-lines log; ``flush`` makes them durable."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f: IO[str] = self.path.open("w", encoding="utf-8")

    def write(self, kind: str, t: float, **fields: Any) -> None:
        rec = {"kind": kind, "t": round(t, 4), **fields}
        self._f.write(json.dumps(rec, default=_jsonable, separators=(",", ":")) + "\n")

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> TelemetryWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_records(path: str | Path) -> Iterator[dict[str, Any]]:
    """Every complete record of a log; a torn last line (crash mid-write) is skipped."""
    with Path(path).open(encoding="utf-8") as f:
        for line in f:
            try:
                yield json.loads(line)
            except json.JSONDecodeError:
                return
