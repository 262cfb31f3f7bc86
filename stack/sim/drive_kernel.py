"""The 200 Hz inner loop of ``SimVehicle.step``, compiled (numba): actuators, physics, contact.

Each physics step takes the actuators' inputs for the held command (stack/sim/actuators.py),
advances the single-track state by one RK4 step (stack/sim/physics.py) and tests the footprint
against the ground truth (stack/sim/footprint_kernel.py). In Python this loop was ~8 % of a
trial's compute without prediction (docs/bench/profile); compiled, the same functions run in
the same order, so every state is the same to the bit (tests/sim/test_sim_vehicle.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stack.sim.actuators import ActuatorParams, actuator_inputs
from stack.sim.footprint_kernel import FootprintGrid, collides_at
from stack.sim.physics import rk4_step
from stack.vehicle.single_track import DELTA, SLIP, YAW, SingleTrackParams, V, X, Y


@njit(cache=True, nogil=True)
def drive(p: SingleTrackParams, a: ActuatorParams, s: NDArray[np.float64], n: int, h: float, steering_rad: float,
          speed_mps: float, brake: bool, footprint: FootprintGrid, check: bool) -> int:
    """``n`` physics steps of length ``h`` [s] on the state ``s`` (in place) under one command;
    with ``check``, the number of the first step after which the footprint touches an obstacle
    (1-based), else (or without contact) 0."""
    lr = p.lr_m
    hit = 0
    for i in range(n):
        sv, acc = actuator_inputs(a, steering_rad, speed_mps, brake, s[DELTA], s[V] * math.cos(s[SLIP]), h)
        rk4_step(p, s, sv, acc, h)
        if check and hit == 0:
            yaw = s[YAW]
            if collides_at(footprint, s[X] - lr * math.cos(yaw), s[Y] - lr * math.sin(yaw), yaw):
                hit = i + 1
    return hit
