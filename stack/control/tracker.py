"""The 50 Hz tracker: TVLQR feedback turned into the speed and steering a vehicle takes (Sec. IV-B-2).

At time t the tracker picks the gain step j with times[j] <= t, forms

    u = K_j (x - x0_j) + u0_j          (heading error wrapped to [-pi, pi))

clamps u to the input bounds, and integrates it over one tracking period into the commands:
speed += u0 T, steering += u1 T, clamped to [0, v_max] and the steering bounds.

The integration starts from the *previous command*, not from the measured v and delta. The car's
speed loop and steering servo lag their set points (a motor time constant of ~0.15 s); seeding
from the measurement would ask for a step of only u T = 0.05 m/s beyond where the car already
is, and a lagging motor would then realise a fraction of the planned acceleration. Integrating
the command ramps the set point as the model's v' = u0 does, and the feedback on the measured
state corrects what the actuator does not follow. The command is re-seeded from odometry at the
first call, after a brake, and whenever it drifts from the measurement by more than
``TrackerConfig.resync_*`` (a stuck or sliding car), which also bounds integrator wind-up.

Past the end of the gains the last reference is held: it is propagated with zero input
(constant speed and steering, the natural continuation) and tracked with the last gain for
``hold_after_end_s``; later than that the plan is stale and the tracker brakes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from stack.core import DriveCommand, Gains, State, wrap_angle
from stack.core.config import TrackerConfig, TVLQRConfig, VehicleConfig
from stack.vehicle import bicycle


def _clamp(x: float, lo: float, hi: float) -> float:
    """np.clip for one number (NaN stays NaN), without its ~5 us of dispatch at 50 Hz."""
    return min(max(x, lo), hi)


class Tracker:
    """Stateful 50 Hz tracker; holds the integrated speed and steering commands."""

    def __init__(self, v_max: float, vehicle: VehicleConfig | None = None,
                 tvlqr: TVLQRConfig | None = None, config: TrackerConfig | None = None) -> None:
        self.vehicle = vehicle if vehicle is not None else VehicleConfig()
        self.period_s = 1.0 / (tvlqr if tvlqr is not None else TVLQRConfig()).rate_hz
        self.config = config if config is not None else TrackerConfig()
        self.v_max = v_max
        self._speed_cmd: float | None = None  # [m/s]
        self._steer_cmd: float | None = None  # [rad]

    def reset(self) -> None:
        """Forget the integrated commands; the next call seeds them from odometry."""
        self._speed_cmd = None
        self._steer_cmd = None

    def feedback(self, gains: Gains, state: State, t: float) -> NDArray[np.float64] | None:
        """(2,) clamped input u at time t [s]; None when the gains are stale (brake)."""
        j = int(np.searchsorted(gains.times, t, side="right")) - 1
        j = min(max(j, 0), len(gains.times) - 1)
        x_ref, u_ref = gains.x_ref[j], gains.u_ref[j]
        past = t - (gains.times[-1] + self.period_s)
        if past > self.config.hold_after_end_s:
            return None
        if past > 0.0:
            x_ref = bicycle.rk4_step(x_ref, np.zeros(2), t - gains.times[-1], self.vehicle.wheelbase_m)
            u_ref = np.zeros(2)
        err = state.as_array() - x_ref
        err[3] = wrap_angle(err[3])
        u = gains.K[j] @ err + u_ref
        veh = self.vehicle
        return np.array([_clamp(u[0], veh.accel_min, veh.accel_max),
                         _clamp(u[1], veh.steer_rate_min, veh.steer_rate_max)])

    def command(self, gains: Gains | None, state: State, t: float) -> DriveCommand:
        """The drive command for the period starting at t [s] given the measured state."""
        veh, cfg = self.vehicle, self.config
        u = None if gains is None else self.feedback(gains, state, t)
        if u is None:
            self.reset()
            steer = float(_clamp(state.delta, veh.delta_min, veh.delta_max))
            return DriveCommand(0.0, steer, brake=True)
        if (self._speed_cmd is None or self._steer_cmd is None
                or abs(self._speed_cmd - state.v) > cfg.resync_speed_mps
                or abs(self._steer_cmd - state.delta) > cfg.resync_steer_rad):
            self._speed_cmd, self._steer_cmd = state.v, state.delta
        speed = float(_clamp(self._speed_cmd + u[0] * self.period_s, 0.0, self.v_max))
        steer = float(_clamp(self._steer_cmd + u[1] * self.period_s, veh.delta_min, veh.delta_max))
        if not (math.isfinite(speed) and math.isfinite(steer)):
            self.reset()
            return DriveCommand(0.0, 0.0, brake=True)
        self._speed_cmd, self._steer_cmd = speed, steer
        return DriveCommand(speed, steer)
