"""Backing up out of a dead stop (RecoveryConfig; not in the paper, README "Deviations").

The paper's pipeline only drives forward. A braking stop near a wall, or askew in front of a
doorway, can leave no forward trajectory that meets the DT's clearance and turning limits
(turning radius ~1.1 m), and every later cycle fails the same way. A real car backs up.

The manoeuvre is one reverse arc at a constant steering angle, chosen among
``RecoveryConfig.steering_candidates`` on the latest planning map's clearance field: the car's
footprint is swept along each arc (kinematic bicycle, v < 0) and an arc is admissible if the
footprint never comes closer to an obstacle than ``margin_m`` (or than it already is, when it
starts closer); the admissible arc that ends with the most clearance at the footprint centre
wins. Following the arc back is plain: the servo first turns to the chosen angle at standstill,
then the car reverses at ``speed_mps`` until odometry has covered ``distance_m``, slowing into
the end. Why sweep instead of retracing the driven trail: backing along a curve swings the
front outwards, and the first trial that retraced its trail put its front corner into the wall
it had stopped next to.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from stack.core import DistanceField, DriveCommand, State
from stack.core.config import RecoveryConfig, VehicleConfig


def footprint_points(vehicle: VehicleConfig, x: NDArray[np.float64], y: NDArray[np.float64],
                     theta: NDArray[np.float64], per_side: int = 5) -> NDArray[np.float64]:
    """(P, K, 2) points on the perimeter of the footprint at P rear-axle poses [m]."""
    rear, front = -vehicle.rear_overhang_m, vehicle.length_m - vehicle.rear_overhang_m
    half = 0.5 * vehicle.width_m
    along = np.linspace(rear, front, per_side)
    across = np.linspace(-half, half, 3)
    local = np.concatenate([np.stack([along, np.full_like(along, -half)], 1),
                            np.stack([along, np.full_like(along, half)], 1),
                            np.stack([np.full_like(across, rear), across], 1),
                            np.stack([np.full_like(across, front), across], 1)])
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    px = x[:, None] + c * local[:, 0] - s * local[:, 1]
    py = y[:, None] + s * local[:, 0] + c * local[:, 1]
    return np.stack([px, py], axis=-1)


def reverse_arc(state: State, delta: float, distance_m: float, wheelbase_m: float,
                step_m: float = 0.05) -> NDArray[np.float64]:
    """(P, 3) rear-axle poses (x, y, theta) backing ``distance_m`` at constant steering ``delta``."""
    s = -np.linspace(0.0, distance_m, max(2, int(math.ceil(distance_m / step_m)) + 1))
    kappa = math.tan(delta) / wheelbase_m
    theta = state.theta + kappa * s
    if abs(kappa) < 1e-9:
        x = state.x + s * math.cos(state.theta)
        y = state.y + s * math.sin(state.theta)
    else:
        x = state.x + (np.sin(theta) - math.sin(state.theta)) / kappa
        y = state.y - (np.cos(theta) - math.cos(state.theta)) / kappa
    return np.stack([x, y, theta], axis=1)


class ReverseRecovery:
    """One backing-up manoeuvre: choose an arc, turn the wheels, reverse along it, report done."""

    def __init__(self, config: RecoveryConfig, vehicle: VehicleConfig) -> None:
        self.config = config
        self.vehicle = vehicle
        self._delta: float | None = None  # steering of the chosen arc [rad]; None when idle
        self._last_xy = (0.0, 0.0)
        self._travelled = 0.0
        self._deadline_s = 0.0

    @property
    def active(self) -> bool:
        return self._delta is not None

    def choose(self, field: DistanceField, state: State) -> float | None:
        """The steering angle of the best admissible reverse arc from ``state``, or None."""
        cfg, veh = self.config, self.vehicle
        centre = 0.5 * veh.length_m - veh.rear_overhang_m
        best: tuple[float, float, float] | None = None  # (end clearance, -|delta|, delta)
        for delta in cfg.steering_candidates:
            delta = float(np.clip(delta, veh.delta_min, veh.delta_max))
            poses = reverse_arc(state, delta, cfg.distance_m, veh.wheelbase_m)
            pts = footprint_points(veh, poses[:, 0], poses[:, 1], poses[:, 2])
            clear = field.at(pts.reshape(-1, 2)).reshape(pts.shape[:2]).min(axis=1)
            if clear[1:].min() < min(cfg.margin_m, clear[0]) - 1e-3:
                continue
            end = poses[-1]
            c_end = float(field.at(np.array([[end[0] + centre * math.cos(end[2]),
                                              end[1] + centre * math.sin(end[2])]]))[0])
            key = (round(c_end, 3), -abs(delta), delta)
            if best is None or key > best:
                best = key
        return None if best is None else best[2]

    def start(self, field: DistanceField, state: State, t: float) -> bool:
        """Begin backing up from ``state`` at time ``t``; False if no arc is admissible. A
        manoeuvre that has not covered its distance after twice its nominal time ends there."""
        delta = self.choose(field, state)
        if delta is None:
            return False
        cfg = self.config
        self._delta = delta
        self._last_xy = (state.x, state.y)
        self._travelled = 0.0
        self._deadline_s = t + 2.0 * cfg.distance_m / cfg.speed_mps + 1.0
        return True

    def command(self, state: State, t: float) -> DriveCommand | None:
        """The command at ``state``; None once the manoeuvre is over."""
        if self._delta is None:
            return None
        cfg, veh = self.config, self.vehicle
        self._travelled += math.hypot(state.x - self._last_xy[0], state.y - self._last_xy[1])
        self._last_xy = (state.x, state.y)
        remaining = cfg.distance_m - self._travelled
        if remaining <= 0.02 or t > self._deadline_s:
            self._delta = None
            return None
        if abs(state.delta - self._delta) > 0.02 and self._travelled < 0.02:
            return DriveCommand(0.0, self._delta)  # turn the wheels before moving
        speed = min(cfg.speed_mps, math.sqrt(2.0 * abs(veh.accel_min) * remaining))
        return DriveCommand(-speed, self._delta)
