"""The footprint's collision test and clearance, compiled (numba): stack/sim/collision.py.

The trial's minimum clearance is measured at every 50 Hz tick, and with NumPy each measurement
(the lattice test, then the outline's bilinear distances: a dozen small array operations) cost
~0.1 ms, ~5 % of a trial's compute without prediction (docs/bench/profile). The loops here do
the same floating-point steps in the same order, so every value is the same to the bit
(tests/sim/test_footprint_collision.py holds them against the NumPy form).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray


class FootprintGrid(NamedTuple):
    """What the compiled footprint test reads of a ``CollisionChecker``."""

    dist_m: NDArray[np.float64]  # (H + 2, W + 2) padded centre distances [m], 0 in obstacles
    lattice: NDArray[np.float64]  # (N, 2) body-frame samples filling the footprint [m]
    outline: NDArray[np.float64]  # (M, 2) body-frame samples on its edges [m]
    ox: float  # grid origin [m]
    oy: float
    gc: float  # cos and sin of the grid's yaw
    gs: float
    inv_res: float  # [1/m]
    fast_radius_m: float  # centre distance beyond which the lattice cannot touch an obstacle
    centre_offset_m: float  # body-x of the footprint's centre ahead of the rear axle


@njit(cache=True, nogil=True)
def lattice_hits(f: FootprintGrid, x: float, y: float, c: float, s: float) -> bool:
    """Whether some lattice point of the footprint at the rear-axle pose (x, y, cos c, sin s) lies
    in an obstacle cell (distance 0)."""
    hmax, wmax = f.dist_m.shape[0] - 1, f.dist_m.shape[1] - 1
    body = f.lattice
    for i in range(body.shape[0]):
        wx = (x - f.ox) + c * body[i, 0] - s * body[i, 1]
        wy = (y - f.oy) + s * body[i, 0] + c * body[i, 1]
        gx = (f.gc * wx + f.gs * wy) * f.inv_res + 1.0
        gy = (-f.gs * wx + f.gc * wy) * f.inv_res + 1.0
        col = min(max(int(math.floor(gx)), 0), wmax)
        row = min(max(int(math.floor(gy)), 0), hmax)
        if f.dist_m[row, col] == 0.0:
            return True
    return False


@njit(cache=True, nogil=True)
def outline_distance(f: FootprintGrid, x: float, y: float, c: float, s: float) -> float:
    """The smallest bilinearly interpolated centre distance over the footprint's outline points at
    the rear-axle pose (x, y, cos c, sin s) [m]."""
    d = f.dist_m
    hmax, wmax = d.shape[0] - 1, d.shape[1] - 1
    body = f.outline
    best = math.inf
    for i in range(body.shape[0]):
        wx = (x - f.ox) + c * body[i, 0] - s * body[i, 1]
        wy = (y - f.oy) + s * body[i, 0] + c * body[i, 1]
        gx = (f.gc * wx + f.gs * wy) * f.inv_res + 1.0 - 0.5  # cell centres sit at padded i + 0.5
        gy = (-f.gs * wx + f.gc * wy) * f.inv_res + 1.0 - 0.5
        x0 = min(max(int(math.floor(gx)), 0), wmax - 1)
        y0 = min(max(int(math.floor(gy)), 0), hmax - 1)
        fx = min(max(gx - x0, 0.0), 1.0)
        fy = min(max(gy - y0, 0.0), 1.0)
        top = d[y0, x0] * (1.0 - fx) + d[y0, x0 + 1] * fx
        bottom = d[y0 + 1, x0] * (1.0 - fx) + d[y0 + 1, x0 + 1] * fx
        v = top * (1.0 - fy) + bottom * fy
        if v < best:
            best = v
    return best


@njit(cache=True, nogil=True)
def centre_distance(f: FootprintGrid, x: float, y: float) -> float:
    """Centre distance of the padded cell containing world (x, y) [m]; 0 off the padded grid."""
    wx, wy = x - f.ox, y - f.oy
    col = math.floor((f.gc * wx + f.gs * wy) * f.inv_res) + 1
    row = math.floor((-f.gs * wx + f.gc * wy) * f.inv_res) + 1
    if not (0 <= row <= f.dist_m.shape[0] - 1 and 0 <= col <= f.dist_m.shape[1] - 1):
        return 0.0
    return f.dist_m[int(row), int(col)]


@njit(cache=True, nogil=True)
def collides_at(f: FootprintGrid, x: float, y: float, yaw: float) -> bool:
    """Whether the footprint at the rear-axle pose (x, y, yaw) overlaps an obstacle; the lattice
    is skipped where the footprint centre's cell is farther than ``fast_radius_m`` from all."""
    c, s = math.cos(yaw), math.sin(yaw)
    if centre_distance(f, x + f.centre_offset_m * c, y + f.centre_offset_m * s) > f.fast_radius_m:
        return False
    return lattice_hits(f, x, y, c, s)
