"""Curvature, speed profile and time parameterisation of the smoothed path (Sec. IV-B-2).

    kappa(s) = (y'' x' - x'' y') / (x'^2 + y'^2)^(3/2)
    v(s) = v_max - kappa(s) (v_max - v_min) / 2, clamped to [v_min, v_max]       (eq. 2)
    t(s) = int_0^s ds / v(s)                                                     (eq. 3)

The paper writes eq. 2 with kappa; with a signed curvature a left turn would speed the car up,
so |kappa| is used. eq. 3 is integrated with the trapezoid rule on the dense samples.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stack.core import Path


def arc_length(xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N,) cumulative chord length [m] of (N, 2) points."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def curvature(xy: NDArray[np.float64], s: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """(N,) signed curvature [1/m] of a sampled curve by the paper's formula, with second-order
    finite differences in s (chord length when ``s`` is not given)."""
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 3:
        return np.zeros(len(xy))
    s = arc_length(xy) if s is None else np.asarray(s, dtype=np.float64)
    d1 = np.gradient(xy, s, axis=0, edge_order=2)
    d2 = np.gradient(d1, s, axis=0, edge_order=2)
    return (d2[:, 1] * d1[:, 0] - d2[:, 0] * d1[:, 1]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3


def speed_profile(kappa: NDArray[np.float64], v_max: float, v_min: float) -> NDArray[np.float64]:
    """(N,) v(s) [m/s] of eq. 2 on |kappa|, clamped to [v_min, v_max]."""
    if not 0 < v_min < v_max:
        raise ValueError(f"speed_profile: need 0 < v_min ({v_min}) < v_max ({v_max})")
    v = v_max - np.abs(kappa) * (v_max - v_min) / 2.0
    return np.clip(v, v_min, v_max)


def time_along(s: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N,) t(s) [s] of eq. 3, trapezoid rule on 1 / v."""
    inv = 1.0 / np.asarray(v, dtype=np.float64)
    return np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s))])


def parameterise(xy: NDArray[np.float64], s: NDArray[np.float64], kappa: NDArray[np.float64],
                 v_max: float, v_min: float) -> Path:
    """The core ``Path`` of (N, 2) samples with arc length, curvature, v(s) and t(s)."""
    v = speed_profile(kappa, v_max, v_min)
    return Path(np.asarray(xy, dtype=np.float64), np.asarray(s, dtype=np.float64),
                np.asarray(kappa, dtype=np.float64), v, time_along(s, v))


def clearance_capped(path: Path, clearance_m: NDArray[np.float64], radius_m: float, per_speed_s: float,
                     v_min: float) -> Path:
    """``path`` with v(s) <= (d(s) - radius_m) / per_speed_s, never below v_min, where
    ``clearance_m`` (N,) is d at the path's samples: the profile the DT's speed-dependent
    clearance (TranscriptionConfig.clearance_per_speed_s) can follow, so the goal speed it is
    handed at the horizon point does not by itself make the problem infeasible."""
    cap = np.maximum((np.asarray(clearance_m, dtype=np.float64) - radius_m) / per_speed_s, v_min)
    v = np.minimum(path.v, cap)
    return Path(path.xy, path.s, path.kappa, v, time_along(path.s, v))
