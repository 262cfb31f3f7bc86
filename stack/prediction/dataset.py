"""Self-supervised prediction datasets on disk (paper Sec. IV-A-4): shards and a manifest.

A dataset directory holds ``manifest.json`` and shards ``shard-NNNNN.npz`` (compressed; arrays
``inputs`` (N, 120, 120) and ``targets`` (N, 150, 150) of int8 ROS codes). Each sample is the
observed 6 m window around the robot at one map update and the 7.5 m window of the robot's own
final map (after the whole route was explored) around the same pose: no hand labels.

Manifest (JSON)::

    {"format": "prednav-dataset/1", "input_cells": 120, "output_cells": 150, "resolution_m": 0.05,
     "shards": [{"file": "shard-00000.npz", "world": "l_turn:3", "n": 57, "sha256": "..."}],
     "samples": [{"world": "l_turn:3", "seed": 3, "pose": [x, y, yaw], "time_s": 4.2,
                  "shard": "shard-00000.npz", "index": 0}]}

``dataset_hash`` digests the manifest's shard hashes and sample records, so a checkpoint can
name exactly the data it was trained on.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stack.core import ConfigError, ModelError
from stack.prediction.encoding import CLASS_NAMES, codes_to_classes

FORMAT = "prednav-dataset/1"
MANIFEST = "manifest.json"


@dataclass(frozen=True, slots=True)
class SampleRecord:
    """Where and when one training pair was recorded."""

    world: str  # world spec, e.g. "l_turn:3"
    seed: int  # the world's seed (generator seed or start/goal seed of a map)
    pose: tuple[float, float, float]  # robot x, y [m], yaw [rad] in the world frame
    time_s: float  # drive time of the map update [s]


def write_shard(out_dir: Path, index: int, inputs: NDArray[np.int8], targets: NDArray[np.int8]) -> tuple[str, str]:
    """Write shard ``index``; returns (file name, sha256 of the file)."""
    if inputs.dtype != np.int8 or targets.dtype != np.int8 or len(inputs) != len(targets):
        raise ConfigError("write_shard: inputs and targets must be int8 arrays of the same length")
    name = f"shard-{index:05d}.npz"
    path = out_dir / name
    np.savez_compressed(path, inputs=inputs, targets=targets)
    return name, file_sha256(path)


def write_manifest(out_dir: Path, shards: list[dict[str, Any]], samples: list[dict[str, Any]],
                   input_cells: int, output_cells: int, resolution_m: float, extra: dict[str, Any]) -> Path:
    """Write ``manifest.json`` for the shards already in ``out_dir``."""
    doc = {"format": FORMAT, "input_cells": input_cells, "output_cells": output_cells,
           "resolution_m": resolution_m, **extra, "shards": shards, "samples": samples}
    path = out_dir / MANIFEST
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def read_manifest(data_dir: Path) -> dict[str, Any]:
    """The manifest of ``data_dir``; ConfigError when it is missing or not a prednav dataset."""
    path = Path(data_dir) / MANIFEST
    if not path.is_file():
        raise ConfigError(f"{data_dir}: no {MANIFEST} (is this a `prednav collect` output directory?)")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None
    if doc.get("format") != FORMAT:
        raise ConfigError(f"{path}: format {doc.get('format')!r}, expected {FORMAT!r}")
    return doc


def dataset_hash(manifest: dict[str, Any]) -> str:
    """sha256 over the shard hashes and the sample records of a manifest."""
    h = hashlib.sha256()
    for s in manifest["shards"]:
        h.update(f"{s['file']}:{s['sha256']}\n".encode())
    h.update(json.dumps(manifest["samples"], sort_keys=True).encode())
    return h.hexdigest()


class WindowDataset:
    """Every (input, target) pair of one or more dataset directories, held in memory as classes."""

    def __init__(self, data_dirs: Sequence[Path]) -> None:
        if not data_dirs:
            raise ConfigError("WindowDataset: no data directories given")
        ins: list[NDArray[np.uint8]] = []
        tgs: list[NDArray[np.uint8]] = []
        self.manifests: list[dict[str, Any]] = []
        self.records: list[SampleRecord] = []
        for d in data_dirs:
            m = read_manifest(Path(d))
            self.manifests.append(m)
            for s in m["shards"]:
                path = Path(d) / s["file"]
                if file_sha256(path) != s["sha256"]:
                    raise ModelError(f"{path}: sha256 differs from the manifest (shard changed or corrupt)")
                with np.load(path) as z:
                    ins.append(codes_to_classes(z["inputs"]))
                    tgs.append(codes_to_classes(z["targets"]))
            self.records += [SampleRecord(r["world"], int(r["seed"]), tuple(r["pose"]), float(r["time_s"]))
                             for r in m["samples"]]
        self.inputs = np.concatenate(ins) if ins else np.zeros((0, 120, 120), np.uint8)  # (N, 120, 120) classes
        self.targets = np.concatenate(tgs) if tgs else np.zeros((0, 150, 150), np.uint8)  # (N, 150, 150) classes
        if len(self.inputs) != len(self.records):
            raise ConfigError(f"dataset: {len(self.inputs)} shard samples but {len(self.records)} manifest records")

    def __len__(self) -> int:
        return len(self.inputs)

    def class_counts(self) -> NDArray[np.float64]:
        """(3,) mean number of target cells per window of each class (occupied, free, unknown)."""
        counts = np.bincount(self.targets.ravel(), minlength=3)[:3].astype(np.float64)
        return counts / max(len(self), 1)

    def summary(self) -> dict[str, Any]:
        """Sizes, worlds and target class shares, for checkpoints and model cards."""
        counts = self.class_counts()
        shares = counts / max(counts.sum(), 1.0)
        return {
            "samples": len(self),
            "worlds": sorted({r.world for r in self.records}),
            "target_shares": {n: round(float(s), 4) for n, s in zip(CLASS_NAMES, shares, strict=True)},
            "hash": combined_hash(self.manifests),
        }


def combined_hash(manifests: Sequence[dict[str, Any]]) -> str:
    """One hash for several datasets (the hash itself for one)."""
    hashes = [dataset_hash(m) for m in manifests]
    if len(hashes) == 1:
        return hashes[0]
    return hashlib.sha256("\n".join(hashes).encode()).hexdigest()


def file_sha256(path: Path) -> str:
    """sha256 of a file's bytes (shards here, checkpoints in checkpoint.py)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
