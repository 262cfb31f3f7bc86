"""Fixed-step integration of the single-track truth (``stack.vehicle.single_track``).

One physics step is a classical fourth-order Runge-Kutta step of length ``1 / physics_hz``
(LoopConfig.physics_hz, >= 200 Hz) with the actuator inputs held (zero-order hold). At the
default 5 ms step RK4 is stable for the single-track model's lateral modes down to its
kinematic switching speed (their eigenvalues grow like 1/v; about -230 1/s at 0.5 m/s, inside
RK4's real-axis limit of -2.78 / dt = -557 1/s).

After each step the yaw is wrapped to [-pi, pi), and below the switching speed (reversing
included: the recovery manoeuvre backs up slowly) the yaw-rate and slip states are projected
onto their rolling-without-slip values (their derivatives in the kinematic branch only keep the
stages consistent). A brake stops the car without reversing it (the actuators' job).

The state is a (7,) array updated in place by the compiled step (numba; the model's right-hand
side is compiled with it): this step runs ~12,000 times per simulated trial-minute, and
``SimVehicle`` runs whole stretches of it, actuators and footprint test included, in one call
(stack/sim/drive_kernel.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stack.core import ConfigError
from stack.vehicle.single_track import (
    DELTA,
    SLIP,
    ST_STATE_DIM,
    YAW,
    YAW_RATE,
    SingleTrackParams,
    SingleTrackState,
    V,
    constrain_inputs,
    kinematic_projection,
    rhs,
)

_TWO_PI = 2.0 * math.pi


@njit(cache=True, nogil=True)
def rk4_step(p: SingleTrackParams, s: NDArray[np.float64], steer_vel: float, accel: float, h: float) -> None:
    """One physics step of length ``h`` [s] on the (7,) state ``s``, in place, with the inputs
    held [rad/s, m/s^2]."""
    hh = 0.5 * h
    x, y, d, v, yaw, r, b = s[0], s[1], s[2], s[3], s[4], s[5], s[6]
    # inputs held over the step, constrained at its start (the clamp below catches a
    # steering stop reached within it)
    steer_vel, accel = constrain_inputs(p, d, v, steer_vel, accel)
    k1 = rhs(p, d, v, yaw, r, b, steer_vel, accel)
    k2 = rhs(p, d + hh * k1[2], v + hh * k1[3], yaw + hh * k1[4], r + hh * k1[5],
             b + hh * k1[6], steer_vel, accel)
    k3 = rhs(p, d + hh * k2[2], v + hh * k2[3], yaw + hh * k2[4], r + hh * k2[5],
             b + hh * k2[6], steer_vel, accel)
    k4 = rhs(p, d + h * k3[2], v + h * k3[3], yaw + h * k3[4], r + h * k3[5],
             b + h * k3[6], steer_vel, accel)
    w = h / 6.0
    s[0] = x + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
    s[1] = y + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
    d = d + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
    v = v + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
    yaw = yaw + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
    # a steering stop is hard: the stages may not quite stop at it
    d = min(max(d, p.delta_min), p.delta_max)
    s[DELTA] = d
    s[V] = v
    if not -math.pi <= yaw < math.pi:
        yaw = (yaw + math.pi) % _TWO_PI - math.pi
    s[YAW] = yaw
    if v < p.v_switch:
        s[YAW_RATE], s[SLIP] = kinematic_projection(p, d, v)
    else:
        s[YAW_RATE] = r + w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
        s[SLIP] = b + w * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])


class SingleTrackPhysics:
    """Steps a single-track state at a fixed rate; ``state`` is its live (7,) array."""

    __slots__ = ("params", "dt_s", "state")

    def __init__(self, params: SingleTrackParams, physics_hz: float = 200.0,
                 state: SingleTrackState | None = None) -> None:
        if not (math.isfinite(physics_hz) and physics_hz >= 200.0):
            raise ConfigError(f"SingleTrackPhysics: physics_hz must be >= 200, got {physics_hz}")
        self.params = params
        self.dt_s = 1.0 / physics_hz
        self.state: NDArray[np.float64] = np.zeros(ST_STATE_DIM)
        if state is not None:
            self.set_state(state)

    def set_state(self, state: SingleTrackState) -> None:
        self.state[:] = [state.x, state.y, state.delta, state.v, state.yaw, state.yaw_rate,
                         state.slip_beta]

    def snapshot(self) -> SingleTrackState:
        """A frozen copy of the current state."""
        return SingleTrackState(*self.state.tolist())

    def step(self, steer_vel: float, accel: float) -> None:
        """Advance the state by one physics step with the inputs held [rad/s, m/s^2]."""
        rk4_step(self.params, self.state, float(steer_vel), float(accel), self.dt_s)
