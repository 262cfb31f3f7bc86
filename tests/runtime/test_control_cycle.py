"""ControlCycle's warm start: a raw path the DT could not follow does not seed the next RRT; each
cycle counts its DT solves and their failures (TrialMetrics.dt_failure_rate)."""

import dataclasses

import numpy as np

from stack.control.transcription import SolveStatus
from stack.core import FREE, OccupancyGrid, Pose2D, State
from stack.core.config import StackConfig
from stack.runtime.control_cycle import ControlCycle


class _FailingSolver:
    """Wraps the real solver and reports every solve as failed (as an infeasible hairpin does)."""

    def __init__(self, inner: object) -> None:
        self.inner = inner

    def solve(self, problem: object, previous: object = None) -> object:
        result = self.inner.solve(problem, previous)
        return dataclasses.replace(result, status=SolveStatus.INFEASIBLE)


def _hall() -> OccupancyGrid:
    return OccupancyGrid.filled((160, 400), FREE, 0.05, Pose2D(-2.0, -4.0, 0.0))  # 20 x 8 m, all free


def test_a_followed_path_warm_starts_the_next_cycle() -> None:
    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    state, goal = State(0.0, 0.0, 2.0, 0.0, 0.0), (15.0, 0.0)
    first = cycle.run(_hall(), state, goal, 3.0, 0.0)
    assert first.ok
    second = cycle.run(_hall(), state, goal, 3.0, 0.2)
    assert second.plan.rrt.warm_started and second.plan.rrt.reused


def test_a_path_the_dt_failed_on_is_not_reused() -> None:
    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    cycle.solver = _FailingSolver(cycle.solver)
    state, goal = State(0.0, 0.0, 2.0, 0.0, 0.0), (15.0, 0.0)
    first = cycle.run(_hall(), state, goal, 3.0, 0.0)
    assert first.plan.ok and not first.ok
    second = cycle.run(_hall(), state, goal, 3.0, 0.2)
    assert second.plan.ok
    # searched afresh (the grid route, or a cold RRT), not the failed path again
    assert second.plan.rrt.guided or not second.plan.rrt.warm_started


def test_a_cycle_counts_its_dt_solves_and_failures() -> None:
    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    state, goal = State(0.0, 0.0, 2.0, 0.0, 0.0), (15.0, 0.0)
    ok = cycle.run(_hall(), state, goal, 3.0, 0.0)
    assert (ok.dt_solves, ok.dt_failures) == (1, 0)
    cycle.solver = _FailingSolver(cycle.solver)
    failed = cycle.run(_hall(), state, goal, 3.0, 0.2)
    assert (failed.dt_solves, failed.dt_failures) == (2, 2)  # the first solve and the nearer retry
