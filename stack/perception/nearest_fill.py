"""The depth filter's fill of invalid pixels from their nearest valid pixel, compiled (numba).

The Sobel pass (stack/perception/depth_filter.py) must see no edge where a valid pixel meets an
invalid one, so invalid pixels take the value of their nearest valid pixel first. Only the
invalid pixels within ``reach`` = ksize // 2 (Chebyshev) of a valid pixel are ever read by a valid
pixel's kernel, and their nearest valid pixel lies within floor(sqrt(2) reach) in each axis: a
local search, where scipy's exact Euclidean transform of the whole frame took ~60 % of the filter's
time (docs/bench.md). Equidistant candidates go to the smallest column, then the smallest row:
scipy's choice (distance_transform_edt's indices), so every valid pixel's Sobel response is the
same. OpenCV's magnitude can move its last bit with the values at invalid pixels nearby, which
the fill now leaves alone; the dropped pixels were the same in 900 rendered frames of six worlds
(tests/perception/test_depth_filter.py holds fill and filter against scipy).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True)
def fill_near_valid(signal: NDArray[np.float32], valid: NDArray[np.bool_], reach: int) -> NDArray[np.float32]:
    """A copy of ``signal`` whose invalid pixels within ``reach`` of a valid one hold their nearest
    valid pixel's value; the other invalid pixels keep theirs."""
    h, w = signal.shape
    out = signal.copy()
    radius = int(math.floor(math.sqrt(2.0) * reach))
    # summed-area table of the valid pixels: whether a (2 reach + 1)^2 box holds one, in 4 reads
    area = np.zeros((h + 1, w + 1), dtype=np.int32)
    for r in range(h):
        for c in range(w):
            area[r + 1, c + 1] = area[r, c + 1] + area[r + 1, c] - area[r, c] + (1 if valid[r, c] else 0)
    for r in range(h):
        r0, r1 = max(r - reach, 0), min(r + reach + 1, h)
        for c in range(w):
            if valid[r, c]:
                continue
            c0, c1 = max(c - reach, 0), min(c + reach + 1, w)
            if area[r1, c1] - area[r0, c1] - area[r1, c0] + area[r0, c0] == 0:
                continue
            best, br, bc = 1 << 30, -1, -1
            for cc in range(max(c - radius, 0), min(c + radius + 1, w)):  # columns first: ties
                for rr in range(max(r - radius, 0), min(r + radius + 1, h)):  # go to the smallest
                    if valid[rr, cc]:
                        d2 = (rr - r) * (rr - r) + (cc - c) * (cc - c)
                        if d2 < best:
                            best, br, bc = d2, rr, cc
            out[r, c] = signal[br, bc]
    return out
