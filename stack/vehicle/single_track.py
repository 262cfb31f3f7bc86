"""The simulator's ground truth: a dynamic single-track model with tyre friction.

This is the single-track ("ST") model of the CommonRoad vehicle models (Althoff et al., 2017,
"CommonRoad: Vehicle Models", Sec. "Single-Track Model") as f1tenth_gym uses it for its
1/10-scale car (``f110_gym/envs/dynamic_models.py``, ``vehicle_dynamics_st``), written in force
form so that the tyre forces can saturate at the friction limit.

State ``x = [x, y, delta, v, yaw, yaw_rate, slip_beta]`` (f1tenth_gym's order): the position of
the centre of gravity (CoG) in the world frame [m], the front steering angle [rad], the CoG's
speed [m/s], yaw [rad], yaw rate [rad/s] and the body slip angle at the CoG [rad] (the angle of
the CoG velocity to the body x-axis). Input ``u = [steer_vel, accel]`` [rad/s, m/s^2].

Above ``v_switch`` (dynamic branch), with axle loads under longitudinal load transfer
``Fz_f = m (g lr - a h) / L``, ``Fz_r = m (g lf + a h) / L`` and linearised slip angles
``alpha_f = delta - beta - lf r / v``, ``alpha_r = -beta + lr r / v``::

    F_i   = mu Fz_i clip(C_Si alpha_i, -rho, rho),   rho = sqrt(1 - (a / (mu g))^2)
    x'    = v cos(yaw + beta)        y' = v sin(yaw + beta)
    delta' = steer_vel               v' = a              yaw' = r
    r'    = (lf F_f - lr F_r) / I_z  beta' = (F_f + F_r) / (m v) - r

Inside the friction limit (``|C_S alpha| < rho``) this is exactly CommonRoad's / f1tenth_gym's
linear-tyre ST model; beyond it each axle's lateral force is capped by what the friction
ellipse leaves after the longitudinal force (deviation from f1tenth_gym, whose tyres never
saturate; without the cap a 1/10 car at full lock would corner at any speed). Longitudinally
``|a| <= mu g`` and the car does not reverse (``a >= 0`` once ``v <= 0``). Like the ST model
it keeps the small-angle slip-angle formulas; past the limit the car can spin (|beta| growing
without bound), where those formulas stop meaning much, but by then control is lost anyway.

Below ``v_switch`` (kinematic branch, tyre forces ill-conditioned as v -> 0) the car rolls
without slip: ``beta = atan(lr tan(delta) / L)``, ``yaw' = v cos(beta) tan(delta) / L``, and the
yaw-rate and slip states follow the time derivatives of those kinematic values (as CommonRoad's
newer ST does); ``kinematic_projection`` snaps them onto their values after a step.

Reference point: this model's pose is the CoG; the paper's ``State`` (and
``stack.vehicle.bicycle``) uses the rear axle. ``to_state`` / ``from_state`` convert: the rear
axle lies ``lr`` behind the CoG and its forward speed is the body-x velocity ``v cos(beta)``.
In the kinematic branch the rear axle then moves exactly as the paper's bicycle (eq. 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stack.core import ConfigError, Pose2D, State
from stack.core.config import SingleTrackConfig, VehicleConfig

GRAVITY = 9.81  # [m/s^2], as f1tenth_gym / CommonRoad

ST_STATE_DIM = 7
X, Y, DELTA, V, YAW, YAW_RATE, SLIP = range(ST_STATE_DIM)


class SingleTrackParams(NamedTuple):
    """The constants the single-track right-hand side needs, as plain floats (a named tuple, so
    that the compiled physics reads it as it is: stack/sim/physics.py)."""

    mass_kg: float
    inertia_z: float  # [kg m^2]
    lf_m: float  # CoG to front axle [m]
    lr_m: float  # CoG to rear axle [m]
    h_cg_m: float  # CoG height [m]
    mu: float
    c_sf: float  # front cornering stiffness per unit load [1/rad]
    c_sr: float  # rear cornering stiffness per unit load [1/rad]
    v_switch: float  # kinematic below this CoG speed [m/s]
    delta_min: float  # steering bounds [rad]
    delta_max: float
    steer_rate_min: float  # steering-rate bounds [rad/s]
    steer_rate_max: float

    @classmethod
    def from_config(
        cls, single_track: SingleTrackConfig, vehicle: VehicleConfig | None = None
    ) -> SingleTrackParams:
        """Tyres and masses from ``single_track``; steering limits from ``vehicle``."""
        vc = vehicle if vehicle is not None else VehicleConfig()
        st = single_track
        return cls(st.mass_kg, st.inertia_z, st.lf_m, st.lr_m, st.h_cg_m, st.mu, st.c_sf, st.c_sr,
                   st.v_switch, vc.delta_min, vc.delta_max, vc.steer_rate_min, vc.steer_rate_max)

    @property
    def wheelbase_m(self) -> float:
        return self.lf_m + self.lr_m

    @property
    def friction_accel(self) -> float:
        """The largest acceleration the tyres can transmit, mu g [m/s^2]."""
        return self.mu * GRAVITY


@dataclass(frozen=True, slots=True)
class SingleTrackState:
    """The full ground-truth state of the single-track model (CoG reference, world frame)."""

    x: float  # CoG [m]
    y: float  # CoG [m]
    delta: float  # front steering angle [rad]
    v: float  # CoG speed [m/s]
    yaw: float  # [rad]
    yaw_rate: float  # [rad/s]
    slip_beta: float  # body slip angle at the CoG [rad]

    def as_array(self) -> NDArray[np.float64]:
        """(7,) [x, y, delta, v, yaw, yaw_rate, slip_beta]."""
        return np.array([self.x, self.y, self.delta, self.v, self.yaw, self.yaw_rate,
                         self.slip_beta], dtype=np.float64)

    @classmethod
    def from_array(cls, a: NDArray[np.float64] | list[float]) -> SingleTrackState:
        a = np.asarray(a, dtype=np.float64).reshape(ST_STATE_DIM)
        return cls(*(float(v) for v in a))


@njit(cache=True, nogil=True)
def constrain_inputs(p: SingleTrackParams, delta: float, v: float, steer_vel: float,
                     accel: float) -> tuple[float, float]:
    """Steering rate within its bounds (zero when pushing past a steering stop) and
    acceleration within +-mu g. A brake never reverses the car: the actuators hold the
    deceleration to what stops it within the step (stack/sim/actuators.py)."""
    if (delta >= p.delta_max and steer_vel > 0.0) or (delta <= p.delta_min and steer_vel < 0.0):
        steer_vel = 0.0
    else:
        steer_vel = min(max(steer_vel, p.steer_rate_min), p.steer_rate_max)
    a_lim = p.mu * GRAVITY
    accel = min(max(accel, -a_lim), a_lim)
    return steer_vel, accel


@njit(cache=True, nogil=True)
def rhs(p: SingleTrackParams, delta: float, v: float, yaw: float, yaw_rate: float, beta: float,
        steer_vel: float, accel: float) -> tuple[float, float, float, float, float, float, float]:
    """The state derivative in the state's order for inputs already within
    ``constrain_inputs``; the position does not enter it.

    This scalar form is what the physics integrator calls (compiled with it; it constrains the
    inputs once per step, not per stage); ``derivatives`` constrains and wraps it for arrays.
    """
    sv, a = steer_vel, accel
    lf, lr = p.lf_m, p.lr_m
    L = lf + lr
    if v < p.v_switch:  # slow, or reversing (recovery only, slow): rolling without slip
        k = lr / L
        t = math.tan(delta)
        s2 = 1.0 + k * k * t * t
        s = math.sqrt(s2)
        beta_k = math.atan(k * t)
        dt = sv * (1.0 + t * t)  # d tan(delta) / dt
        return (
            v * math.cos(yaw + beta_k),
            v * math.sin(yaw + beta_k),
            sv,
            a,
            v * t / (L * s),  # v cos(beta_k) tan(delta) / L
            (a * t / s + v * dt / (s2 * s)) / L,
            k * dt / s2,
        )
    g = GRAVITY
    mu = p.mu
    m = p.mass_kg
    h = p.h_cg_m
    load_f = mu * m * (g * lr - a * h) / L  # mu Fz_f [N]
    load_r = mu * m * (g * lf + a * h) / L
    ratio = a / (mu * g)
    rho = math.sqrt(max(0.0, 1.0 - ratio * ratio))
    inv_v = 1.0 / v
    sf = p.c_sf * (delta - beta - lf * yaw_rate * inv_v)
    sr = p.c_sr * (lr * yaw_rate * inv_v - beta)
    ff = load_f * min(max(sf, -rho), rho)
    fr = load_r * min(max(sr, -rho), rho)
    return (
        v * math.cos(yaw + beta),
        v * math.sin(yaw + beta),
        sv,
        a,
        yaw_rate,
        (lf * ff - lr * fr) / p.inertia_z,
        (ff + fr) * inv_v / m - yaw_rate,
    )


def derivatives(x: NDArray[np.float64], u: NDArray[np.float64],
                p: SingleTrackParams) -> NDArray[np.float64]:
    """(7,) time derivative of state ``x`` (7,) under input ``u`` = [steer_vel, accel] (2,)."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (ST_STATE_DIM,) or np.shape(u) != (2,):
        raise ConfigError(f"derivatives: x must be (7,) and u (2,), got {x.shape} and {np.shape(u)}")
    sv, a = constrain_inputs(p, float(x[DELTA]), float(x[V]), float(u[0]), float(u[1]))
    return np.array(rhs(p, x[DELTA], x[V], x[YAW], x[YAW_RATE], x[SLIP], sv, a))


@njit(cache=True, nogil=True)
def kinematic_slip(p: SingleTrackParams, delta: float) -> float:
    """The CoG slip angle of rolling without tyre slip, atan(lr tan(delta) / L) [rad]."""
    return math.atan(p.lr_m * math.tan(delta) / (p.lf_m + p.lr_m))


@njit(cache=True, nogil=True)
def kinematic_projection(p: SingleTrackParams, delta: float, v: float) -> tuple[float, float]:
    """(yaw_rate, slip_beta) of rolling without slip at steering ``delta`` and CoG speed ``v``."""
    beta = kinematic_slip(p, delta)
    return v * math.cos(beta) * math.tan(delta) / (p.lf_m + p.lr_m), beta


def to_state(x: NDArray[np.float64] | SingleTrackState, p: SingleTrackParams) -> State:
    """The paper's rear-axle ``State`` (x, y, v, theta, delta) of a single-track state."""
    s = x if isinstance(x, SingleTrackState) else SingleTrackState.from_array(x)
    c, sn = math.cos(s.yaw), math.sin(s.yaw)
    return State(s.x - p.lr_m * c, s.y - p.lr_m * sn, s.v * math.cos(s.slip_beta), s.yaw, s.delta)


def rear_axle_pose(x: SingleTrackState, p: SingleTrackParams) -> Pose2D:
    """The rear-axle pose (the footprint's and the planner's reference) of a state."""
    return Pose2D(x.x - p.lr_m * math.cos(x.yaw), x.y - p.lr_m * math.sin(x.yaw), x.yaw)


def from_state(state: State, p: SingleTrackParams) -> SingleTrackState:
    """A single-track state rolling without slip that matches the rear-axle ``state``."""
    beta = kinematic_slip(p, state.delta)
    v = state.v / math.cos(beta)
    c, s = math.cos(state.theta), math.sin(state.theta)
    yaw_rate = state.v * math.tan(state.delta) / p.wheelbase_m
    return SingleTrackState(state.x + p.lr_m * c, state.y + p.lr_m * s, state.delta, v,
                            state.theta, yaw_rate, beta)
