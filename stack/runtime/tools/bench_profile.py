"""Where a whole trial's wall time goes: cProfile of simulated trials, summed per pipeline stage.

``profile_trials`` runs each (prediction, v_max) drive of the real-time-factor bench
(stack/runtime/tools/bench/realtime.py: s_bend:10011, budget latencies) once unprofiled (to build
solvers and load models, as a batch worker has) and once under cProfile, and reports per stage
the cumulative time of the functions that implement it (``STAGES``), its calls and its share of
the loop. Stages nest (the DT solve is part of the control cycle), so shares do not add up to
100 %; ``other`` is the loop minus the top-level stages. cProfile's overhead inflates Python-heavy
stages (the tracker, the recorder) more than the C++ solver calls, so the unprofiled real-time
factor is reported beside it.
"""

from __future__ import annotations

import cProfile
import json
import pstats
import time
from dataclasses import dataclass
from pathlib import Path

from stack.core.config import StackConfig

STAGES: dict[str, tuple[tuple[str, str], ...]] = {  # stage -> (file suffix, function) entry points
    "loop": (("stack/runtime/loop.py", "_run"),),
    "sense (render + filter + map)": (("stack/runtime/simulated.py", "sense"),),
    "  depth_render": (("stack/sim/depth_camera.py", "render"),),
    "  depth_filter": (("stack/perception/depth_filter.py", "filter_depth"),),
    "  map_integrate": (("stack/perception/mapper.py", "integrate"),),
    "  map_publish": (("stack/perception/mapper.py", "publish"),),
    "predict": (("stack/runtime/loop.py", "_predict"),),
    "control_cycle (5 Hz)": (("stack/runtime/control_cycle.py", "run"),),
    "  plan (clearance + RRT + smoothing + horizon)": (("stack/planning/planner.py", "plan"),),
    "    clearance_field": (("stack/planning/clearance.py", "build_clearance"),),
    "    rrt": (("stack/planning/rrt.py", "solve_rrt"),),
    "    smooth (prune + G2CBS)": (("stack/planning/prune.py", "prune"), ("stack/planning/g2cbs.py", "smooth")),
    "  dt_solve (all DT solver calls)": (("stack/control/transcription.py", "solve"),),
    "    dt_solver_call (CasADi / Fatrop)": (("stack/control/transcription.py", "_solve_from"),),
    "  tvlqr": (("stack/control/tvlqr.py", "tvlqr"),),
    "track (50 Hz tracker + metrics)": (("stack/runtime/loop.py", "_track"),),
    "physics (200 Hz single-track)": (("stack/runtime/simulated.py", "advance"),),
}
TOP_LEVEL = ("sense (render + filter + map)", "predict", "control_cycle (5 Hz)", "track (50 Hz tracker + metrics)",
             "physics (200 Hz single-track)")


@dataclass(frozen=True, slots=True)
class StageShare:
    """Cumulative wall time of one stage in a profiled trial."""

    seconds: float
    calls: int
    share: float  # of the loop's time


def stage_times(stats: pstats.Stats) -> dict[str, StageShare]:
    """Per stage of ``STAGES``: cumulative seconds, primitive calls, share of the loop."""
    raw = stats.stats  # type: ignore[attr-defined]  # {(file, line, name): (cc, nc, tt, ct, callers)}
    found: dict[str, tuple[float, int]] = {}
    for stage, entries in STAGES.items():
        sec, calls = 0.0, 0
        for (file, _line, name), (cc, _nc, _tt, ct, _callers) in raw.items():
            if any(file.endswith(suffix) and name == fn for suffix, fn in entries):
                sec, calls = sec + ct, calls + cc
        found[stage] = (sec, calls)
    loop = found["loop"][0] or 1.0
    out = {k: StageShare(s, c, s / loop) for k, (s, c) in found.items()}
    rest = loop - sum(found[k][0] for k in TOP_LEVEL)
    out["other (loop bookkeeping, recorder, stage queues)"] = StageShare(rest, 0, rest / loop)
    return out


def top_functions(stats: pstats.Stats, n: int = 15) -> list[dict[str, object]]:
    """The ``n`` functions with the most time of their own (tottime), for the raw numbers."""
    raw = stats.stats  # type: ignore[attr-defined]
    rows = sorted(raw.items(), key=lambda kv: -kv[1][2])[:n]
    return [{"function": f"{file.split('site-packages/')[-1].split('/work/')[-1]}:{line}({name})",
             "calls": cc, "tottime_s": round(tt, 4), "cumtime_s": round(ct, 4)}
            for (file, line, name), (cc, _nc, tt, ct, _callers) in rows]


def profile_trials(modes: tuple[str, ...] = ("none", "zero-shot"), speeds: tuple[float, ...] = (3.0, 4.0),
                   base_config: StackConfig | None = None) -> dict[str, dict[str, object]]:
    """Profile one trial per (mode, speed); JSON-ready per-stage times and the top functions."""
    from stack.runtime.tools.bench.realtime import drive_spec
    from stack.runtime.trial import run_trial

    out: dict[str, dict[str, object]] = {}
    for mode in modes:
        for v in speeds:
            spec = drive_spec(mode, v)
            plain = run_trial(spec, base_config=base_config)  # builds the solvers and loads the model, unprofiled
            profiler = cProfile.Profile()
            t0 = time.perf_counter()
            profiler.enable()
            result = run_trial(spec, base_config=base_config)
            profiler.disable()
            wall = time.perf_counter() - t0
            stats = pstats.Stats(profiler)
            m = result.metrics
            out[f"{mode}_{v:g}mps"] = {
                "outcome": result.outcome.value, "simulated_s": round(m.duration_s, 3),
                "profiled_wall_s": round(wall, 3),
                "realtime_factor_unprofiled": round(plain.metrics.realtime_factor, 2),
                "replans": m.replans, "dt_solves": m.dt_solves, "dt_failures": m.dt_failures,
                "stages": {k: {"s": round(v.seconds, 4), "calls": v.calls, "share": round(v.share, 4)}
                           for k, v in stage_times(stats).items()},
                "top_self_time": top_functions(stats),
            }
    return out


def write_profile(out_dir: Path, doc: dict[str, dict[str, object]]) -> None:
    """DIR/profile.json (the raw numbers) and DIR/profile.md (one table: seconds and share per stage)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "profile.json").write_text(json.dumps(doc, indent=2) + "\n")
    runs = list(doc)
    lines = ["| stage | " + " | ".join(runs) + " |", "|---" * (len(runs) + 1) + "|"]
    stages = list(next(iter(doc.values()))["stages"]) if doc else []  # type: ignore[call-overload]
    for stage in stages:
        cells = []
        for run in runs:
            entry = doc[run]["stages"][stage]  # type: ignore[index]
            cells.append(f"{entry['s']:.2f} s ({entry['share']:.0%})")
        level = (len(stage) - len(stage.lstrip())) // 2  # a part of the stage above it
        lines.append(f"| {'↳ ' * level}{stage.strip()} | " + " | ".join(cells) + " |")
    head = ["| run | outcome | simulated [s] | profiled wall [s] | real-time factor unprofiled | DT solves (failed) |",
            "|---|---|---|---|---|---|"]
    for run in runs:
        d = doc[run]
        head.append(f"| {run} | {d['outcome']} | {d['simulated_s']} | {d['profiled_wall_s']} | "
                    f"{d['realtime_factor_unprofiled']} | {d['dt_solves']} ({d['dt_failures']}) |")
    (out_dir / "profile.md").write_text("\n".join(head + [""] + lines) + "\n")
