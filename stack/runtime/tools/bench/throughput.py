"""Batch throughput: how many trials a minute the experiment runner finishes on this machine.

A paired comparison needs >= 100 trials per cell and several cells, so what decides whether a
question can be answered in an afternoon is trials per minute, not one stage's latency. This runs
a Table-I-shaped batch (stack/missions/table1.toml: its worlds, world seeds and timeout, four cells; its
fine-tuned cell, which needs a registry model, replaced by zero-shot at 3 m/s, the same network)
with budget latency through ``run_experiment``, the code ``prednav experiment`` runs, and reports
the wall time, trials per minute, the time a 400-trial batch (4 cells x 100) would take at that
rate, and how busy the workers were (the trials' own loop time over workers x wall time: what
start-up, model loading and the batch's tail leave idle).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from stack.runtime.batch.experiment import run_experiment
from stack.runtime.missions import MISSIONS_DIR, load_experiment, parse_experiment

CASES: dict[str, Callable[[], Callable[[], object]]] = {}  # not a per-call stage: see batch_throughput

CELLS = (("none", 3.0), ("none", 4.0), ("zero-shot", 4.0), ("zero-shot", 3.0))


def batch_throughput(trials_per_cell: int = 10, workers: int = 2,
                     progress: Callable[[dict[str, Any]], None] | None = None, *,
                     cells: Sequence[tuple[str, float]] = CELLS,
                     worlds: Sequence[str] | None = None) -> dict[str, float]:
    """Run ``len(cells) x trials_per_cell`` trials (prediction, v_max per cell; table1.toml's
    worlds unless ``worlds``) on ``workers`` processes, no logs, and return wall_s, trials,
    workers, trials_per_min, projected_400_trials_min, worker_busy_share and successes."""
    table1 = load_experiment(MISSIONS_DIR / "table1.toml")
    spec = parse_experiment({
        "name": "throughput", "trials": trials_per_cell, "seed": 0,
        "world_seed_offset": table1.world_seed_offset, "timeout_s": table1.timeout_s,
        "worlds": list(worlds if worlds is not None else table1.worlds),
        "cells": [{"prediction": p, "v_max": v, "latency": "budget"} for p, v in cells],
    })
    rows: list[dict[str, Any]] = []

    def keep(row: dict[str, Any]) -> None:
        rows.append(row)
        if progress is not None:
            progress(row)

    with tempfile.TemporaryDirectory(prefix="prednav-throughput-") as tmp:
        t0 = time.perf_counter()  # the pool's start-up and the summary's plots count: a user waits for them
        run_experiment(spec, Path(tmp), workers=workers, keep_logs=False, progress=keep)
        wall = time.perf_counter() - t0
    loop_s = sum(r["duration_s"] / r["realtime_factor"] for r in rows
                 if r.get("duration_s") and r.get("realtime_factor"))
    rate = len(rows) / wall * 60.0
    return {
        "wall_s": round(wall, 2), "trials": float(len(rows)), "workers": float(workers),
        "trials_per_min": round(rate, 2),
        "projected_400_trials_min": round(400.0 / rate, 2) if rate > 0 else float("inf"),
        "worker_busy_share": round(loop_s / (wall * workers), 3),
        "successes": float(sum(r.get("outcome") == "success" for r in rows)),
    }
