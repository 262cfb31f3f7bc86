"""Batch throughput: how many trials a minute the experiment runner finishes on this machine.

A paired comparison needs >= 100 trials per cell and several cells, so what decides whether a
question can be answered in an afternoon is trials per minute, not one stage's latency. This runs
a Table-I-shaped batch (stack/missions/table1.toml: its worlds, seeds from 10000, four cells; its
fine-tuned cell, which needs a registry model, replaced by zero-shot at 3 m/s, the same network)
with budget latency through ``run_experiment``, the code ``prednav experiment`` runs, and reports
the wall time, trials per minute, the time a 400-trial batch (4 cells x 100) would take at that
rate, and how busy the workers were (the trials' own loop time over workers x wall time: what
start-up, model loading and the batch's tail leave idle).
"""

from __future__ import annotations

import csv
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stack.runtime.batch.experiment import run_experiment
from stack.runtime.missions import parse_experiment

CASES: dict[str, Callable[[], Callable[[], object]]] = {}  # not a per-call stage: see batch_throughput

CELLS = (("none", 3.0), ("none", 4.0), ("zero-shot", 4.0), ("zero-shot", 3.0))
WORLDS = ["l_turn", "s_bend", "zigzag45", "t_junction", "office"]


def batch_throughput(trials_per_cell: int = 10, workers: int = 2,
                     progress: Callable[[dict[str, Any]], None] | None = None) -> dict[str, float]:
    """Run ``len(CELLS) x trials_per_cell`` trials on ``workers`` processes (no logs) and return
    wall_s, trials, workers, trials_per_min, projected_400_trials_min, worker_busy_share and
    successes."""
    spec = parse_experiment({
        "name": "throughput", "trials": trials_per_cell, "seed": 0, "world_seed_offset": 10000,
        "timeout_s": 60.0, "worlds": WORLDS,
        "cells": [{"prediction": p, "v_max": v, "latency": "budget"} for p, v in CELLS],
    })
    with tempfile.TemporaryDirectory(prefix="prednav-throughput-") as tmp:
        t0 = time.perf_counter()  # the pool's start-up and the summary's plots count: a user waits for them
        run_experiment(spec, Path(tmp), workers=workers, keep_logs=False, progress=progress)
        wall = time.perf_counter() - t0
        with (Path(tmp) / "trials.csv").open(newline="") as f:
            rows = list(csv.DictReader(f))
    n = len(rows)
    loop_s = sum(float(r["duration_s"]) / float(r["realtime_factor"]) for r in rows
                 if r.get("duration_s") and r.get("realtime_factor") and float(r["realtime_factor"]) > 0)
    rate = n / wall * 60.0 if wall > 0 else 0.0
    return {
        "wall_s": round(wall, 2), "trials": float(n), "workers": float(workers),
        "trials_per_min": round(rate, 2),
        "projected_400_trials_min": round(400.0 / rate, 2) if rate > 0 else float("inf"),
        "worker_busy_share": round(loop_s / (wall * workers), 3) if wall > 0 else 0.0,
        "successes": float(sum(r.get("outcome") == "success" for r in rows)),
    }

