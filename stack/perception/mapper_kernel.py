"""The mapper's per-frame work, compiled (numba): the steps 1-4 of stack/perception/mapper.py.

At the camera's 15 Hz (MapperConfig.rate_hz) integrating frames was about half of a trial's
compute without prediction (docs/bench.md): the NumPy form sorted every point of a frame by image
column and distance to find each column's farthest point, and built index arrays for the rays.
The loops here visit each point and each ray cell once. Every floating-point step is the NumPy
form's, in its order, so the map is the same cell for cell (tests/perception/test_mapper_kernel.py
holds it against that form).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True)
def project(depth: NDArray[np.float32], left_n: NDArray[np.float64], up_n: NDArray[np.float64],
            vi: NDArray[np.intp], ui: NDArray[np.intp], range2: float, height_m: float, obstacle_min: float,
            obstacle_max: float, res: float, cam_x: float, cam_y: float, cos_yaw: float,
            sin_yaw: float) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.intp], NDArray[np.float64]]:
    """Steps 1-2: the kept points of a frame (obstacles and floor within range) in world xy [m],
    whether each is an obstacle (binned half a cell beyond the surface), its image column and its
    horizontal distance from the camera [m]."""
    n = vi.size
    xy = np.empty((n, 2))
    obstacle = np.empty(n, dtype=np.bool_)
    column = np.empty(n, dtype=np.intp)
    horiz = np.empty(n)
    m = 0
    for i in range(n):
        z = np.float64(depth[vi[i], ui[i]])
        if not z > 0:
            continue
        left, up_rel = left_n[i] * z, up_n[i] * z
        if z * z + left * left + up_rel * up_rel > range2:
            continue
        up = up_rel + height_m
        is_obstacle = obstacle_min <= up <= obstacle_max
        if not is_obstacle and not up < obstacle_min:
            continue  # above the obstacle band: ignored
        h = math.hypot(z, left)
        scale = 1.0 + (0.5 * res / max(h, 1e-9) if is_obstacle else 0.0)
        px, py = z * scale, left * scale
        xy[m, 0] = cam_x + cos_yaw * px - sin_yaw * py
        xy[m, 1] = cam_y + sin_yaw * px + cos_yaw * py
        obstacle[m], column[m], horiz[m] = is_obstacle, ui[i], h
        m += 1
    return xy[:m], obstacle[:m], column[:m], horiz[:m]


@njit(cache=True, nogil=True)
def update(win: NDArray[np.float32], xy: NDArray[np.float64], obstacle: NDArray[np.bool_],
           column: NDArray[np.intp], horiz: NDArray[np.float64], origin_x: float, origin_y: float, res: float,
           c0: int, r0: int, cam_gx: float, cam_gy: float, noise_min_points: int, log_odds_hit: float,
           log_odds_miss: float, log_odds_min: float, log_odds_max: float) -> None:
    """Steps 3-4 in place on ``win`` (the map's window of this frame, cell (r0, c0) at its corner):
    hits (through the noise filter), free cells of the floor points and of one ray per image
    column to its farthest point, each cell updated once, a hit winning over a miss; then clamped."""
    h, w = win.shape
    n = xy.shape[0]
    rows = np.empty(n, dtype=np.intp)
    cols = np.empty(n, dtype=np.intp)
    for i in range(n):
        cols[i] = int(math.floor((xy[i, 0] - origin_x) / res - c0))
        rows[i] = int(math.floor((xy[i, 1] - origin_y) / res - r0))
    hit = np.zeros((h, w), dtype=np.bool_)
    miss = np.zeros((h, w), dtype=np.bool_)
    if noise_min_points > 1:  # the obstacle points in each cell's 3 x 3 neighbourhood
        count = np.zeros((h, w), dtype=np.intp)
        for i in range(n):
            if obstacle[i]:
                count[rows[i], cols[i]] += 1
    for i in range(n):
        r, c = rows[i], cols[i]
        if not obstacle[i]:
            miss[r, c] = True
        elif noise_min_points <= 1:
            hit[r, c] = True
        else:
            near = 0
            for rr in range(max(r - 1, 0), min(r + 2, h)):
                for cc in range(max(c - 1, 0), min(c + 2, w)):
                    near += count[rr, cc]
            if near >= noise_min_points:
                hit[r, c] = True
    # the farthest point of each image column (the last of equals, as a stable sort leaves it)
    n_columns = 0
    for i in range(n):
        n_columns = max(n_columns, column[i] + 1)
    far = np.full(n_columns, -1, dtype=np.intp)
    for i in range(n):
        j = far[column[i]]
        if j < 0 or horiz[i] >= horiz[j]:
            far[column[i]] = i
    for j in far:
        if j < 0:
            continue
        tr, tc = rows[j], cols[j]
        dx, dy = (tc + 0.5) - cam_gx, (tr + 0.5) - cam_gy
        steps = max(int(math.ceil(math.hypot(dx, dy) / 0.5)), 1)
        for k in range(steps):
            t = k / steps
            c = int(math.floor(cam_gx + t * dx))
            r = int(math.floor(cam_gy + t * dy))
            if r != tr or c != tc:
                miss[r, c] = True
    up, down = np.float32(log_odds_hit), np.float32(log_odds_miss)
    lo, hi = np.float32(log_odds_min), np.float32(log_odds_max)
    for r in range(h):
        for c in range(w):
            if hit[r, c]:
                win[r, c] = min(max(win[r, c] + up, lo), hi)
            elif miss[r, c]:
                win[r, c] = min(max(win[r, c] + down, lo), hi)
