"""ControlCycle's warm start: a raw path the DT could not follow does not seed the next RRT; each
cycle counts its DT solves and their failures (TrialMetrics.dt_failure_rate)."""

import dataclasses
import math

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


class _FirstFails:
    """Wraps the real solver: the first solve of each cycle fails; records every problem posed."""

    def __init__(self, inner: object) -> None:
        self.inner, self.problems = inner, []

    def solve(self, problem: object, previous: object = None) -> object:
        self.problems.append(problem)
        result = self.inner.solve(problem, previous)
        if len(self.problems) % 2 == 1:
            return dataclasses.replace(result, status=SolveStatus.INFEASIBLE)
        return result


def test_the_retry_is_posed_with_a_free_arrival_only_when_configured() -> None:
    state, goal = State(0.0, 0.0, 2.0, 0.0, 0.0), (15.0, 0.0)
    for free in (False, True):
        cfg = StackConfig()
        cfg = dataclasses.replace(cfg, transcription=dataclasses.replace(cfg.transcription, retry_free_arrival=free))
        cycle = ControlCycle(cfg, np.random.default_rng(0))
        solver = cycle.solver = _FirstFails(cycle.solver)
        result = cycle.run(_hall(), state, goal, 3.0, 0.0)
        first, retry = solver.problems
        assert not first.free_arrival and retry.free_arrival == free
        assert retry.reference is None  # from the straight line, as before
        assert (result.dt_solves, result.dt_failures) == (2, 1) and result.ok  # the retry's answer is driven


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


def test_the_footprint_frees_only_unknown_cells_under_the_grown_footprint() -> None:
    from stack.control.recovery import free_under_footprint
    from stack.core import OCCUPIED, UNKNOWN
    from stack.core.config import VehicleConfig

    veh = VehicleConfig()
    grid = OccupancyGrid.filled((80, 80), UNKNOWN, 0.05, Pose2D(-2.0, -2.0, 0.0))
    data = grid.data.copy()
    r, c = grid.world_to_cell(np.array([[0.2, 0.0]]))
    data[r[0], c[0]] = OCCUPIED  # an obstacle cell under the car stays one
    state = State(0.0, 0.0, 0.0, math.pi / 2, 0.0)  # rear axle at the origin, facing +y
    out = free_under_footprint(grid.with_data(data), state, veh, 0.05)
    front = veh.length_m - veh.rear_overhang_m
    assert out.values_at(np.array([[0.0, front]]))[0] == FREE  # the front bumper, +y
    assert out.values_at(np.array([[0.0, -veh.rear_overhang_m]]))[0] == FREE
    assert out.values_at(np.array([[0.5 * veh.width_m + 0.03, 0.1]]))[0] == FREE  # inside the growth
    assert out.values_at(np.array([[0.2, 0.0]]))[0] == OCCUPIED
    assert out.values_at(np.array([[0.5 * veh.width_m + 0.2, 0.1]]))[0] == UNKNOWN  # beyond it
    assert out.values_at(np.array([[0.0, front + 0.2]]))[0] == UNKNOWN
    grown_cells = (veh.length_m + 0.2) * (veh.width_m + 0.2) / 0.05**2  # the rectangle, a cell more each side
    assert 0 < np.count_nonzero(out.data == FREE) <= grown_cells


def test_the_manoeuvre_map_gives_a_car_standing_on_unseen_cells_its_clearance() -> None:
    """Cells under the car are never seen; counted as obstacles they gave the car 0 clearance,
    and then any arc, into a mapped wall too, passed the manoeuvre's "no closer" test."""
    from stack.control.recovery import footprint_points
    from stack.core import UNKNOWN

    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    hall = _hall()
    data = hall.data.copy()
    state = State(0.0, 0.0, 0.0, 0.0, 0.0)
    r, c = hall.world_to_cell(np.array([[state.x, state.y]]))
    data[r[0] - 6:r[0] + 7, c[0] - 4:c[0] + 10] = UNKNOWN  # the patch under the car
    unseen = hall.with_data(data)
    cycle.run(unseen, state, (15.0, 0.0), 3.0, 0.0)
    field = cycle._recovery_field(state)
    veh = cycle.config.vehicle
    pts = footprint_points(veh, np.array([state.x]), np.array([state.y]), np.array([state.theta]))
    own = float(field.at(pts.reshape(-1, 2)).min())
    assert own >= cycle.config.recovery.margin_m - 0.051  # the growth, to a cell
    plain = cycle._seen_field(np.array([-6.0, -6.0]), np.array([6.0, 6.0]))
    assert float(plain.at(pts.reshape(-1, 2)).min()) == 0.0  # what it was without the footprint


def _drive_straight(cycle: ControlCycle, start_m: float, end_m: float, v: float) -> None:
    for x in np.arange(start_m, end_m + 1e-9, 0.02):
        cycle._count_driven(State(float(x), 0.0, v, 0.0, 0.0))


def test_manoeuvres_stop_counting_once_the_car_has_driven_on() -> None:
    """A building has more dead ends than the manoeuvre limit on some routes: the limit is per
    stop, not per trial (RecoveryConfig.reset_after_m)."""
    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    reset = cycle.config.recovery.reset_after_m
    cycle.recoveries_in_row = cycle.recoveries = 4
    _drive_straight(cycle, 0.0, 0.9 * reset, 1.0)
    assert cycle.recoveries_in_row == 4  # not far enough yet
    _drive_straight(cycle, 0.9 * reset, 1.05 * reset, 1.0)
    assert cycle.recoveries_in_row == 0 and cycle.recoveries == 4  # the trial's total is kept


def test_a_car_at_rest_does_not_reset_the_manoeuvre_count() -> None:
    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    cycle.recoveries_in_row = 3
    _drive_straight(cycle, 0.0, 2 * cycle.config.recovery.reset_after_m, 0.0)  # positions jitter, speed 0
    assert cycle.recoveries_in_row == 3


def test_reset_after_zero_counts_every_manoeuvre_of_the_trial() -> None:
    cfg = StackConfig()
    cfg = dataclasses.replace(cfg, recovery=dataclasses.replace(cfg.recovery, reset_after_m=0.0))
    cycle = ControlCycle(cfg, np.random.default_rng(0))
    cycle.recoveries_in_row = 3
    _drive_straight(cycle, 0.0, 20.0, 1.0)
    assert cycle.recoveries_in_row == 3


def test_no_dt_is_solved_while_a_manoeuvre_drives() -> None:
    """track() follows the manoeuvre's arcs, not a trajectory: a solve then would go unused."""
    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    state, goal = State(0.0, 0.0, 0.0, 0.0, 0.0), (15.0, 0.0)
    assert cycle.run(_hall(), state, goal, 3.0, 0.0).dt_solves == 1
    assert cycle.recovery.start(cycle._recovery_field(state), state, 0.1, (-5.0, 0.0))  # turn round
    calls: list[object] = []
    inner = cycle.solver

    class _Counting:
        def solve(self, problem: object, previous: object = None) -> object:
            calls.append(problem)
            return inner.solve(problem, previous)

    cycle.solver = _Counting()
    during = cycle.run(_hall(), state, goal, 3.0, 0.2)
    assert cycle.recovery.active
    assert calls == [] and during.transcription is None and (during.dt_solves, during.dt_failures) == (0, 0)
    assert during.plan.ok  # the route is still planned, for when the manoeuvre ends


def test_the_dt_follows_the_path_only_as_far_as_it_runs_through_mapped_space() -> None:
    """Beyond the first path point with an unknown cell within path_cap_m the path is a guess."""
    from stack.core import UNKNOWN, Path

    cycle = ControlCycle(StackConfig(), np.random.default_rng(0))
    hall = _hall()
    cycle.run(hall, State(0.0, 0.0, 2.0, 0.0, 0.0), (15.0, 0.0), 3.0, 0.0)
    x = np.linspace(0.0, 10.0, 201)
    path = Path(np.stack([x, np.zeros_like(x)], axis=1), x.copy(), np.zeros_like(x), np.full_like(x, 2.0), x / 2.0)
    assert cycle._mapped_to(path, 0.0, 10.0) is None  # all mapped
    data = hall.data.copy()
    r, c = hall.world_to_cell(np.array([[6.0, 0.4]]))
    data[r[0]:r[0] + 20, c[0]:c[0] + 20] = UNKNOWN  # unknown from 0.4 m left of the path, 6 <= x <= 7 m
    cycle._map = hall.with_data(data)
    cap = cycle.config.transcription.path_cap_m
    seen = cycle._mapped_to(path, 0.0, 10.0)
    assert seen is not None and 6.0 - cap - 0.15 <= seen <= 6.0  # where the patch comes within the cap
    assert cycle._mapped_to(path, 0.0, 5.0) is None  # the horizon ends before it
    every = dataclasses.replace(cycle.config, transcription=dataclasses.replace(
        cycle.config.transcription, path_mapped_only=False))
    cycle.config = every
    assert cycle._mapped_to(path, 0.0, 10.0) is None  # every knot held, unknown space or not


def test_a_failed_cycle_from_rest_starts_the_manoeuvre_at_once_with_on_rest_failure() -> None:
    """An option, off by default (docs/results.md): without it the car waits RecoveryConfig.after_s."""
    state, goal = State(0.0, 0.0, 0.0, 0.0, 0.0), (15.0, 0.0)
    started = {}
    for on in (False, True):
        base = StackConfig()
        config = dataclasses.replace(base, recovery=dataclasses.replace(base.recovery, on_rest_failure=on))
        cycle = ControlCycle(config, np.random.default_rng(0))
        cycle.solver = _FailingSolver(cycle.solver)
        active = cycle.run(_hall(), state, goal, 3.0, 0.0)
        assert not active.ok and active.from_rest
        t = 0.0
        while not cycle.recovery.active and t < 1.0:
            t = round(t + 0.02, 2)
            cycle.track(active, state, t, 3.0)
        started[on] = t
    assert started[True] <= 0.04  # the tick after the stop is seen
    assert started[False] >= config.recovery.after_s
    moving = ControlCycle(StackConfig(), np.random.default_rng(0)).run(_hall(), State(0.0, 0.0, 1.0, 0.0, 0.0),
                                                                       goal, 3.0, 0.0)
    assert not moving.from_rest
