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


def _dijkstra_cost(checker: ClearanceChecker, centres: np.ndarray, n_x: int, n_y: int, step: tuple[float, float],
                   src: int, dst: int, prefer_m: float, weight: float) -> float:
    """The least route cost by scipy's Dijkstra over the explicit graph of every valid centre
    (the reference the compiled search must match)."""
    import scipy.sparse as sp
    from scipy.sparse import csgraph

    valid = checker.valid_many(centres)
    clear = checker.clearance_many(centres)
    rows, cols, costs = [], [], []
    for u in np.flatnonzero(valid):
        ur, uc = divmod(int(u), n_x)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                r, c = ur + dr, uc + dc
                if (dr, dc) == (0, 0) or not (0 <= r < n_y and 0 <= c < n_x) or not valid[r * n_x + c]:
                    continue
                cost = float(np.hypot(dr * step[1], dc * step[0]))
                if weight > 0:
                    cost *= 1.0 + weight * max(prefer_m - min(clear[u], clear[r * n_x + c]), 0.0) / prefer_m
                rows.append(int(u))
                cols.append(r * n_x + c)
                costs.append(cost)
    graph = sp.csr_matrix((costs, (rows, cols)), shape=(n_x * n_y, n_x * n_y))
    return float(csgraph.dijkstra(graph, indices=src)[dst])


@pytest.mark.parametrize(("seed", "prefer_m", "weight"), [(0, 0.0, 0.0), (1, 0.6, 3.0), (2, 0.6, 3.0)])
def test_the_compiled_search_finds_a_least_cost_route(seed: int, prefer_m: float, weight: float) -> None:
    from stack.planning.guide_kernel import grid_route

    rng = np.random.default_rng(seed)
    data = np.zeros((60, 80), dtype=np.int8)  # 4 x 3 m, 0.05 m cells, random posts and wall stubs
    for _ in range(25):
        r, c = rng.integers(0, 60), rng.integers(0, 80)
        data[r:r + rng.integers(1, 12), c:c + rng.integers(1, 3)] = OCCUPIED
    checker = ClearanceChecker(build_clearance(OccupancyGrid(data, RES, Pose2D(1.0, -2.0, 0.3)),
                                               ClearanceConfig()), 0.15)
    n_x, n_y, step = 40, 30, (0.1, 0.1)
    gx, gy = (np.arange(n_x) + 0.5) * step[0], (np.arange(n_y) + 0.5) * step[1]
    centres = checker.field.origin.transform(np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2))
    valid = np.flatnonzero(checker.valid_many(centres))
    src, dst = int(valid[0]), int(valid[-1])  # opposite corners' valid centres
    o = checker.field.origin
    lattice = np.array([o.x, o.y, np.cos(o.yaw), np.sin(o.yaw), step[0], step[1]])
    route, clear = grid_route(*checker.kernel_args, lattice, n_x, n_y,
                              centres[src], np.array(divmod(src, n_x)), centres[dst], np.array(divmod(dst, n_x)),
                              0.15, prefer_m, weight)
    best = _dijkstra_cost(checker, centres, n_x, n_y, step, src, dst, prefer_m, weight)
    assert np.isfinite(best) and route[0] == src and route[-1] == dst
    assert np.allclose(clear, checker.clearance_many(centres[route]))
    cost = 0.0
    for i in range(len(route) - 1):
        (ur, uc), (vr, vc) = divmod(int(route[i]), n_x), divmod(int(route[i + 1]), n_x)
        assert max(abs(ur - vr), abs(uc - vc)) == 1 and checker.is_valid(*centres[route[i + 1]])  # 8-connected
        factor = 1.0 + weight * max(prefer_m - min(clear[i], clear[i + 1]), 0.0) / prefer_m if weight > 0 else 1.0
        cost += float(np.hypot((ur - vr) * step[1], (uc - vc) * step[0])) * factor
    assert cost == pytest.approx(best, rel=1e-9)
