"""The depth camera's ray march, column fill, mixed-pixel edges and noise, compiled (numba):
stack/sim/depth_camera.py.

Rendering was ~14 % of a trial's compute without prediction (docs/bench/profile): the NumPy form
gathered every half-cell sample of every column's ray, a few hundred per column, although a ray
stops at its first wall. The loops here stop there. Every floating-point step is the NumPy form's
in its order (float32 sample positions truncated to cells, the exact DDA entry in float64), so
each frame is the same to the bit (tests/sim/test_depth_kernel.py holds it against that form).
The random draws (mixed pixels, noise) stay with NumPy's generator, in their order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True)
def _wall_after(walls: NDArray[np.bool_], g0: float, g1: float, dx: float, dy: float, t: float) -> bool:
    """Whether the padded cell just after ray parameter ``t`` [cells] is a wall (False for inf)."""
    if not math.isfinite(t):
        return False
    tt = t + 1e-7
    h2, w2 = walls.shape
    col = min(max(int(math.floor(g0 + dx * tt)) + 1, 0), w2 - 1)
    row = min(max(int(math.floor(g1 + dy * tt)) + 1, 0), h2 - 1)
    return walls[row, col]


@njit(cache=True, nogil=True)
def _crossing(o: float, d: float, t_prev: float, t_hit: float) -> float:
    """The first cell-boundary crossing of one axis in (t_prev, t_hit] [cells]; inf if none."""
    p = o + d * t_prev
    if d > 0:
        t_b = (math.floor(p) + 1.0 - o) / d
    elif d < 0:
        t_b = (math.floor(p) - o) / d
    else:
        t_b = math.inf
    return t_b if (t_b > t_prev and t_b <= t_hit) else math.inf


@njit(cache=True, nogil=True)
def wall_range(walls: NDArray[np.bool_], g0: float, g1: float, dx: NDArray[np.float64],
               dy: NDArray[np.float64], t: NDArray[np.float64], t32: NDArray[np.float32],
               res: float) -> NDArray[np.float64]:
    """(W,) horizontal range to the first wall cell along each ray [m]; inf where none is met.

    ``walls`` is the padded wall mask, (g0, g1) the camera in unpadded grid coordinates [cells],
    (dx, dy) each ray's direction in the grid frame, ``t`` / ``t32`` the sample distances [cells].
    """
    h2, w2 = walls.shape
    o0 = np.float32(g0 + 1.0)
    o1 = np.float32(g1 + 1.0)
    out = np.full(dx.size, np.inf)
    for i in range(dx.size):
        dx32, dy32 = np.float32(dx[i]), np.float32(dy[i])
        for k in range(t.size):
            col = min(max(int(np.int32(o0 + dx32 * t32[k])), 0), w2 - 1)
            row = min(max(int(np.int32(o1 + dy32 * t32[k])), 0), h2 - 1)
            if walls[row, col]:
                t_prev = t[k - 1] if k > 0 else 0.0
                t_hit = t[k]
                a = _crossing(g0, dx[i], t_prev, t_hit)
                b = _crossing(g1, dy[i], t_prev, t_hit)
                first, second = min(a, b), max(a, b)
                enter = first
                if math.isfinite(second) and not _wall_after(walls, g0, g1, dx[i], dy[i], first):
                    enter = second
                if not math.isfinite(enter):
                    enter = t_prev
                out[i] = enter * res
                break
    return out


@njit(cache=True, nogil=True)
def fill_columns(z_wall: NDArray[np.float64], y_down: NDArray[np.float64], z_floor: NDArray[np.float64],
                 height_m: float, wall_height_m: float) -> NDArray[np.float64]:
    """(H, W) noise-free z-depth: in each row the wall where it is nearer than the floor and its
    top above the ray, else the floor (inf above the horizon)."""
    h, w = y_down.size, z_wall.size
    z = np.empty((h, w))
    for v in range(h):
        for u in range(w):
            zw = z_wall[u]
            if zw < z_floor[v] and height_m - y_down[v] * zw <= wall_height_m:
                z[v, u] = zw
            else:
                z[v, u] = z_floor[v]
    return z


@njit(cache=True, nogil=True)
def depth_edges(z: NDArray[np.float64], jump_ratio: float) -> tuple[NDArray[np.intp], NDArray[np.intp],
                                                                     NDArray[np.float64], NDArray[np.float64]]:
    """The horizontal pixel pairs (row, left column) that straddle a depth discontinuity, in
    row-major order (NumPy's ``nonzero``), with the nearer and the farther depth of each."""
    h, w = z.shape
    n_max = h * (w - 1)
    rows = np.empty(n_max, dtype=np.intp)
    cols = np.empty(n_max, dtype=np.intp)
    near = np.empty(n_max)
    far = np.empty(n_max)
    m = 0
    for v in range(h):
        for u in range(w - 1):
            a, b = z[v, u], z[v, u + 1]
            lo, hi = min(a, b), max(a, b)
            if math.isfinite(hi) and hi - lo > jump_ratio * lo:
                rows[m], cols[m], near[m], far[m] = v, u, lo, hi
                m += 1
    return rows[:m], cols[:m], near[:m], far[:m]


@njit(cache=True, nogil=True)
def noisy_depth(z: NDArray[np.float64], normals: NDArray[np.float64], std_at_1m: float, range_m: float,
                min_range_m: float) -> NDArray[np.float32]:
    """The frame as the camera reports it: z + normals x std_at_1m x z^2 where z has a surface,
    0 (no return) where it has none or the noisy depth is out of [min_range_m, range_m]."""
    h, w = z.shape
    out = np.empty((h, w), dtype=np.float32)
    for v in range(h):
        for u in range(w):
            zi = z[v, u]
            finite = math.isfinite(zi)
            zz = zi if finite else 0.0
            zn = zi + normals[v, u] * (std_at_1m * (zz * zz))
            out[v, u] = np.float32(zn) if (finite and zn <= range_m and zn >= min_range_m) else np.float32(0.0)
    return out
