"""Benchmark start/goal pairs on a real map: deterministic, drivable, with a turn between them.

A pair is what a user would ask of the car in a building (``PairsConfig``): a route of
``min_geodesic_m``-``max_geodesic_m`` through the free space, at least ``min_detour`` times the
straight line (a corner, a detour around clutter, a U-shaped corridor), with every route point
``clearance_m`` from anything not known free — unknown and off-map cells count as occupied, as a
SLAM map's unknown is no promise of floor. The start heading points along the route, so the car
starts facing its corridor.

The search runs in the largest region of the eroded free space (one that stays off the image
edge first, ``start_goal.candidate_regions``). For pair k it draws starts from
``np.random.default_rng([seed, k])``: pair k depends only on the map, the config, the seed and k,
so ``--n 10`` is a prefix of ``--n 20`` and a picked set can be extended without changing it.
Pair lengths are measured along the smoothed route (``routes.route_from_cells``), the
reference the console draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from stack.core import InvalidPoseError, OccupancyGrid, Pose2D
from stack.core.config import PairsConfig, WorldConfig
from stack.world.routes import (
    CellGraph,
    GeodesicTree,
    centre_cost,
    clearance_at,
    clearance_field,
    path_length,
    route_from_cells,
    start_heading,
)
from stack.world.start_goal import candidate_regions

_GOALS_PER_START = 16


@dataclass(frozen=True, slots=True)
class _Region:
    """What every start draw on one map searches: built once per map, not per draw."""

    grid: OccupancyGrid
    clr: NDArray[np.float64]  # (H, W) clearance to the nearest non-free cell [m]
    cells: NDArray[np.intp]  # (n,) flat cells of the region, row-major
    rows: NDArray[np.intp]  # (n,) their rows ...
    cols: NDArray[np.intp]  # ... and columns
    xy: NDArray[np.float64]  # (n, 2) their centres, world frame [m]
    length_graph: CellGraph  # unit cost: geodesic lengths
    route_graph: CellGraph  # centre cost: the routes themselves


@dataclass(frozen=True, slots=True)
class StartGoalPair:
    """One benchmark route on a map (poses in the map's frame)."""

    map: str  # the map's name (a shipped map) or path
    index: int  # k: the pair's place in the picker's sequence for this seed
    start: Pose2D  # [m, m, rad]; yaw along the route
    goal: Pose2D  # [m, m, rad]; yaw of the route's last metre (informational: goals are positions)
    route_length_m: float  # along the smoothed route
    straight_m: float  # start -> goal
    min_clearance_m: float  # smallest clearance of any route point to a non-free cell

    @property
    def detour(self) -> float:
        return self.route_length_m / max(self.straight_m, 1e-9)

    def to_json(self) -> dict[str, object]:
        return {"map": self.map, "index": self.index,
                "start": [round(self.start.x, 3), round(self.start.y, 3), round(self.start.yaw, 4)],
                "goal": [round(self.goal.x, 3), round(self.goal.y, 3)],
                "route_length_m": round(self.route_length_m, 2), "straight_m": round(self.straight_m, 2),
                "detour": round(self.detour, 3), "min_clearance_m": round(self.min_clearance_m, 3)}


def pick_pairs(grid: OccupancyGrid, n: int, seed: int, *, map_name: str,
               config: PairsConfig | None = None, allow_fewer: bool = False) -> list[StartGoalPair]:
    """The first ``n`` pairs of ``seed`` on ``grid``. When the map holds fewer (pair k is not found
    in ``attempts_per_pair`` starts): InvalidPoseError, or with ``allow_fewer`` the pairs before k."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    c = config or PairsConfig()
    world_cfg = replace(WorldConfig(), clearance_m=c.clearance_m)
    clr = clearance_field(grid)
    regions = candidate_regions(clr >= c.clearance_m, grid.resolution, c.clearance_m)
    if not regions:
        raise InvalidPoseError(f"{map_name}: no free cell is {c.clearance_m:.2f} m clear of walls and unknown space")
    mask = regions[0]
    rows, cols = np.nonzero(mask)
    cost = centre_cost(clr, world_cfg.route_centre_cap_m, world_cfg.route_centre_weight)
    region = _Region(grid, clr, np.flatnonzero(mask), rows, cols, grid.cell_to_world(rows, cols),
                     CellGraph.build(mask, np.ones(mask.shape), grid.resolution),
                     CellGraph.build(mask, cost, grid.resolution))
    pairs: list[StartGoalPair] = []
    for k in range(n):
        rng = np.random.default_rng([int(seed), k])
        pair = None
        for _ in range(c.attempts_per_pair):
            pair = _try_start(region, rng, c, world_cfg, map_name, k, pairs)
            if pair is not None:
                break
        if pair is None:
            if allow_fewer:
                break
            raise InvalidPoseError(
                f"{map_name}: found only {len(pairs)} of {n} pairs ({c.min_geodesic_m:g}-{c.max_geodesic_m:g} m, "
                f"detour >= {c.min_detour:g}, clearance >= {c.clearance_m:.2f} m) in {c.attempts_per_pair} "
                f"starts for pair {k}")
        pairs.append(pair)
    return pairs


def _try_start(region: _Region, rng: np.random.Generator, c: PairsConfig, world_cfg: WorldConfig,
               map_name: str, k: int, taken: list[StartGoalPair]) -> StartGoalPair | None:
    """One start draw: a pair from it, or None if none of its goal draws passes every test."""
    grid, clr, rows, cols, xy = region.grid, region.clr, region.rows, region.cols, region.xy
    src = np.unravel_index(int(rng.choice(region.cells)), grid.data.shape)
    src_rc = (int(src[0]), int(src[1]))
    start_xy = grid.cell_to_world(np.array([src_rc[0]]), np.array([src_rc[1]]))[0]
    near_start = [p for p in taken if _dist(start_xy, p.start) < c.min_separation_m]
    shortest = GeodesicTree.on(region.length_graph, src_rc, grid.resolution)
    straight = np.hypot(xy[:, 0] - start_xy[0], xy[:, 1] - start_xy[1])
    geo = shortest.cost[rows, cols]
    ok = ((geo >= c.min_geodesic_m) & (geo <= c.max_geodesic_m) & (geo >= c.min_detour * straight))
    candidates = np.flatnonzero(ok)
    if len(candidates) == 0:
        return None
    tree = GeodesicTree.on(region.route_graph, src_rc, grid.resolution)
    for j in rng.choice(candidates, size=min(_GOALS_PER_START, len(candidates)), replace=False):
        dst_rc = (int(rows[j]), int(cols[j]))
        if any(_dist(xy[j], p.goal) < c.min_separation_m for p in near_start):
            continue  # the same route as one already taken
        path = tree.path_to(dst_rc)
        if path is None:
            continue
        route = route_from_cells(grid, path, start_xy, xy[j], clr, world_cfg)
        length = path_length(route)
        dist = float(straight[j])
        min_clr = float(clearance_at(grid, clr, route).min())
        if not (c.min_geodesic_m <= length <= c.max_geodesic_m and length >= c.min_detour * dist
                and min_clr >= c.clearance_m):
            continue
        tail = route[-1] - route[max(0, len(route) - 11)]
        return StartGoalPair(map_name, k, Pose2D(float(start_xy[0]), float(start_xy[1]), start_heading(route)),
                             Pose2D(float(xy[j, 0]), float(xy[j, 1]), math.atan2(float(tail[1]), float(tail[0]))),
                             length, dist, min_clr)
    return None


def _dist(xy: NDArray[np.float64], pose: Pose2D) -> float:
    return math.hypot(pose.x - float(xy[0]), pose.y - float(xy[1]))
