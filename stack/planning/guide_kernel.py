"""The compiled search of the grid guide (numba): A* on the implicit 8-connected lattice of guide
cell centres, validity and clearance read from the field only where the search goes.

The guide (``guide.py``) had built the whole graph over the field (~57k nodes and ~226k edges on
a 36 x 16 m building crop: every centre's validity and clearance, a scipy CSR matrix) and run
scipy's Dijkstra to every node, 20-37 ms a call, twice in some cycles: the planning cycle's
p99 (docs/bench.md). Here the same edge costs (length x the centring factor) are searched from
the start towards the goal only, with the lattice distance as the heuristic (consistent: an
edge never costs less than its length), so the route costs what Dijkstra's does; among routes
of equal cost it may pick another one.

Validity and clearance are ``clearance_kernels``' point tests, the arithmetic of
``ClearanceChecker.valid_many`` / ``clearance_many`` point for point. A centre's world position is
computed where the search reads it (``lattice``: the field's origin x, y, cos and sin of its yaw,
and the two cell steps), as ``Pose2D.transform`` computes it, so no array of every centre is built.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stack.planning.clearance_kernels import _ok, clearance_point

_UNSEEN, _VALID, _INVALID = 0, 1, 2


@njit(cache=True, nogil=True)
def centre_xy(lattice: NDArray[np.float64], n_x: int, k: int) -> tuple[float, float]:  # pragma: no cover
    """World position [m] of centre k (row-major, n_x a row)."""
    lx = (k % n_x + 0.5) * lattice[4]
    ly = (k // n_x + 0.5) * lattice[5]
    return lattice[0] + lattice[2] * lx - lattice[3] * ly, lattice[1] + lattice[3] * lx + lattice[2] * ly


@njit(cache=True, nogil=True)
def _look(d: NDArray[np.float32], f: NDArray[np.float64], lattice: NDArray[np.float64], n_x: int, k: int,
          state: NDArray[np.int8], clear: NDArray[np.float64]) -> bool:  # pragma: no cover - compiled
    """Whether centre k is valid (its clearance cached in ``clear``)."""
    if state[k] == _UNSEEN:
        x, y = centre_xy(lattice, n_x, k)
        c = clearance_point(d, f, x, y)
        clear[k] = c
        state[k] = _VALID if _ok(f, x, y, c) else _INVALID
    return state[k] == _VALID


@njit(cache=True, nogil=True)
def _snap(d: NDArray[np.float32], f: NDArray[np.float64], lattice: NDArray[np.float64], n_x: int, n_y: int,
          x: float, y: float, near_r: int, near_c: int, reach_m: float, state: NDArray[np.int8],
          clear: NDArray[np.float64]) -> int:  # pragma: no cover - compiled
    """The flat index of the valid centre nearest (x, y) within ``reach_m`` (the first in flat
    order on ties), looked for within 3 cells of (near_r, near_c); -1 if none."""
    best, best_d = -1, math.inf
    for r in range(max(near_r - 3, 0), min(near_r + 4, n_y)):
        for c in range(max(near_c - 3, 0), min(near_c + 4, n_x)):
            k = r * n_x + c
            cx, cy = centre_xy(lattice, n_x, k)
            dist = math.hypot(cx - x, cy - y)
            if dist <= reach_m and dist < best_d and _look(d, f, lattice, n_x, k, state, clear):
                best, best_d = k, dist
    return best


@njit(cache=True, nogil=True)
def _push(keys: NDArray[np.float64], nodes: NDArray[np.int64], size: int, key: float,
          node: int) -> int:  # pragma: no cover - compiled
    i = size
    keys[i], nodes[i] = key, node
    while i > 0:
        parent = (i - 1) // 2
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        nodes[parent], nodes[i] = nodes[i], nodes[parent]
        i = parent
    return size + 1


@njit(cache=True, nogil=True)
def _pop(keys: NDArray[np.float64], nodes: NDArray[np.int64], size: int) -> tuple[int, int]:  # pragma: no cover
    top = nodes[0]
    size -= 1
    keys[0], nodes[0] = keys[size], nodes[size]
    i = 0
    while True:
        left, right, m = 2 * i + 1, 2 * i + 2, i
        if left < size and keys[left] < keys[m]:
            m = left
        if right < size and keys[right] < keys[m]:
            m = right
        if m == i:
            break
        keys[m], keys[i] = keys[i], keys[m]
        nodes[m], nodes[i] = nodes[i], nodes[m]
        i = m
    return top, size


@njit(cache=True, nogil=True)
def grid_route(d: NDArray[np.float32], f: NDArray[np.float64], lattice: NDArray[np.float64], n_x: int, n_y: int,
               start: NDArray[np.float64], start_rc: NDArray[np.int64],
               goal: NDArray[np.float64], goal_rc: NDArray[np.int64], reach_m: float, prefer_m: float,
               weight: float) -> tuple[NDArray[np.int64], NDArray[np.float64]]:  # pragma: no cover - compiled
    """The least-cost route's centre indices (row-major, n_y x n_x) from the valid centre nearest
    ``start`` to the one nearest ``goal`` (each within ``reach_m``; ``*_rc`` the row and column
    near them), and the clearance at each; empty when either has none or no route joins them.
    An edge costs its length, times 1 + weight * max(0, prefer_m - c) / prefer_m (c the lesser
    clearance of its ends) when prefer_m > 0 and weight > 0."""
    n = n_x * n_y
    state = np.zeros(n, dtype=np.int8)
    clear = np.zeros(n)
    empty = (np.empty(0, dtype=np.int64), np.empty(0))
    src = _snap(d, f, lattice, n_x, n_y, start[0], start[1], start_rc[0], start_rc[1], reach_m, state, clear)
    dst = _snap(d, f, lattice, n_x, n_y, goal[0], goal[1], goal_rc[0], goal_rc[1], reach_m, state, clear)
    if src < 0 or dst < 0:
        return empty
    centred = prefer_m > 0.0 and weight > 0.0
    step_x, step_y = lattice[4], lattice[5]
    diag = math.hypot(step_y, step_x)
    gr, gc = dst // n_x, dst % n_x
    cost = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    keys = np.empty(8 * n + 1)
    nodes = np.empty(8 * n + 1, dtype=np.int64)
    cost[src] = 0.0
    size = _push(keys, nodes, 0, 0.0, src)
    while size > 0:
        u, size = _pop(keys, nodes, size)
        if closed[u]:
            continue
        closed[u] = True
        if u == dst:
            break
        ur, uc = u // n_x, u % n_x
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                r, c = ur + dr, uc + dc
                if (dr == 0 and dc == 0) or r < 0 or r >= n_y or c < 0 or c >= n_x:
                    continue
                v = r * n_x + c
                if closed[v] or not _look(d, f, lattice, n_x, v, state, clear):
                    continue
                step = math.hypot(dr * step_y, dc * step_x)
                if centred:
                    lesser = min(clear[u], clear[v])
                    step *= 1.0 + weight * max(prefer_m - lesser, 0.0) / prefer_m
                g = cost[u] + step
                if g < cost[v]:
                    cost[v], parent[v] = g, u
                    mr, mc = abs(gr - r), abs(gc - c)
                    k = min(mr, mc)
                    h = k * diag + (mc - k) * step_x + (mr - k) * step_y
                    size = _push(keys, nodes, size, g + h * (1.0 - 1e-9), v)
    if not closed[dst]:
        return empty
    count, k = 1, dst
    while k != src:
        k = parent[k]
        count += 1
    route = np.empty(count, dtype=np.int64)
    k = dst
    for i in range(count - 1, -1, -1):
        route[i] = k
        k = parent[k]
    return route, clear[route]
