"""Trials say why they failed (FailureReason): real trials for each reason the loop can reach cheaply,
and the collision split (known wall / unknown wall) on the map the car planned on."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from stack.core import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, Pose2D
from stack.core.config import StackConfig
from stack.planning.planner import PlanStatus
from stack.runtime.batch.experiment import summarise
from stack.runtime.control_cycle import ControlCycle
from stack.runtime.loop import Controls
from stack.runtime.missions import MissionWorld, TrialSpec, parse_experiment
from stack.runtime.outcome import FailureReason, Outcome
from stack.runtime.predictors import make_predictor
from stack.runtime.simulated import simulated_loop
from stack.runtime.trial import run_trial
from stack.world.generators import generate
from stack.world.map_io import save_map

STRAIGHT = MissionWorld(generator="straight", seed=3)


def test_success_has_no_reason() -> None:
    result = run_trial(TrialSpec(world=STRAIGHT, v_max=3.0, timeout_s=40.0, latency="budget"))
    assert result.outcome is Outcome.SUCCESS and result.reason is None
    assert result.summary()["reason"] is None


def test_stage_error_and_abort(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(self: ControlCycle, *args: object, **kwargs: object) -> None:
        raise RuntimeError("planner exploded")

    with monkeypatch.context() as m:
        m.setattr(ControlCycle, "run", boom)
        result = run_trial(TrialSpec(world=STRAIGHT, timeout_s=4.0, latency="budget"))
    assert result.outcome is Outcome.ERROR and result.reason is FailureReason.STAGE_ERROR
    controls = Controls()
    controls.abort = True
    aborted = run_trial(TrialSpec(world=STRAIGHT, timeout_s=4.0, latency="budget"), controls=controls)
    assert aborted.outcome is Outcome.ABORTED and aborted.reason is FailureReason.ABORTED


def test_timeouts_tell_stuck_from_slow() -> None:
    held = Controls()
    held.estop = True  # plans succeed, the car never moves
    stuck = run_trial(TrialSpec(world=STRAIGHT, timeout_s=11.0, latency="budget"), controls=held)
    assert stuck.outcome is Outcome.TIMEOUT and stuck.reason is FailureReason.STUCK_TIMEOUT
    slow = run_trial(TrialSpec(world=STRAIGHT, v_max=3.0, timeout_s=4.0, latency="budget"))
    assert slow.outcome is Outcome.TIMEOUT and slow.reason is FailureReason.SLOW_TIMEOUT
    assert slow.metrics.path_length_m > 1.0


def _two_rooms(tmp_path: Path) -> Path:
    """Two 3 x 3 m rooms with a solid wall between them: no path from one to the other."""
    data = np.full((60, 130), FREE, np.int8)
    data[:2, :] = data[-2:, :] = OCCUPIED
    data[:, :2] = data[:, -2:] = OCCUPIED
    data[:, 63:67] = OCCUPIED
    save_map(OccupancyGrid(data, 0.05, Pose2D(0.0, 0.0, 0.0)), tmp_path / "rooms.yaml")
    return tmp_path / "rooms.yaml"


def test_planner_failure_without_a_path(tmp_path: Path) -> None:
    world = MissionWorld(map=str(_two_rooms(tmp_path)), start=(1.0, 1.5, 0.0), goal=(5.5, 1.5))
    spec = TrialSpec(world=world, prediction="known-map", timeout_s=120.0, latency="budget",
                     config={"recovery": {"enabled": False}})
    result = run_trial(spec)
    assert result.outcome is Outcome.PLANNER_FAILURE and result.reason is FailureReason.NO_PATH


def _loop_at(observed: OccupancyGrid):  # -> AutonomyLoop
    world = generate("straight", 3)
    cfg = StackConfig()
    loop = simulated_loop(world, v_max=3.0, predictor=make_predictor("none", world.grid, cfg), config=cfg,
                          seed=0, timeout_s=5.0)
    loop.observed = observed
    return loop, loop.platform.truth()


def test_collision_split_by_what_the_planner_knew() -> None:
    world = generate("straight", 3)
    unknown = OccupancyGrid(np.full_like(world.grid.data, UNKNOWN), world.grid.resolution, world.grid.origin)
    loop, truth = _loop_at(unknown)
    assert loop._collision_reason() is FailureReason.COLLISION_UNKNOWN_WALL
    known = unknown.data.copy()
    rows, cols = world.grid.world_to_cell(np.array([[truth.x + 0.3, truth.y + 0.1]]))
    known[rows[0], cols[0]] = OCCUPIED  # a wall cell at the car's nose, on the map it planned on
    loop.observed = OccupancyGrid(known, world.grid.resolution, world.grid.origin)
    assert loop._collision_reason() is FailureReason.COLLISION_KNOWN_WALL
    far = unknown.data.copy()
    rows, cols = world.grid.world_to_cell(np.array([[truth.x + 2.0, truth.y]]))
    far[rows[0], cols[0]] = OCCUPIED  # a known wall 2 m away is not what it hit
    loop.observed = OccupancyGrid(far, world.grid.resolution, world.grid.origin)
    assert loop._collision_reason() is FailureReason.COLLISION_UNKNOWN_WALL


def test_summaries_count_reasons() -> None:
    spec = parse_experiment({"worlds": ["l_turn"], "trials": 3, "cells": [{"prediction": "none"}]})
    rows = [{"cell": 0, "outcome": "success", "reason": None, "time_to_goal_s": 9.0},
            {"cell": 0, "outcome": "planner_failure", "reason": "no_path"},
            {"cell": 0, "outcome": "planner_failure", "reason": "no_path"}]
    (cell,) = summarise(spec, rows)
    assert cell.reasons == {"no_path": 2} and cell.outcomes == {"success": 1, "planner_failure": 2}


def test_planner_failure_after_the_last_manoeuvre() -> None:
    world = generate("straight", 3)
    loop, _ = _loop_at(world.grid)
    assert loop._planner_failure_reason() is FailureReason.NO_PATH  # no cycle yet
    loop.cycle.recoveries = loop.cycle.recoveries_in_row = StackConfig().recovery.max_attempts
    assert loop._planner_failure_reason() is FailureReason.RECOVERY_EXHAUSTED


def test_a_blocked_goal_is_named_even_after_the_last_manoeuvre() -> None:
    # Manoeuvres cannot unblock a goal: a trial that spent them on one is goal_blocked.
    world = generate("straight", 3)
    loop, _ = _loop_at(world.grid)
    loop.cycle.recoveries = loop.cycle.recoveries_in_row = StackConfig().recovery.max_attempts
    loop._last_plan = SimpleNamespace(plan=SimpleNamespace(status=PlanStatus.GOAL_INVALID))  # type: ignore[assignment]
    assert loop._planner_failure_reason() is FailureReason.GOAL_BLOCKED
    loop._last_plan = SimpleNamespace(plan=SimpleNamespace(status=PlanStatus.FAILED))  # type: ignore[assignment]
    assert loop._planner_failure_reason() is FailureReason.RECOVERY_EXHAUSTED
