"""The speed governor (GovernorConfig; not in the paper): the car can always stop inside space the
planning map holds free.

Unknown space is free to the planner (the paper's optimism), so without a governor v(s) depends
on curvature alone and the car meets what it has not seen at full speed: slowing from 4 m/s at
the DT's 2.5 m/s^2 takes 3.2 m, more than the camera's 3 m. Here the free distance d along the
path (to the first point with a cell within ``radius_m`` that is not FREE on the planning map:
unknown or occupied) caps v(s) by the speed from which the car, reacting ``reaction_s`` late and
braking at ``decel_mps2``, stops ``margin_m`` short of it; t(s) is recomputed, so the horizon
point and its speed (the DT's goal) come from the capped profile. v(s) keeps its lower bound
v_min: where the cap is below it the car creeps at v_min (the DT cannot plan a full stop; its
fallback brakes at the friction limit).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from stack.core import FREE, UNKNOWN, OccupancyGrid, Path
from stack.core.config import GovernorConfig
from stack.planning.velocity import time_along


@dataclass(frozen=True, slots=True)
class Governed:
    """The capped path and what capped it."""

    path: Path
    free_m: float  # free distance along the path from the car [m] (inf: free to the end of the look-ahead)
    v_cap_mps: float  # the cap at the car: the DT's speed bound [m/s]


def stop_speed(distance_m: NDArray[np.float64] | float, cfg: GovernorConfig) -> NDArray[np.float64]:
    """The highest speed from which the car stops within ``distance_m`` less the margin, after
    the reaction time: v t_r + v^2 / 2a = d - margin, solved for v (0 where d <= margin)."""
    a, tr = cfg.decel_mps2, cfg.reaction_s
    d = np.maximum(np.asarray(distance_m, dtype=np.float64) - cfg.margin_m, 0.0)
    return a * (np.sqrt(tr * tr + 2.0 * d / a) - tr)


def look_ahead_m(v_max: float, cfg: GovernorConfig) -> float:
    """How far along the path the free distance is looked for: beyond it the cap is above v_max."""
    return cfg.margin_m + v_max * cfg.reaction_s + v_max * v_max / (2.0 * cfg.decel_mps2) + cfg.radius_m


@functools.lru_cache(maxsize=8)
def _disc(radius_m: float, resolution: float) -> NDArray[np.float64]:
    """(K, 2) offsets of the cell centres within ``radius_m`` of a point [m]."""
    n = int(math.ceil(radius_m / resolution))
    g = np.arange(-n, n + 1) * resolution
    xx, yy = np.meshgrid(g, g)
    keep = np.hypot(xx, yy) <= radius_m + 1e-9
    out = np.stack([xx[keep], yy[keep]], axis=1)
    out.flags.writeable = False  # cached: built once per radius and resolution, not every cycle
    return out


def free_distance(grid: OccupancyGrid, path: Path, s0: float, max_m: float, cfg: GovernorConfig) -> float:
    """Arc length from ``s0`` (the car) to the first path point beyond ``start_m`` with a cell
    within ``radius_m`` that is not free (off the map counts as unknown); inf if there is none
    up to ``s0 + max_m`` or the path's end (the goal)."""
    sel = (path.s >= s0 + cfg.start_m) & (path.s <= s0 + max_m)
    if not sel.any():
        return math.inf
    pts, ss = path.xy[sel], path.s[sel]
    offsets = _disc(cfg.radius_m, grid.resolution)
    codes = grid.values_at((pts[:, None, :] + offsets[None, :, :]).reshape(-1, 2), outside=UNKNOWN)
    blocked = np.any(codes.reshape(len(pts), len(offsets)) != FREE, axis=1)
    return float(ss[int(np.argmax(blocked))] - s0) if blocked.any() else math.inf


def govern(path: Path, grid: OccupancyGrid, s0: float, v_max: float, v_min: float, cfg: GovernorConfig) -> Governed:
    """``path`` with v(s) capped so that the car at arc length ``s0`` can stop in free space."""
    d = free_distance(grid, path, s0, look_ahead_m(v_max, cfg), cfg)
    if not math.isfinite(d):
        return Governed(path, d, v_max)
    v_car = float(max(min(v_max, float(stop_speed(d, cfg))), v_min))
    if not cfg.profile:  # the speed bound alone (GovernorConfig.profile)
        return Governed(path, d, v_car)
    cap = np.maximum(stop_speed(d - np.maximum(path.s - s0, 0.0), cfg), v_min)
    v = np.minimum(path.v, cap)
    return Governed(replace(path, v=v, t=time_along(path.s, v)), d, v_car)
