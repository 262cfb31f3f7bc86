"""Initial guesses for the direct transcription: along the smoothed path, or a straight line.

The DT's answer follows the path the planner just smoothed (its horizon point lies on it), so
the best cold guess samples that path from the car's projection to the horizon point:

    v_g(s) = min(v(s), sqrt(v_0^2 + 2 a_max (s - s_0)), sqrt(v_h^2 + 2 |a_min| (s_h - s)))
    t_g(s) = int_{s_0}^{s} ds / v_g,   dt = t_g(s_h) / (N - 1),   knot k at t_g^-1(k dt)

with v(s) the path's eq. 2 profile: v_g is what the car can reach from its speed v_0 with the
input bounds (v(s) itself jumps from the car's speed to v_max at the path's start). Each knot
takes the path's position and tangent, v_g and the steering atan(L kappa); the inputs are the
knot differences. The car's offset from the path fades out over the first knots, so that knot 0
is the start state and the guess stays on the (collision-free) path after that. The straight
line, the fallback without a path, ignores obstacles: after a large replan the previous
solution shifted in time (the warm start) and the straight line can both lie across walls, and
a barrier method started there needs many iterations, or the limit, to come back out.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from stack.core import Path
from stack.core.config import TranscriptionConfig, VehicleConfig

_FADE_KNOTS = 3  # the start's offset from the path is gone by this knot


def along_path(path: Path, s_range: tuple[float, float], x_start: NDArray[np.float64], v_max: float,
               v_goal: float, config: TranscriptionConfig, vehicle: VehicleConfig
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """(states (N, 5), inputs (N-1, 2), dt) along ``path`` between arc lengths ``s_range`` [m]."""
    n = config.knots
    s0, s1 = float(s_range[0]), float(s_range[1])
    inner = path.s[(path.s > s0) & (path.s < s1)]
    ss = np.concatenate([[s0], inner, [s1]]) if s1 > s0 else np.array([s0, s0 + 1e-6])
    v_lo = vehicle.v_min
    v_ref = np.clip(np.interp(ss, path.s, path.v), v_lo, v_max)
    v_g = _reachable(ss, v_ref, max(float(x_start[2]), v_lo), float(np.clip(v_goal, v_lo, v_max)), vehicle)
    ds = np.diff(ss)
    t = np.concatenate([[0.0], np.cumsum(2.0 * ds / (v_g[1:] + v_g[:-1]))])
    dt = float(np.clip(t[-1] / (n - 1), config.dt_min_s, config.dt_max_s))
    s_k = np.interp(np.minimum(dt * np.arange(n), t[-1]), t, ss)
    heading = np.unwrap(path.heading)
    theta = np.interp(s_k, path.s, heading)
    theta += 2.0 * math.pi * round((float(x_start[3]) - theta[0]) / (2.0 * math.pi))
    delta = np.clip(np.arctan(vehicle.wheelbase_m * np.interp(s_k, path.s, path.kappa)),
                    vehicle.delta_min, vehicle.delta_max)
    states = np.stack([np.interp(s_k, path.s, path.xy[:, 0]), np.interp(s_k, path.s, path.xy[:, 1]),
                       np.interp(s_k, ss, v_g), theta, delta], axis=1)
    fade = np.clip(1.0 - np.arange(n) / _FADE_KNOTS, 0.0, 1.0)[:, None]
    states += fade * (x_start - states[0])
    rates = np.diff(states[:, [2, 4]], axis=0) / dt
    inputs = np.stack([np.clip(rates[:, 0], vehicle.accel_min, vehicle.accel_max),
                       np.clip(rates[:, 1], vehicle.steer_rate_min, vehicle.steer_rate_max)], axis=1)
    return states, inputs, dt


def _reachable(ss: NDArray[np.float64], v_ref: NDArray[np.float64], v0: float, v_end: float,
               vehicle: VehicleConfig) -> NDArray[np.float64]:
    """v_ref capped by what the acceleration bounds reach from v0 (forward) and to v_end (backward)."""
    v = v_ref.copy()
    v[0] = v0
    for i in range(1, len(ss)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * vehicle.accel_max * (ss[i] - ss[i - 1])))
    v[-1] = min(v[-1], max(v_end, vehicle.v_min))
    for i in range(len(ss) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 - 2.0 * vehicle.accel_min * (ss[i + 1] - ss[i])))
    return np.maximum(v, vehicle.v_min)


def straight(x_start: NDArray[np.float64], x_goal: NDArray[np.float64], v_max: float,
             config: TranscriptionConfig, vehicle: VehicleConfig
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """(states, inputs, dt) interpolated from start to goal (heading unwrapped), zero inputs."""
    n = config.knots
    goal = x_goal.copy()
    goal[3] = x_start[3] + math.remainder(goal[3] - x_start[3], 2 * math.pi)
    a = np.linspace(0.0, 1.0, n)[:, None]
    states = (1 - a) * x_start + a * goal
    speed = float(np.clip(0.5 * (x_start[2] + goal[2]), vehicle.v_min, v_max))
    dist = float(np.hypot(*(goal[:2] - x_start[:2])))
    dt = float(np.clip(dist / speed / (n - 1), config.dt_min_s, config.dt_max_s))
    return states, np.zeros((n - 1, 2)), dt
