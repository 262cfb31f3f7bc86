from __future__ import annotations

import numpy as np

from stack.core import OCCUPIED, OccupancyGrid, Pose2D
from stack.core.config import ClearanceConfig, RRTConfig
from stack.planning.clearance import ClearanceChecker, build_clearance
from stack.planning.rrt import RRTStatus, solve_rrt, warm_chain

START = np.array([1.5, 2.0])
GOAL = np.array([10.0, 8.5])
BOUNDS = (np.array([0.0, 0.0]), np.array([12.0, 10.0]))


def _all_segments_valid(path: np.ndarray, checker: ClearanceChecker) -> bool:
    return all(checker.segment_valid(a, b) for a, b in zip(path[:-1], path[1:], strict=True))


def test_finds_a_path_through_the_l_corridor(l_checker: ClearanceChecker) -> None:
    r = solve_rrt(l_checker, START, GOAL, RRTConfig(), np.random.default_rng(0), bounds=BOUNDS)
    assert r.status is RRTStatus.SOLVED and not r.warm_started
    assert np.allclose(r.path[0], START) and np.allclose(r.path[-1], GOAL)
    assert _all_segments_valid(r.path, l_checker)
    assert 0 < r.iterations <= 20000


def test_same_seed_same_path(l_checker: ClearanceChecker) -> None:
    a = solve_rrt(l_checker, START, GOAL, RRTConfig(max_time_s=5.0), np.random.default_rng(7), bounds=BOUNDS)
    b = solve_rrt(l_checker, START, GOAL, RRTConfig(max_time_s=5.0), np.random.default_rng(7), bounds=BOUNDS)
    assert np.array_equal(a.path, b.path)


def _thin_wall(gap: bool) -> ClearanceChecker:
    data = np.zeros((60, 60), dtype=np.int8)
    data[:, 30] = OCCUPIED  # one 0.1 m cell thick
    if gap:
        data[50:58, 30] = 0
    # numpy-float origin: the checks must still hand OMPL Python bools
    grid = OccupancyGrid(data, 0.1, Pose2D(np.float64(0.0), np.float64(0.0), 0.0))
    return ClearanceChecker(build_clearance(grid, ClearanceConfig(unknown_is_free=False)), 0.06)


def test_never_crosses_a_thin_wall() -> None:
    checker = _thin_wall(gap=True)
    assert type(checker.is_valid(1.0, 1.0)) is bool
    r = solve_rrt(checker, np.array([1.0, 1.0]), np.array([5.0, 1.0]), RRTConfig(max_time_s=1.0),
                  np.random.default_rng(1), bounds=(np.zeros(2), np.full(2, 6.0)))
    assert r.status is RRTStatus.SOLVED
    dense = np.vstack([checker.segment_samples(a, b) for a, b in zip(r.path[:-1], r.path[1:], strict=True)])
    crossing = np.nonzero(np.diff(np.sign(dense[:, 0] - 3.05)))[0]
    assert len(crossing) >= 1 and np.all(dense[crossing, 1] > 5.0)  # only through the gap


def test_failed_when_the_goal_is_walled_off_and_iteration_cap_holds() -> None:
    checker = _thin_wall(gap=False)
    config = RRTConfig(max_time_s=10.0, max_iterations=300)
    r = solve_rrt(checker, np.array([1.0, 1.0]), np.array([5.0, 1.0]), config, np.random.default_rng(2),
                  bounds=(np.zeros(2), np.full(2, 6.0)))
    assert r.status is RRTStatus.FAILED and r.path is None
    assert r.iterations == 300


def test_invalid_goal_and_start(l_checker: ClearanceChecker) -> None:
    rng = np.random.default_rng(0)
    r = solve_rrt(l_checker, START, np.array([6.0, 6.0]), RRTConfig(), rng, bounds=BOUNDS)
    assert r.status is RRTStatus.GOAL_INVALID
    r = solve_rrt(l_checker, np.array([5.0, 0.5]), GOAL, RRTConfig(), rng, bounds=BOUNDS)
    assert r.status is RRTStatus.START_INVALID


def test_start_near_a_wall_is_relaxed(l_checker: ClearanceChecker) -> None:
    near = np.array([5.0, 1.2])  # 0.25 m from the corridor's south wall
    assert not l_checker.is_valid(*near)
    r = solve_rrt(l_checker, near, GOAL, RRTConfig(), np.random.default_rng(3), bounds=BOUNDS)
    assert r.status is RRTStatus.SOLVED and r.start_relaxed
    assert np.allclose(r.path[0], near)
    far = r.path[np.hypot(*(r.path - near).T) > 0.8]
    assert l_checker.valid_many(far).all()  # full clearance outside the relaxed zone


def test_warm_chain_truncates_at_the_first_collision(l_checker: ClearanceChecker) -> None:
    old = np.array([[1.0, 2.0], [4.0, 2.0], [7.0, 2.0], [7.0, 5.0]])  # last leg runs into the wall
    robot = np.array([2.0, 2.1])
    chain, complete = warm_chain(old, robot, l_checker)
    assert not complete
    assert np.allclose(chain[0], robot) and np.allclose(chain[1], [2.0, 2.0])
    assert np.allclose(chain[2:4], old[1:3])
    assert 2.3 < chain[-1, 1] < 2.65 and chain[-1, 0] == 7.0  # wall at y = 3.0, radius 0.4
    assert _all_segments_valid(chain, l_checker)


def test_warm_start_stitches_the_prefix_so_the_path_starts_at_the_robot(l_checker: ClearanceChecker) -> None:
    old = np.array([[1.0, 2.0], [4.0, 2.0], [7.0, 2.0], [7.0, 5.0], [10.0, 8.5]])
    robot = np.array([2.0, 2.1])
    r = solve_rrt(l_checker, robot, GOAL, RRTConfig(), np.random.default_rng(4), bounds=BOUNDS,
                  previous_path=old)
    assert r.status is RRTStatus.SOLVED and r.warm_started and not r.reused
    assert r.seed_states > 3
    assert np.allclose(r.path[0], robot) and np.allclose(r.path[-1], GOAL)
    assert _all_segments_valid(r.path, l_checker)


def test_a_still_valid_previous_path_is_reused(l_checker: ClearanceChecker) -> None:
    old = np.array([[1.0, 2.0], [10.0, 2.0], [10.0, 8.5]])
    robot = np.array([3.0, 2.2])
    r = solve_rrt(l_checker, robot, GOAL, RRTConfig(), np.random.default_rng(5), bounds=BOUNDS,
                  previous_path=old)
    assert r.status is RRTStatus.SOLVED and r.reused and r.iterations == 0
    assert np.allclose(r.path, [robot, [3.0, 2.0], [10.0, 2.0], [10.0, 8.5]])


class _SlowChecker(ClearanceChecker):
    """The same checker, 50 us slower per motion check: a loaded machine."""

    def trace_xy(self, ax: float, ay: float, bx: float, by: float) -> bool:
        import time

        t = time.perf_counter()
        while time.perf_counter() - t < 5e-5:
            pass
        return super().trace_xy(ax, ay, bx, by)


def test_without_the_time_cap_the_search_does_not_depend_on_the_machine_speed(
        l_checker: ClearanceChecker) -> None:
    """Budget latency (PlannerConfig.iteration_capped): RRT stops on max_iterations alone, so a
    slower machine finds the same path; with the 0.05 s cap it runs fewer iterations."""
    slow = _SlowChecker(l_checker.field, l_checker.radius_m)
    cfg = RRTConfig(max_iterations=3000, goal_bias=0.0, goal_tolerance_m=0.05)
    fast_r = solve_rrt(l_checker, START, GOAL, cfg, np.random.default_rng(3), bounds=BOUNDS, time_capped=False)
    slow_r = solve_rrt(slow, START, GOAL, cfg, np.random.default_rng(3), bounds=BOUNDS, time_capped=False)
    assert fast_r.iterations == slow_r.iterations and fast_r.status is slow_r.status
    assert (fast_r.path is None and slow_r.path is None) or np.array_equal(fast_r.path, slow_r.path)
    capped = solve_rrt(slow, START, GOAL, RRTConfig(max_iterations=3000, max_time_s=0.005, goal_bias=0.0,
                                                    goal_tolerance_m=0.05),
                       np.random.default_rng(3), bounds=BOUNDS)
    assert capped.iterations < fast_r.iterations
