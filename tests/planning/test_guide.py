"""The grid guide: the route that seeds RRT whenever no earlier path is still clear, and that
stands in for RRT when RRT finds no path within its budget."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import RES, carve

from stack.core import OCCUPIED, OccupancyGrid, Pose2D
from stack.core.config import ClearanceConfig, StackConfig
from stack.planning.clearance import ClearanceChecker, build_clearance
from stack.planning.guide import guide_path
from stack.planning.planner import PlannerConfig, PlanningProblem, PlanStatus, plan


def _serpentine() -> OccupancyGrid:
    """A 1.2 m wide corridor folded three times (20 x 10 m block): the start and the goal are
    ~4 m apart in a straight line and ~40 m apart along the corridor."""
    data = np.full((100, 200), OCCUPIED, dtype=np.int8)
    carve(data, 0.5, 0.5, 19.5, 1.7)  # leg 1, east
    carve(data, 18.3, 0.5, 19.5, 4.7)  # up
    carve(data, 0.5, 3.5, 19.5, 4.7)  # leg 2, west
    carve(data, 0.5, 3.5, 1.7, 7.7)  # up
    carve(data, 0.5, 6.5, 19.5, 7.7)  # leg 3, east
    return OccupancyGrid(data, RES)


START, GOAL = np.array([1.5, 1.1]), np.array([18.0, 7.1])


def test_the_guide_follows_the_corridor_with_the_rrt_clearance() -> None:
    grid = _serpentine()
    checker = ClearanceChecker(build_clearance(grid, ClearanceConfig()), 0.4)
    path = guide_path(checker, START, GOAL, 0.1)
    assert path is not None
    assert np.allclose(path[0], START) and np.allclose(path[-1], GOAL)
    for a, b in zip(path[:-1], path[1:], strict=True):
        assert checker.segment_valid(a, b)
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    # along the corridor's centre band: ~17.4 + 3 + 17.8 + 3 + 16.9 m less the corners, no shortcut
    assert 52.0 < length < 60.0
    assert len(path) < 30  # straight runs are single segments, not 0.1 m steps


def test_no_route_no_guide() -> None:
    grid = _serpentine()
    data = grid.data.copy()
    carve(data, 10.0, 3.4, 10.5, 4.8, OCCUPIED)  # wall off leg 2
    checker = ClearanceChecker(build_clearance(OccupancyGrid(data, RES), ClearanceConfig()), 0.4)
    assert guide_path(checker, START, GOAL, 0.1) is None
    assert guide_path(checker, np.array([5.0, 2.5]), GOAL, 0.1) is None  # the start inside a wall


@pytest.mark.parametrize("guide_cell_m", [0.1, 0.0])
def test_without_seeding_the_guide_stands_in_only_where_rrt_failed(guide_cell_m: float) -> None:
    cfg = PlannerConfig.from_stack(StackConfig())
    cfg = dataclasses.replace(cfg, rrt=dataclasses.replace(cfg.rrt, guide_seeds=False))
    starved = dataclasses.replace(cfg, rrt=dataclasses.replace(cfg.rrt, max_iterations=5, guide_cell_m=guide_cell_m,
                                                               lead_in_min_m=0.0, lead_in_time_s=0.0))
    problem = PlanningProblem(_serpentine(), Pose2D(*START, 0.0), 0.0, GOAL, 3.0)
    r = plan(problem, starved, np.random.default_rng(0))
    if guide_cell_m > 0:
        assert r.status is PlanStatus.OK and r.rrt.guided and r.path is not None
        checker = ClearanceChecker(r.field, cfg.rrt.obstacle_radius_m)
        assert checker.valid_many(r.path.xy).all()
    else:
        assert r.status is PlanStatus.FAILED and not r.rrt.guided
    easy = plan(dataclasses.replace(problem, goal_xy=np.array([10.0, 1.1])), cfg, np.random.default_rng(0))
    assert easy.status is PlanStatus.OK and not easy.rrt.guided  # RRT solved it: no guide


def _two_ways() -> OccupancyGrid:
    """20 x 10 m, a wall across x = 10 with a gap at each end: the bottom gap is on the straight
    line from start to goal, the top one a ~16 m detour."""
    data = np.zeros((100, 200), dtype=np.int8)
    data[:2, :] = data[-2:, :] = OCCUPIED
    data[:, :2] = data[:, -2:] = OCCUPIED
    carve(data, 9.8, 1.4, 10.2, 8.6, OCCUPIED)
    return OccupancyGrid(data, RES)


@pytest.mark.parametrize("seed", range(4))
def test_the_route_seeds_rrt_so_the_plan_takes_the_short_way(seed: int) -> None:
    cfg = PlannerConfig.from_stack(StackConfig())
    problem = PlanningProblem(_two_ways(), Pose2D(2.0, 1.0, 0.0), 0.0, np.array([18.0, 1.0]), 3.0)
    first = plan(problem, cfg, np.random.default_rng(seed))
    assert first.status is PlanStatus.OK and first.rrt.guided and first.rrt.reused
    assert first.path is not None and first.path.xy[:, 1].max() < 2.5  # through the bottom gap
    again = plan(problem, cfg, np.random.default_rng(seed + 10), first)
    assert again.rrt.reused and not again.rrt.guided  # still clear: kept, no new route


def test_the_centred_guide_keeps_to_the_middle_of_a_corridor() -> None:
    checker = ClearanceChecker(build_clearance(_serpentine(), ClearanceConfig()), 0.4)
    plain = guide_path(checker, START, GOAL, 0.1)
    centred = guide_path(checker, START, GOAL, 0.1, prefer_m=0.6, weight=3.0)
    assert plain is not None and centred is not None
    least = [min(checker.segment_clearance(a, b) for a, b in zip(p[:-1], p[1:], strict=True))
             for p in (plain, centred)]
    # the 1.2 m corridor has 0.55 m at its middle (half a cell off): the plain route grazes the
    # 0.4 m radius at every fold, the centred one keeps nearly all of the room
    assert least[0] < 0.45 < 0.5 < least[1]
