"""A grid route to the goal for the cycles in which RRT finds none (not in the paper).

The paper's RRT (Sec. IV-B-3: at most 0.05 s and 20,000 iterations) reaches a goal through open,
mostly unknown space at once, but on a long route through doors and corridors that are *known*
— a real building's map, or the whole map known — its budget runs out first: with this
project's Python validity checker 0.05 s is 400-1,200 iterations. On MIT Building 31 with the
map known, routes of 15-35 m ended as ``planner_failure`` with every cycle's RRT failing from
the start pose, and the same trial with a 0.5 s RRT budget reaches its goal
(``missions/buildings.toml``, docs/results.md, "Real buildings").

The guide is a least-cost search on the 8-connected grid of cell centres ``guide_cell_m`` apart
whose clearance on the planning map's field is at least the RRT obstacle radius (unknown space
free, as for RRT), from the RRT start to the goal, each snapped to the nearest valid cell within
1.5 guide cells. Its polyline is then held to exactly the RRT's own segment test, so the cycle
treats it as an RRT path: pruning and G2CBS shorten and smooth it, and the next cycle's warm start
reuses it. Paid only in cycles that have no earlier path still clear to the goal
(``RRTConfig.guide_seeds``) or whose RRT failed. The search is compiled A* that reads the field
only where it goes (``guide_kernel.py``); the graph over the whole field and scipy's Dijkstra to
every node that it replaced took 20-37 ms a call on a 36 x 16 m crop (docs/bench.md).

Centred (``prefer_m``): an edge costs its length times ``1 + weight * max(0, prefer_m - c) /
prefer_m``, c the lesser clearance of its two cells, so where a corridor or door is narrower than
2 x ``prefer_m`` the route keeps to its middle, and elsewhere stays ``prefer_m`` off the walls;
the simplification keeps that clearance (up to ``prefer_m``), as the prune does.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from stack.planning.clearance import ClearanceChecker
from stack.planning.guide_kernel import grid_route


def guide_path(checker: ClearanceChecker, start_xy: NDArray[np.float64], goal_xy: NDArray[np.float64],
               cell_m: float, *, prefer_m: float = 0.0, weight: float = 0.0) -> NDArray[np.float64] | None:
    """(N, 2) polyline start -> goal [m] whose every segment passes ``checker``, or None;
    ``prefer_m`` and ``weight`` centre it (module docstring)."""
    f = checker.field
    h, w = f.distance_m.shape
    extent = np.array([w * f.resolution, h * f.resolution])
    n_x, n_y = max(int(extent[0] / cell_m), 2), max(int(extent[1] / cell_m), 2)
    step_x, step_y = float(extent[0] / n_x), float(extent[1] / n_y)
    o = f.origin
    lattice = np.array([o.x, o.y, math.cos(o.yaw), math.sin(o.yaw), step_x, step_y])
    ends = np.vstack([np.asarray(start_xy, dtype=np.float64), np.asarray(goal_xy, dtype=np.float64)])
    near = o.inverse_transform(ends) / np.array([step_x, step_y])  # (col, row), fractional
    rc = np.stack([np.clip(np.floor(near[:, 1]), 0, n_y - 1), np.clip(np.floor(near[:, 0]), 0, n_x - 1)],
                  axis=1).astype(np.int64)
    centred = prefer_m > checker.radius_m and weight > 0
    route, route_clear = grid_route(*checker.kernel_args, lattice, n_x, n_y, ends[0], rc[0], ends[1], rc[1],
                                    1.5 * cell_m, float(prefer_m) if centred else 0.0,
                                    float(weight) if centred else 0.0)
    if len(route) == 0:
        return None
    room = None
    if centred:  # the clearance along the route, start and goal included
        room = np.concatenate([[checker.clearance_at(float(ends[0, 0]), float(ends[0, 1]))], route_clear,
                               [checker.clearance_at(float(ends[1, 0]), float(ends[1, 1]))]])
    pts = o.transform(np.stack([(route % n_x + 0.5) * step_x, (route // n_x + 0.5) * step_y], axis=1))
    path = _simplify(np.vstack([ends[0], pts, ends[1]]), checker, room, prefer_m)
    for a, b in zip(path[:-1], path[1:], strict=True):
        if not checker.segment_valid(a, b):
            return None
    return path


def _simplify(path: NDArray[np.float64], checker: ClearanceChecker, room: NDArray[np.float64] | None = None,
              prefer_m: float = 0.0) -> NDArray[np.float64]:
    """Drop cell centres a straight segment can skip (greedy, keeps the ends): fewer vertices for
    pruning and G2CBS, and no staircase of 0.1 m steps. With ``room`` (the (N,) clearance of the
    vertices), a skip keeps min(prefer_m, the least room between its ends) too."""

    def skips(i: int, j: int) -> bool:
        if not checker.segment_valid(path[i], path[j]):
            return False
        if room is None:
            return True
        need = min(prefer_m, float(room[i:j + 1].min()))
        return checker.segment_clearance(path[i], path[j]) >= need - 1e-6

    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not skips(i, j):
            j = (i + 1 + j) // 2 if j - i > 8 else j - 1
        out.append(path[j])
        i = j
    return np.array(out)
