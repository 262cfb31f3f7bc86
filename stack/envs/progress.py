"""Progress along a world's reference route: the arc length of the car's projection onto it.

The route (``World.route``, a polyline resampled every ~0.1 m) is the reward's yardstick: the
distance to the goal would reward driving into the wall of an L-turn's corner. The projection
is the nearest point over the segments within a window around the last one (``behind`` segments
back, ``ahead`` forward), so a route that folds back on itself (a T-junction, a room chain) is
followed rather than short-cut, and a step costs a few dozen segment tests, not the whole route.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stack.core import ConfigError


class RouteProgress:
    """Arc length along one route of the nearest point to the car, tracked from step to step."""

    def __init__(self, route: NDArray[np.float64], *, behind: int = 10, ahead: int = 40) -> None:
        pts = np.asarray(route, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ConfigError(f"RouteProgress: route must be (M >= 2, 2), got shape {pts.shape}")
        self._a = pts[:-1]  # (M-1, 2) segment starts [m]
        d = np.diff(pts, axis=0)
        length = np.hypot(d[:, 0], d[:, 1])  # (M-1,) [m]
        self._d = d
        self._len2 = np.maximum(length * length, 1e-12)
        self._s0 = np.concatenate([[0.0], np.cumsum(length)[:-1]])  # (M-1,) arc length at each start [m]
        self.length_m = float(length.sum())
        self._behind, self._ahead = behind, ahead
        self._seg = 0

    def reset(self, x: float, y: float) -> float:
        """Project onto the whole route (at the start of an episode); the arc length [m]."""
        self._seg = 0
        return self._project(x, y, 0, len(self._a))

    def update(self, x: float, y: float) -> float:
        """Project onto the segments around the last projection; the arc length [m]."""
        lo = max(0, self._seg - self._behind)
        return self._project(x, y, lo, min(len(self._a), self._seg + self._ahead))

    def _project(self, x: float, y: float, lo: int, hi: int) -> float:
        a, d = self._a[lo:hi], self._d[lo:hi]
        t = ((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / self._len2[lo:hi]
        np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)  # not np.clip: ~10 us of overhead a call
        px = a[:, 0] + t * d[:, 0] - x
        py = a[:, 1] + t * d[:, 1] - y
        k = int(np.argmin(px * px + py * py))
        self._seg = lo + k
        return float(self._s0[self._seg] + t[k] * np.sqrt(self._len2[self._seg]))
