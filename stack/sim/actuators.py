"""The car's actuators: a VESC-style ``DriveCommand`` -> the single-track inputs.

The real car takes a speed and a steering angle (paper Sec. III-B: the VESC "receives commands
including desired velocity and turn angle"); the physics takes a steering rate and an
acceleration. Evaluated at every physics step (the servo and the motor controller run faster
than the tracker):

- steering: the servo tracks the commanded angle, clipped to VehicleConfig's steering bounds,
  at most at VehicleConfig's steering-rate limit, arriving without overshoot
  (``steer_vel = clip((delta_cmd - delta) / dt, rate_min, rate_max)``);
- speed: a first-order response with time constant ``SingleTrackConfig.speed_tau_s`` on the
  forward (body-x) speed, the one the wheel encoders measure,
  ``accel = clip((v_cmd - v_x) / tau, accel_min, accel_max)``, with ``v_cmd`` clipped to
  ``[-v_reverse_max, v_ceiling]`` (reverse only for the recovery manoeuvre);
- brake: the strongest deceleration the tyres allow, ``min(mu g, brake_decel_max)``, against
  the direction of motion whatever the commanded speed, so that a hard stop takes its real
  distance; within the step that reaches zero it is only what stops the car (a brake never
  reverses it).

The physics applies the friction limits on top (``single_track.constrain_inputs``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from numba import njit

from stack.core import DriveCommand
from stack.core.config import SingleTrackConfig, VehicleConfig
from stack.vehicle.single_track import GRAVITY


class ActuatorParams(NamedTuple):
    """The constants ``actuator_inputs`` needs, as plain floats (compiled code reads them)."""

    delta_min: float  # [rad]
    delta_max: float
    steer_rate_min: float  # [rad/s]
    steer_rate_max: float
    brake_decel: float  # [m/s^2], positive
    v_reverse_max: float  # [m/s]
    v_ceiling: float
    speed_tau_s: float  # [s]
    accel_min: float  # [m/s^2]
    accel_max: float


@njit(cache=True, nogil=True)
def actuator_inputs(a: ActuatorParams, steering_rad: float, speed_mps: float, brake: bool, delta: float,
                    v_forward: float, dt_s: float) -> tuple[float, float]:
    """(steer_vel [rad/s], accel [m/s^2]) for the next ``dt_s`` seconds of a command (steering,
    speed, brake) at steering ``delta`` [rad] and body-x speed ``v_forward`` [m/s]. Non-finite
    command values count as zero (a stop with the wheels straight)."""
    target = steering_rad if math.isfinite(steering_rad) else 0.0
    target = min(max(target, a.delta_min), a.delta_max)
    steer_vel = min(max((target - delta) / dt_s, a.steer_rate_min), a.steer_rate_max)
    if brake:
        return steer_vel, -math.copysign(min(a.brake_decel, abs(v_forward) / dt_s), v_forward)
    v_cmd = speed_mps if math.isfinite(speed_mps) else 0.0
    v_cmd = min(max(v_cmd, -a.v_reverse_max), a.v_ceiling)
    accel = (v_cmd - v_forward) / a.speed_tau_s
    return steer_vel, min(max(accel, a.accel_min), a.accel_max)


@dataclass(frozen=True, slots=True)
class Actuators:
    """Steering servo and speed controller: ``actuator_inputs`` with this car's constants
    (``params``); the simulated car's 200 Hz loop calls it compiled (stack/sim/drive_kernel.py)."""

    vehicle: VehicleConfig = VehicleConfig()
    single_track: SingleTrackConfig = SingleTrackConfig()

    @property
    def brake_decel(self) -> float:
        """Deceleration of a full brake [m/s^2] (positive)."""
        return min(self.single_track.mu * GRAVITY, self.single_track.brake_decel_max)

    @property
    def params(self) -> ActuatorParams:
        vc = self.vehicle
        return ActuatorParams(vc.delta_min, vc.delta_max, vc.steer_rate_min, vc.steer_rate_max, self.brake_decel,
                              vc.v_reverse_max, vc.v_ceiling, self.single_track.speed_tau_s, vc.accel_min,
                              vc.accel_max)

    def inputs(self, command: DriveCommand, delta: float, v_forward: float,
               dt_s: float) -> tuple[float, float]:
        """(steer_vel [rad/s], accel [m/s^2]) for the next ``dt_s`` seconds (``actuator_inputs``).

        ``delta`` is the current steering angle [rad], ``v_forward`` the current body-x speed
        [m/s].
        """
        return actuator_inputs(self.params, float(command.steering_rad), float(command.speed_mps),
                               bool(command.brake), float(delta), float(v_forward), float(dt_s))
