"""The braking fallback used when a direct-transcription solve fails (Sec. IV-B-2).

From the current state the car decelerates at the bound ``accel_min`` until it reaches
``min(v, v_min)``, following the geometry of the last feasible trajectory (its knots, projected
to the current position and walked by arc length) and, without one or past its end, holding the
current steering. The result is a nominal for TVLQR, not a DT solution: positions come from the
reference geometry, so it is kinematically consistent only up to the reference's own accuracy.
It ends at v_min (the model's lower bound), not at a stop; a full stop is the runtime's
``DriveCommand.brake`` once failures persist.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stack.core import State, Trajectory
from stack.core.config import VehicleConfig
from stack.vehicle import bicycle

_MIN_DURATION_S = 0.2  # at least one control interval of reference


def brake_along(state: State, reference: Trajectory | None, vehicle: VehicleConfig, *,
                knots: int, t0: float) -> Trajectory:
    """A ``knots``-knot braking trajectory from ``state`` at loop time ``t0`` [s]."""
    x0 = state.as_array()
    v0 = max(float(x0[2]), 0.0)
    v_end = min(v0, vehicle.v_min)
    decel = -vehicle.accel_min  # > 0 [m/s^2]
    duration = max((v0 - v_end) / decel, _MIN_DURATION_S)
    dt = duration / (knots - 1)
    t = dt * np.arange(knots)
    t_brake = (v0 - v_end) / decel
    v = np.maximum(v0 - decel * t, v_end)
    s = np.where(t <= t_brake, v0 * t - 0.5 * decel * t**2,
                 v0 * t_brake - 0.5 * decel * t_brake**2 + v_end * (t - t_brake))
    if reference is None:
        states = _rollout(x0, v, dt, vehicle)
    else:
        states = _along(x0, reference, s, vehicle)
        states[:, 2] = v
    states[0] = x0
    accel = np.clip(np.diff(states[:, 2]) / dt, vehicle.accel_min, vehicle.accel_max)
    steer_rate = np.clip(np.diff(states[:, 4]) / dt, vehicle.steer_rate_min, vehicle.steer_rate_max)
    return Trajectory(states, np.stack([accel, steer_rate], axis=1), dt, t0)


def offset_m(reference: Trajectory, xy: NDArray[np.float64]) -> float:
    """Distance from ``xy`` to the reference's knot polyline [m]: how far the car is from it."""
    return _foot(reference.states[:, :2], xy)[2]


def _foot(xy: NDArray[np.float64], p: NDArray[np.float64]) -> tuple[int, float, float]:
    """The nearest foot point of ``p`` on the polyline ``xy``: (segment, fraction along it, distance)."""
    seg = np.diff(xy, axis=0)
    frac = np.clip(np.einsum("ij,ij->i", p - xy[:-1], seg) / np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-12),
                   0.0, 1.0)
    dist = np.linalg.norm(xy[:-1] + frac[:, None] * seg - p, axis=1)
    i = int(np.argmin(dist))
    return i, float(frac[i]), float(dist[i])


def _rollout(x0: NDArray[np.float64], v: NDArray[np.float64], dt: float,
             vehicle: VehicleConfig) -> NDArray[np.float64]:
    """(K, 5) bicycle rollout with the speed profile v and the steering held."""
    out = np.empty((len(v), 5))
    out[0] = x0
    out[0, 2] = v[0]
    for k in range(len(v) - 1):
        u = np.array([(v[k + 1] - v[k]) / dt, 0.0])
        out[k + 1] = bicycle.rk4_step(out[k], u, dt, vehicle.wheelbase_m)
    return out


def _along(x0: NDArray[np.float64], reference: Trajectory, s: NDArray[np.float64],
           vehicle: VehicleConfig) -> NDArray[np.float64]:
    """(K, 5) states at arc lengths s [m] past the projection of x0 onto the reference knots."""
    ref = reference.states
    xy = ref[:, :2]
    seg_len = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    i, frac, _ = _foot(xy, x0[:2])  # x0's nearest foot point on the knots
    s_query = cum[i] + frac * seg_len[i] + s
    theta = np.unwrap(ref[:, 3])
    out = np.empty((len(s), 5))
    inside = s_query <= cum[-1]
    for col in (0, 1, 4):
        out[inside, col] = np.interp(s_query[inside], cum, ref[:, col])
    out[inside, 3] = np.interp(s_query[inside], cum, theta)
    if not np.all(inside):
        # Past the reference's end: continue from its last knot with the steering held.
        last = ref[-1].copy()
        last[3] = theta[-1]
        ds = s_query[~inside] - cum[-1]
        out[~inside] = _arc(last, ds, vehicle.wheelbase_m)
    return out


def _arc(x_end: NDArray[np.float64], ds: NDArray[np.float64], wheelbase_m: float) -> NDArray[np.float64]:
    """States at arc lengths ds past x_end on the circle of its steering angle."""
    kappa = np.tan(x_end[4]) / wheelbase_m
    th = x_end[3] + kappa * ds
    if abs(kappa) < 1e-9:
        x = x_end[0] + ds * np.cos(x_end[3])
        y = x_end[1] + ds * np.sin(x_end[3])
    else:
        x = x_end[0] + (np.sin(th) - np.sin(x_end[3])) / kappa
        y = x_end[1] - (np.cos(th) - np.cos(x_end[3])) / kappa
    return np.stack([x, y, np.full_like(ds, x_end[2]), th, np.full_like(ds, x_end[4])], axis=1)
