"""The trial profile (stack/runtime/tools/bench_profile.py) and the DT part of the bench's drive replay."""

from __future__ import annotations

import cProfile
import json
import pstats
from pathlib import Path

import pytest

from stack.runtime.missions import MissionWorld, TrialSpec
from stack.runtime.tools.bench_profile import TOP_LEVEL, stage_times, write_profile
from stack.runtime.trial import run_trial

SHORT = TrialSpec(world=MissionWorld(generator="straight", seed=10000), v_max=3.0, timeout_s=3.0, latency="budget")


def test_stage_times_attribute_a_trial_to_its_stages(tmp_path: Path) -> None:
    run_trial(SHORT)  # solver built outside the profile, as in profile_trials
    profiler = cProfile.Profile()
    profiler.enable()
    result = run_trial(SHORT)
    profiler.disable()
    stages = stage_times(pstats.Stats(profiler))
    assert stages["loop"].share == pytest.approx(1.0)
    # one control-cycle call per replan, one DT solve call per solver call the metrics counted
    assert stages["control_cycle (5 Hz)"].calls == result.metrics.replans
    assert stages["  dt_solve (all DT solver calls)"].calls == result.metrics.dt_solves
    nested = stages["  dt_solve (all DT solver calls)"].seconds
    assert 0.0 < nested <= stages["control_cycle (5 Hz)"].seconds
    top = sum(stages[k].seconds for k in TOP_LEVEL) + stages["other (loop bookkeeping, recorder, stage queues)"].seconds
    assert top == pytest.approx(stages["loop"].seconds)
    doc = {"straight_3mps": {"outcome": result.outcome.value, "simulated_s": 3.0, "profiled_wall_s": 1.0,
                             "realtime_factor_unprofiled": 5.0, "dt_solves": 1, "dt_failures": 0,
                             "stages": {k: {"s": v.seconds, "calls": v.calls, "share": v.share}
                                        for k, v in stages.items()}}}
    write_profile(tmp_path, doc)
    assert json.loads((tmp_path / "profile.json").read_text()) == doc
    md = (tmp_path / "profile.md").read_text()
    assert "| ↳ dt_solve (all DT solver calls) |" in md and "straight_3mps" in md


def test_the_dt_cycle_case_replays_every_solver_call_of_a_cycle() -> None:
    from stack.runtime.tools.bench.realtime import CASES

    one = CASES["dt_cycle"]()
    results = one()
    assert isinstance(results, list) and 1 <= len(results) <= 2  # the solve, and the retry if it failed
    assert all(hasattr(r, "status") for r in results)
