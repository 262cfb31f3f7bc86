"""Compiled point and segment clearance tests (numba), the inner loop of RRT and pruning.

``ClearanceChecker`` (``stack.planning.clearance``) answers every collision query of the
planner: OMPL calls its segment test once per RRT iteration from C++ through Python. In pure
Python one query cost ~40 us (about 6 bilinear reads of the field per sphere-traced segment), so
the paper's 0.05 s RRT budget bought only 400-1,200 iterations on a real building and long routes
failed inside it (docs/results.md, "Real buildings"). These kernels are the same arithmetic,
line by line, compiled: the float32 field is read into float64 exactly as the Python code does,
so a query gives the same answer bit for bit (tests/planning/test_clearance_kernels.py).

Both take the field ``d`` (H, W) float32 [m] and ``frame`` (FRAME_LEN,) float64 packed by
``pack_frame`` (the field's pose, inverse resolution, last cell index, the outside rule, the
required clearance and the relaxed start zone), so a call converts two arrays and a few floats.
``cache=True`` keeps the compiled code in ``__pycache__`` between processes (numba falls back to
its user cache directory where the package is read-only).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

# frame layout
OX, OY, COS, SIN, INV, WMAX, HMAX, OUTSIDE_FREE, RADIUS, RELAX_X, RELAX_Y, RELAX_R, RELAX_CLEAR, \
    HAS_RELAX, STEP = range(15)
FRAME_LEN = 15
CLEAR = -2.0  # trace_segment: the whole segment keeps the clearance


def pack_frame(ox: float, oy: float, yaw: float, resolution: float, width: int, height: int, *,
               outside_free: bool, radius_m: float, relax: tuple[float, float, float, float] | None,
               step_m: float) -> NDArray[np.float64]:
    """The (FRAME_LEN,) parameter vector of the kernels (``relax``: centre x, y, radius,
    clearance inside the zone [m], or None)."""
    f = np.zeros(FRAME_LEN)
    f[OX], f[OY], f[COS], f[SIN] = ox, oy, math.cos(yaw), math.sin(yaw)
    f[INV], f[WMAX], f[HMAX] = 1.0 / resolution, width - 1, height - 1
    f[OUTSIDE_FREE], f[RADIUS], f[STEP] = float(outside_free), radius_m, step_m
    if relax is not None:
        f[RELAX_X], f[RELAX_Y], f[RELAX_R], f[RELAX_CLEAR] = relax
        f[HAS_RELAX] = 1.0
    return f


@njit(cache=True, nogil=True)
def clearance_point(d: NDArray[np.float32], f: NDArray[np.float64], x: float, y: float) -> float:
    """Clearance [m] at one world point: bilinear inside the field, the lower bound
    sqrt(d(q)^2 + |p - q|^2) off it when outside is free, else 0."""
    dx, dy = x - f[OX], y - f[OY]
    gx = (f[COS] * dx + f[SIN] * dy) * f[INV] - 0.5
    gy = (-f[SIN] * dx + f[COS] * dy) * f[INV] - 0.5
    cx = min(max(gx, 0.0), f[WMAX])
    cy = min(max(gy, 0.0), f[HMAX])
    x0 = min(int(cx), int(f[WMAX]) - 1)
    y0 = min(int(cy), int(f[HMAX]) - 1)
    fx, fy = cx - x0, cy - y0
    v00 = np.float64(d[y0, x0])
    v01 = np.float64(d[y0, x0 + 1])
    v10 = np.float64(d[y0 + 1, x0])
    v11 = np.float64(d[y0 + 1, x0 + 1])
    val = (v00 * (1.0 - fx) + v01 * fx) * (1.0 - fy) + (v10 * (1.0 - fx) + v11 * fx) * fy
    if cx == gx and cy == gy:
        return val
    if f[OUTSIDE_FREE] == 0.0:
        return 0.0
    off = math.hypot(gx - cx, gy - cy) / f[INV]
    return math.sqrt(val * val + off * off)


@njit(cache=True, nogil=True)
def _ok(f: NDArray[np.float64], x: float, y: float, c: float) -> bool:
    if c >= f[RADIUS]:
        return True
    if f[HAS_RELAX] == 0.0:
        return False
    return math.hypot(x - f[RELAX_X], y - f[RELAX_Y]) <= f[RELAX_R] and c >= f[RELAX_CLEAR]


@njit(cache=True, nogil=True)
def point_valid(d: NDArray[np.float32], f: NDArray[np.float64], x: float, y: float) -> bool:
    """Whether a world point has the required clearance (or the relaxed one in the start zone)."""
    return _ok(f, x, y, clearance_point(d, f, x, y))


@njit(cache=True, nogil=True)
def trace_segment(d: NDArray[np.float32], f: NDArray[np.float64], ax: float, ay: float,
                  bx: float, by: float) -> float:
    """Sphere-trace a -> b: CLEAR when every point keeps the clearance, else the arc length [m]
    of the last valid sample before the first invalid one (-1.0 when a itself is invalid).
    From a point with clearance c the next (c - threshold) / 2 m cannot turn invalid (the
    interpolated field changes by at most sqrt(3) per metre); steps never drop below STEP."""
    ddx, ddy = bx - ax, by - ay
    length = math.hypot(ddx, ddy)
    ux, uy = (ddx / length, ddy / length) if length > 0 else (0.0, 0.0)
    # The step bound uses the full radius even with a relaxed zone: sized on the zone's lower
    # clearance, steps outside the zone overshot thin obstacles (test_clearance_kernels found it).
    thr = f[RADIUS]
    s, last = 0.0, -1.0
    while True:
        x, y = ax + ux * s, ay + uy * s
        c = clearance_point(d, f, x, y)
        if not _ok(f, x, y, c):
            return last
        if s >= length:
            return CLEAR
        last = s
        s = min(s + max(0.5 * (c - thr), f[STEP]), length)


@njit(cache=True, nogil=True)
def segment_min_clearance(d: NDArray[np.float32], f: NDArray[np.float64], ax: float, ay: float,
                          bx: float, by: float) -> float:
    """The least clearance [m] at samples at most STEP apart from a to b (both included)."""
    length = math.hypot(bx - ax, by - ay)
    n = max(int(math.ceil(length / f[STEP])), 1)
    least = math.inf
    for i in range(n + 1):
        t = i / n
        least = min(least, clearance_point(d, f, ax + t * (bx - ax), ay + t * (by - ay)))
    return least
