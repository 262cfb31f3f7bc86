"""A grid route to the goal for the cycles in which RRT finds none (not in the paper).

The paper's RRT (Sec. IV-B-3: at most 0.05 s and 20,000 iterations) reaches a goal through open,
mostly unknown space at once, but on a long route through doors and corridors that are *known*
— a real building's map, or the whole map known — its budget runs out first: with this
project's Python validity checker 0.05 s is 400-1,200 iterations. On MIT Building 31 with the
map known, routes of 15-35 m ended as ``planner_failure`` with every cycle's RRT failing from
the start pose, and the same trial with a 0.5 s RRT budget reaches its goal
(``missions/buildings.toml``, docs/results.md, "Real buildings").

The guide is Dijkstra on the 8-connected grid of cell centres ``guide_cell_m`` apart whose
clearance on the planning map's field is at least the RRT obstacle radius (unknown space free,
as for RRT), from the RRT start to the goal, each snapped to the nearest valid cell within one
guide cell. Its polyline is then held to exactly the RRT's own segment test, so the cycle treats
it as an RRT path: pruning and G2CBS shorten and smooth it, and the next cycle's warm start
reuses it. Cost: the graph over the cropped field (robot-goal box + margin) at 0.1 m cells,
~10k-100k nodes, 20-120 ms on the development buildings, paid only in cycles that have no
earlier path still clear to the goal (``RRTConfig.guide_seeds``) or whose RRT failed.

Centred (``prefer_m``): an edge costs its length times ``1 + weight * max(0, prefer_m - c) /
prefer_m``, c the lesser clearance of its two cells, so where a corridor or door is narrower than
2 x ``prefer_m`` the route keeps to its middle, and elsewhere stays ``prefer_m`` off the walls;
the simplification keeps that clearance (up to ``prefer_m``), as the prune does.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse import csgraph

from stack.planning.clearance import ClearanceChecker

_STEPS = ((0, 1), (1, 0), (1, 1), (1, -1))  # (drow, dcol); the graph is undirected


def guide_path(checker: ClearanceChecker, start_xy: NDArray[np.float64], goal_xy: NDArray[np.float64],
               cell_m: float, *, prefer_m: float = 0.0, weight: float = 0.0) -> NDArray[np.float64] | None:
    """(N, 2) polyline start -> goal [m] whose every segment passes ``checker``, or None;
    ``prefer_m`` and ``weight`` centre it (module docstring)."""
    f = checker.field
    h, w = f.distance_m.shape
    extent = np.array([w * f.resolution, h * f.resolution])
    n_x, n_y = max(int(extent[0] / cell_m), 2), max(int(extent[1] / cell_m), 2)
    gx = (np.arange(n_x) + 0.5) * extent[0] / n_x
    gy = (np.arange(n_y) + 0.5) * extent[1] / n_y
    local = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)  # (n_y * n_x, 2) in the field's frame
    centres = f.origin.transform(local)
    valid = checker.valid_many(centres).reshape(n_y, n_x)
    centred = prefer_m > checker.radius_m and weight > 0
    clear = checker.clearance_many(centres).reshape(n_y, n_x) if centred else None
    s = _snap(centres, valid, start_xy, cell_m)
    g = _snap(centres, valid, goal_xy, cell_m)
    if s is None or g is None:
        return None
    index = np.full(valid.shape, -1, dtype=np.int64)
    cells = np.flatnonzero(valid)
    index.flat[cells] = np.arange(len(cells))
    rows, cols, weights = [], [], []
    for dr, dc in _STEPS:
        r0, r1 = max(0, -dr), n_y - max(0, dr)
        c0, c1 = max(0, -dc), n_x - max(0, dc)
        a = index[r0:r1, c0:c1]
        b = index[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        ok = (a >= 0) & (b >= 0)
        rows.append(a[ok])
        cols.append(b[ok])
        step = math.hypot(dr * extent[1] / n_y, dc * extent[0] / n_x)
        if clear is not None:
            c = np.minimum(clear[r0:r1, c0:c1], clear[r0 + dr:r1 + dr, c0 + dc:c1 + dc])[ok]
            weights.append(step * (1.0 + weight * np.maximum(prefer_m - c, 0.0) / prefer_m))
        else:
            weights.append(np.full(int(ok.sum()), step))
    graph = sp.csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(len(cells), len(cells)))
    src, dst = int(index.flat[s]), int(index.flat[g])
    dist, pred = csgraph.dijkstra(graph, directed=False, indices=src, return_predecessors=True)
    if not math.isfinite(dist[dst]):
        return None
    chain = [dst]
    while chain[-1] != src:
        chain.append(int(pred[chain[-1]]))
    route = cells[np.array(chain[::-1])]
    pts = centres[route]
    room = None
    if clear is not None:  # the clearance along the route, start and goal included
        ends = [checker.clearance_at(float(p[0]), float(p[1])) for p in (start_xy, goal_xy)]
        room = np.concatenate([[ends[0]], clear.ravel()[route], [ends[1]]])
    path = _simplify(np.vstack([np.asarray(start_xy, dtype=np.float64), pts, np.asarray(goal_xy, dtype=np.float64)]),
                     checker, room, prefer_m)
    for a, b in zip(path[:-1], path[1:], strict=True):
        if not checker.segment_valid(a, b):
            return None
    return path


def _snap(centres: NDArray[np.float64], valid: NDArray[np.bool_], xy: NDArray[np.float64],
          cell_m: float) -> int | None:
    """The flat index of the valid cell centre nearest ``xy`` within 1.5 guide cells, or None."""
    d = np.hypot(centres[:, 0] - float(xy[0]), centres[:, 1] - float(xy[1]))
    d[~valid.ravel()] = np.inf
    k = int(np.argmin(d))
    return k if d[k] <= 1.5 * cell_m else None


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
