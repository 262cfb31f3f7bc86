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


def _holding() -> StackConfig:
    """The config with TranscriptionConfig.hold_on_failure on (it is off by default)."""
    cfg = StackConfig()
    return dataclasses.replace(cfg, transcription=dataclasses.replace(cfg.transcription, hold_on_failure=True))


def _moving_on(cycle: ControlCycle, grid: OccupancyGrid) -> tuple[State, tuple[float, float]]:
    """A first, successful cycle at 3 m/s; the state 0.2 s later on its trajectory."""
    state, goal = State(0.0, 0.0, 3.0, 0.0, 0.0), (15.0, 0.0)
    first = cycle.run(grid, state, goal, 3.0, 0.0)
    assert first.ok and first.trajectory is not None
    k = np.searchsorted(first.trajectory.times, 0.2)
    x = first.trajectory.states[min(k, len(first.trajectory.states) - 1)]
    return State(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(x[4])), goal


def test_a_failed_solve_keeps_the_car_on_the_last_feasible_trajectory() -> None:
    """Not the full brake at once: the car follows the trajectory it had, until hold_reserve_s
    before its end, and brakes fully from there."""
    cfg = _holding()
    cycle = ControlCycle(cfg, np.random.default_rng(0))
    first_traj = cycle.run(_hall(), State(0.0, 0.0, 3.0, 0.0, 0.0), (15.0, 0.0), 3.0, 0.0).trajectory
    cycle = ControlCycle(cfg, np.random.default_rng(0))
    state, goal = _moving_on(cycle, _hall())
    cycle.solver = _FailingSolver(cycle.solver)
    failed = cycle.run(_hall(), state, goal, 3.0, 0.2)
    assert not failed.ok and failed.held
    assert failed.trajectory is not None and first_traj is not None
    assert np.allclose(failed.trajectory.states, first_traj.states)  # the same trajectory, not a new one
    command = cycle.track(failed, state, 0.22, 3.0)
    assert not command.brake and command.speed_mps > 2.0
    end = failed.trajectory.times[-1]
    late = cycle.track(failed, state, end - cfg.transcription.hold_reserve_s + 0.02, 3.0)
    assert late.brake  # the reserve is reached: the full brake


def test_a_held_trajectory_through_a_new_obstacle_is_not_followed() -> None:
    cycle = ControlCycle(_holding(), np.random.default_rng(0))
    state, goal = _moving_on(cycle, _hall())
    blocked = _hall()
    data = blocked.data.copy()
    col = int((state.x + 2.0 - blocked.origin.x) / blocked.resolution)  # a wall across the hall 2 m ahead
    data[:, col:col + 4] = 100
    blocked = dataclasses.replace(blocked, data=data)
    cycle.solver = _FailingSolver(cycle.solver)
    failed = cycle.run(blocked, state, goal, 3.0, 0.2)
    assert not failed.ok and not failed.held
    assert cycle.track(failed, state, 0.22, 3.0).brake


def test_a_car_off_the_last_trajectory_brakes_fully() -> None:
    cycle = ControlCycle(_holding(), np.random.default_rng(0))
    state, goal = _moving_on(cycle, _hall())
    off = State(state.x, 1.0, 3.0, 0.0, 0.0)  # 1 m beside it
    cycle.solver = _FailingSolver(cycle.solver)
    failed = cycle.run(_hall(), off, goal, 3.0, 0.2)
    assert not failed.held
    assert cycle.track(failed, off, 0.22, 3.0).brake


def test_by_default_a_failed_cycle_brakes_at_once() -> None:
    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    state, goal = _moving_on(cycle, _hall())
    cycle.solver = _FailingSolver(cycle.solver)
    failed = cycle.run(_hall(), state, goal, 3.0, 0.2)
    assert not failed.held and cycle.track(failed, state, 0.22, 3.0).brake


def test_a_trajectory_with_less_than_the_reserve_left_is_not_held() -> None:
    cfg = _holding()
    cycle = ControlCycle(cfg, np.random.default_rng(0))
    first = cycle.run(_hall(), State(0.0, 0.0, 3.0, 0.0, 0.0), (15.0, 0.0), 3.0, 0.0)
    assert first.ok and first.trajectory is not None
    t_late = first.trajectory.times[-1] - 0.5 * cfg.transcription.hold_reserve_s
    k = int(np.searchsorted(first.trajectory.times, t_late))
    x = first.trajectory.states[k]
    late = State(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(x[4]))
    cycle.solver = _FailingSolver(cycle.solver)
    failed = cycle.run(_hall(), late, (15.0, 0.0), 3.0, t_late)
    assert not failed.held and cycle.track(failed, late, t_late + 0.02, 3.0).brake


def test_a_held_trajectory_must_run_through_space_seen_free() -> None:
    """Planning counts unknown space as free; holding a trajectory through it is not allowed."""
    from stack.core import UNKNOWN

    cycle = ControlCycle(_holding(), np.random.default_rng(0))
    state, goal = _moving_on(cycle, _hall())
    unseen = _hall()
    data = unseen.data.copy()
    col = int((state.x + 2.0 - unseen.origin.x) / unseen.resolution)  # unknown from 2 m ahead on
    data[:, col:] = UNKNOWN
    unseen = dataclasses.replace(unseen, data=data)
    cycle.solver = _FailingSolver(cycle.solver)
    failed = cycle.run(unseen, state, goal, 3.0, 0.2)
    assert not failed.ok and not failed.held


def test_only_one_failed_cycle_in_a_row_is_held() -> None:
    """A solve that fails once amid good ones is held; the second failure in a row brakes."""
    cycle = ControlCycle(_holding(), np.random.default_rng(0))
    state, goal = _moving_on(cycle, _hall())
    cycle.solver = _FailingSolver(cycle.solver)
    first = cycle.run(_hall(), state, goal, 3.0, 0.2)
    assert first.held
    second = cycle.run(_hall(), state, goal, 3.0, 0.4)
    assert not second.ok and not second.held
    assert cycle.track(second, state, 0.42, 3.0).brake
