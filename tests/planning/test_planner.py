"""The composed planning cycle."""

from __future__ import annotations

import numpy as np
import pytest

from stack.core import OCCUPIED, OccupancyGrid, Pose2D
from stack.core.config import RRTConfig, StackConfig
from stack.core.errors import ConfigError
from stack.planning.clearance import ClearanceChecker
from stack.planning.planner import PlannerConfig, PlanningProblem, PlanStatus, plan

GOAL = np.array([10.0, 8.5])


def _problem(grid: OccupancyGrid, xy: tuple[float, float]) -> PlanningProblem:
    return PlanningProblem(grid, Pose2D(*xy, 0.0), 1.0, GOAL, 3.0, t_s=1.0)


def test_plan_composes_every_step(l_corridor: OccupancyGrid) -> None:
    config = PlannerConfig.from_stack(StackConfig())
    r = plan(_problem(l_corridor, (1.5, 2.0)), config, np.random.default_rng(0))
    assert r.status is PlanStatus.OK and r.ok and r.t_s == 1.0
    checker = ClearanceChecker(r.field, config.rrt.obstacle_radius_m)
    assert checker.valid_many(r.path.xy).all()
    assert np.allclose(r.path.xy[0], [1.5, 2.0]) and np.allclose(r.path.xy[-1], GOAL, atol=1e-6)
    assert np.all(np.diff(r.path.t) > 0) and r.path.v.max() <= 3.0 and r.path.v.min() >= 0.5
    assert r.horizon is not None and abs(r.horizon.t_s - 2.0) < 1e-9  # the robot is at s = 0
    assert r.timings.total_s > 0 and r.timings.rrt_s == r.rrt.time_s


def test_replanning_warm_starts_from_the_previous_raw_path(l_corridor: OccupancyGrid) -> None:
    config = PlannerConfig()
    rng = np.random.default_rng(1)
    first = plan(_problem(l_corridor, (1.5, 2.0)), config, rng)
    second = plan(_problem(l_corridor, (2.3, 2.0)), config, rng, first)
    assert second.rrt.warm_started and second.status is PlanStatus.OK
    assert np.allclose(second.path.xy[0], [2.3, 2.0])


def test_expected_failures_are_statuses(l_corridor: OccupancyGrid) -> None:
    config = PlannerConfig()
    rng = np.random.default_rng(2)
    walled = PlanningProblem(l_corridor, Pose2D(1.5, 2.0), 1.0, np.array([6.0, 6.0]), 3.0)
    r = plan(walled, config, rng)
    assert r.status is PlanStatus.GOAL_INVALID and r.path is None and r.horizon is None
    inside = PlanningProblem(l_corridor, Pose2D(5.0, 0.5), 1.0, GOAL, 3.0)
    assert plan(inside, config, rng).status is PlanStatus.START_INVALID


def test_robot_on_the_goal_gets_a_standing_path() -> None:
    grid = OccupancyGrid.filled((100, 100), 0, 0.1)
    problem = PlanningProblem(grid, Pose2D(5.0, 5.0), 0.0, np.array([5.0, 5.0]), 3.0)
    r = plan(problem, PlannerConfig(), np.random.default_rng(3))
    assert r.status is PlanStatus.OK and r.rrt.iterations == 0
    assert r.path.length_m == 0.0 and r.horizon.at_goal
    np.testing.assert_allclose(r.horizon.xy, [5.0, 5.0])


def test_a_speckle_beside_the_goal_moves_the_planned_goal_within_the_shift_only() -> None:
    grid = OccupancyGrid.filled((100, 100), 0, 0.1)
    goal = np.array([8.0, 5.0])
    data = grid.data.copy()
    data[53, 80] = OCCUPIED  # one cell 0.3 m north of the goal: inside the 0.4 m RRT radius
    speckled = OccupancyGrid(data, 0.1)
    problem = PlanningProblem(speckled, Pose2D(2.0, 5.0), 0.0, goal, 3.0)
    paper = plan(problem, PlannerConfig(rrt=RRTConfig(goal_shift_m=0.0)), np.random.default_rng(4))
    assert paper.status is PlanStatus.GOAL_INVALID  # the paper's planner: no plan at all
    r = plan(problem, PlannerConfig(), np.random.default_rng(4))
    assert r.status is PlanStatus.OK
    shifted = r.path.xy[-1]
    assert 0.0 < np.hypot(*(shifted - goal)) <= RRTConfig().goal_shift_m + 1e-9
    assert ClearanceChecker(r.field, RRTConfig().obstacle_radius_m).is_valid(*shifted)
    assert shifted[1] < goal[1]  # away from the speckle


def test_a_goal_inside_a_wall_stays_blocked_however_it_may_shift(l_corridor: OccupancyGrid) -> None:
    r = plan(PlanningProblem(l_corridor, Pose2D(1.5, 2.0), 1.0, np.array([6.0, 6.0]), 3.0),
             PlannerConfig(rrt=RRTConfig(goal_shift_m=0.25)), np.random.default_rng(5))
    assert r.status is PlanStatus.GOAL_INVALID


def test_a_goal_shift_that_could_end_short_of_success_is_refused() -> None:
    with pytest.raises(ConfigError, match="goal_shift_m"):
        StackConfig(rrt=RRTConfig(goal_shift_m=0.4))  # + 0.2 RRT tolerance > the loop's 0.5 m
