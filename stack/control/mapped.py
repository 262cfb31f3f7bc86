"""How far a path runs through mapped space: where the DT's path-offset term may hold the car.

The smoothed path is planned with unknown space free (the paper's optimism), so where it crosses
unknown space it is a guess; held to that guess through blind turns at 3 m/s without prediction
the car hit walls (docs/results.md). A path point counts as mapped when no unknown cell within
``radius_m`` can be seen from it: an unknown cell behind an occupied one (the far side of a wall,
which no sensor sees and no SLAM map fills) does not count, so a seen wall does not switch the term
off beside it. Sight is tested along the straight segment from the point's cell to the unknown
cell, sampled every half cell.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stack.core import OCCUPIED, UNKNOWN, OccupancyGrid, Path


@lru_cache(maxsize=8)
def _disc(k: int) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """Offsets (dr, dc) of the cells within k cells of the centre, and for each the offsets' indices
    of the cells its sight line crosses (padded with -1): (P,), (P,), (P, M)."""
    r, c = np.mgrid[-k:k + 1, -k:k + 1]
    keep = r * r + c * c <= k * k
    dr, dc = r[keep].astype(np.intp), c[keep].astype(np.intp)
    index = {(int(a), int(b)): i for i, (a, b) in enumerate(zip(dr.tolist(), dc.tolist(), strict=True))}
    width = 2 * k
    rays = np.full((len(dr), width), -1, dtype=np.intp)
    for i, (a, b) in enumerate(zip(dr.tolist(), dc.tolist(), strict=True)):
        steps = 2 * max(abs(a), abs(b))
        crossed: list[int] = []
        for j in range(1, steps):
            cell = (round(a * j / steps), round(b * j / steps))
            n = index.get(cell, -1)  # a rounded cell just outside the disc: not looked at
            if cell != (0, 0) and cell != (a, b) and n >= 0:
                if n not in crossed:
                    crossed.append(n)
        rays[i, :len(crossed)] = crossed
    return dr, dc, rays


@njit(cache=True, nogil=True)
def _first_seen_unknown(data: NDArray[np.int8], rows: NDArray[np.intp], cols: NDArray[np.intp], k: int,
                        dr: NDArray[np.intp], dc: NDArray[np.intp], rays: NDArray[np.intp]) -> int:  # pragma: no cover
    """The first point (rows[i], cols[i]) whose disc leaves the grid or holds an unknown cell with no
    occupied cell on its sight line; -1 if none. Stops at that point: the path beyond is not read."""
    h, w = data.shape
    for i in range(rows.shape[0]):
        r, c = rows[i], cols[i]
        if r < k or r >= h - k or c < k or c >= w - k:
            return i
        for p in range(dr.shape[0]):
            if data[r + dr[p], c + dc[p]] != UNKNOWN:
                continue
            blocked = False
            for j in range(rays.shape[1]):
                q = rays[p, j]
                if q < 0:  # the padding after the crossed cells
                    break
                if data[r + dr[q], c + dc[q]] == OCCUPIED:
                    blocked = True
                    break
            if not blocked:
                return i
    return -1


def first_unmapped(grid: OccupancyGrid, xy: NDArray[np.float64], radius_m: float) -> int | None:
    """Index of the first of the (N, 2) points ``xy`` from which an unknown cell within
    ``radius_m`` is in sight (or whose disc leaves the grid); None when every point is mapped.
    Compiled (numba): a loop that stops at the first such point; the NumPy form read every
    point's disc, ~3 ms a cycle (docs/bench.md)."""
    k = math.ceil(radius_m / grid.resolution)
    dr, dc, rays = _disc(k)
    rows, cols = grid.world_to_cell(xy)
    i = _first_seen_unknown(np.ascontiguousarray(grid.data), np.ascontiguousarray(rows, dtype=np.intp),
                            np.ascontiguousarray(cols, dtype=np.intp), k, dr, dc, rays)
    return None if i < 0 else int(i)


def mapped_until(grid: OccupancyGrid, path: Path, s_from: float, s_to: float, radius_m: float,
                 step_m: float = 0.1) -> float | None:
    """The arc length in [s_from, s_to] at which ``path`` first leaves mapped space (every
    ``step_m``); None when it stays mapped up to s_to."""
    s = np.arange(s_from, s_to + step_m, step_m)
    pts = np.stack([np.interp(s, path.s, path.xy[:, 0]), np.interp(s, path.s, path.xy[:, 1])], axis=1)
    i = first_unmapped(grid, pts, radius_m)
    return None if i is None else float(s[i])
