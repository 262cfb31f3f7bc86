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

from stack.core import DriveCommand
from stack.core.config import SingleTrackConfig, VehicleConfig
from stack.vehicle.single_track import GRAVITY


@dataclass(frozen=True, slots=True)
class Actuators:
    """Steering servo and speed controller; ``inputs`` is called once per physics step."""

    vehicle: VehicleConfig = VehicleConfig()
    single_track: SingleTrackConfig = SingleTrackConfig()

    @property
    def brake_decel(self) -> float:
        """Deceleration of a full brake [m/s^2] (positive)."""
        return min(self.single_track.mu * GRAVITY, self.single_track.brake_decel_max)

    def inputs(self, command: DriveCommand, delta: float, v_forward: float,
               dt_s: float) -> tuple[float, float]:
        """(steer_vel [rad/s], accel [m/s^2]) for the next ``dt_s`` seconds.

        ``delta`` is the current steering angle [rad], ``v_forward`` the current body-x speed
        [m/s]. Non-finite command values count as zero (a stop with the wheels straight).
        """
        vc = self.vehicle
        target = command.steering_rad if math.isfinite(command.steering_rad) else 0.0
        target = min(max(target, vc.delta_min), vc.delta_max)
        steer_vel = min(max((target - delta) / dt_s, vc.steer_rate_min), vc.steer_rate_max)
        if command.brake:
            return steer_vel, -math.copysign(min(self.brake_decel, abs(v_forward) / dt_s), v_forward)
        v_cmd = command.speed_mps if math.isfinite(command.speed_mps) else 0.0
        v_cmd = min(max(v_cmd, -vc.v_reverse_max), vc.v_ceiling)
        accel = (v_cmd - v_forward) / self.single_track.speed_tau_s
        return steer_vel, min(max(accel, vc.accel_min), vc.accel_max)
