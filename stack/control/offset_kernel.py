"""The compiled inner loop of ``window.path_offset_values`` (numba): each window sample's signed
offset from its nearest segment of the resampled path.

In numpy the (samples x segments) arrays (4,096 x ~50, several temporaries) cost 3-9 ms a
solve, most of the path term's share of the DT cycle (docs/bench.md). This is the same
arithmetic, element by element and in the same order, compiled without fast-math, so the values
are the numpy expression's bit for bit (tests/control/test_control_window.py): trials with the
term repeat exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True)
def signed_offsets(gx: NDArray[np.float64], gy: NDArray[np.float64], a: NDArray[np.float64],
                   ab: NDArray[np.float64], cap: float) -> NDArray[np.float64]:  # pragma: no cover - compiled
    """(Q,) offsets of the query points (gx, gy) from segments a[m] + t ab[m], t in [0, 1]:
    the nearest segment's distance (the first on ties), signed by the side of its direction it
    lies on (left positive), clipped to [-cap, cap] [m]."""
    q, m = gx.shape[0], a.shape[0]
    out = np.empty(q)
    inv = np.empty(m)
    for j in range(m):
        inv[j] = ab[j, 0] * ab[j, 0] + ab[j, 1] * ab[j, 1]
    for i in range(q):
        best = np.inf
        bx = by = 0.0
        bj = 0
        for j in range(m):
            qx = gx[i] - a[j, 0]
            qy = gy[i] - a[j, 1]
            t = (qx * ab[j, 0] + qy * ab[j, 1]) / inv[j]
            t = min(max(t, 0.0), 1.0)
            ex = qx - t * ab[j, 0]
            ey = qy - t * ab[j, 1]
            d2 = ex * ex + ey * ey
            if d2 < best:
                best, bx, by, bj = d2, ex, ey, j
        qx = gx[i] - a[bj, 0]
        qy = gy[i] - a[bj, 1]
        cross = ab[bj, 0] * qy - ab[bj, 1] * qx
        side = 1.0 if cross > 0 else (-1.0 if cross < 0 else 0.0)
        out[i] = min(max(side * math.hypot(bx, by), -cap), cap)
    return out
