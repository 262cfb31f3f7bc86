"""Physics stepping: steady circles, where the kinematic and dynamic models agree and part,
the integrator's accuracy, and a hard stop's distance."""

import math

import numpy as np
import pytest

from stack.core import ConfigError, DriveCommand, State
from stack.core.config import SingleTrackConfig, VehicleConfig
from stack.sim.actuators import Actuators
from stack.sim.physics import SingleTrackPhysics
from stack.vehicle import bicycle
from stack.vehicle.single_track import (
    GRAVITY,
    SingleTrackParams,
    from_state,
    kinematic_slip,
    to_state,
)

P = SingleTrackParams.from_config(SingleTrackConfig(), VehicleConfig())
L = P.wheelbase_m


def _fit_radius(xy: np.ndarray) -> float:
    """Least-squares (Kasa) circle radius through (N, 2) points."""
    A = np.c_[2 * xy, np.ones(len(xy))]
    cx, cy, c = np.linalg.lstsq(A, (xy**2).sum(1), rcond=None)[0]
    return math.sqrt(c + cx * cx + cy * cy)


def _circle(v: float, delta: float, seconds: float = 6.0) -> tuple[float, SingleTrackPhysics]:
    """Constant steering and speed from a rolling start; the rear axle's radius over the
    second half (after the transient)."""
    ph = SingleTrackPhysics(P, 200.0, from_state(State(0.0, 0.0, v, 0.0, delta), P))
    n = int(seconds * 200)
    pts = []
    for i in range(n):
        ph.step(0.0, 0.0)
        if i >= n // 2:
            s = to_state(ph.snapshot(), P)
            pts.append((s.x, s.y))
    return _fit_radius(np.array(pts)), ph


def test_kinematic_regime_circle_has_radius_L_over_tan_delta() -> None:
    radius, ph = _circle(0.4, 0.25)  # below v_switch = 0.5 m/s: rolling without slip
    assert radius == pytest.approx(L / math.tan(0.25), rel=1e-6)
    assert ph.state[6] == pytest.approx(kinematic_slip(P, 0.25), abs=1e-12)


def test_low_speed_single_track_circle_is_close_to_kinematic() -> None:
    # 1 m/s on delta = 0.2: lateral acceleration 0.6 m/s^2, a few % of mu g
    radius, ph = _circle(1.0, 0.2)
    r_kin = L / math.tan(0.2)
    assert abs(radius - r_kin) / r_kin < 0.03
    assert abs(ph.state[6] - kinematic_slip(P, 0.2)) < 0.02


def test_high_lateral_acceleration_single_track_slides_wide() -> None:
    # 4 m/s on delta = 0.2: the kinematic model would pull 16 / 1.63 = 9.8 m/s^2 (~0.95 mu g)
    radius, ph = _circle(4.0, 0.2)
    r_kin = L / math.tan(0.2)
    assert radius > 1.10 * r_kin  # understeers wide
    assert abs(ph.state[6] - kinematic_slip(P, 0.2)) > 0.1  # the body slips [rad]
    v = ph.state[3]
    assert v**2 / radius <= 1.02 * P.mu * GRAVITY  # no more grip than the tyres have


def test_radius_grows_with_speed_on_fixed_steering() -> None:
    radii = [_circle(v, 0.2, 4.0)[0] for v in (1.0, 2.0, 3.0, 4.0)]
    assert all(b > a for a, b in zip(radii, radii[1:], strict=False))


def test_models_agree_at_low_speed_over_a_manoeuvre() -> None:
    # the paper's bicycle vs the truth through the same steering sweep at 0.8 m/s for 2 s:
    # within 2 cm of each other
    x_b = np.array([0.0, 0.0, 0.8, 0.0, 0.0])
    ph = SingleTrackPhysics(P, 200.0, from_state(State(*x_b), P))
    for k in range(400):
        sv = 0.3 if (k // 100) % 2 == 0 else -0.3
        x_b = bicycle.rk4_step(x_b, np.array([0.0, sv]), 0.005, L)
        ph.step(sv, 0.0)
    s = to_state(ph.snapshot(), P)
    assert math.hypot(s.x - x_b[0], s.y - x_b[1]) < 0.02


def test_rk4_at_200hz_matches_a_fine_reference() -> None:
    start = from_state(State(0.0, 0.0, 3.0, 0.0, 0.0), P)
    coarse = SingleTrackPhysics(P, 200.0, start)
    fine = SingleTrackPhysics(P, 4000.0, start)
    for k in range(400):  # 2 s, steering in and out
        sv = 1.0 if k < 200 else -1.0
        coarse.step(sv, 0.5)
        for _ in range(20):
            fine.step(sv, 0.5)
    assert math.hypot(coarse.state[0] - fine.state[0], coarse.state[1] - fine.state[1]) < 1e-3


def test_hard_stop_from_4_mps_takes_its_friction_limited_distance() -> None:
    act = Actuators()
    ph = SingleTrackPhysics(P, 200.0, from_state(State(0.0, 0.0, 4.0, 0.0, 0.0), P))
    brake = DriveCommand(4.0, 0.0, brake=True)
    steps = 0
    while ph.state[3] > 0.0 and steps < 2000:
        sv, a = act.inputs(brake, ph.state[2], ph.state[3], ph.dt_s)
        ph.step(sv, a)
        steps += 1
    d = ph.state[0] - from_state(State(0.0, 0.0, 4.0, 0.0, 0.0), P).x
    a_max = min(P.mu * GRAVITY, SingleTrackConfig().brake_decel_max)  # 9.0 m/s^2 here
    assert d == pytest.approx(4.0**2 / (2 * a_max), rel=0.02)  # ~0.89 m
    assert d >= 4.0**2 / (2 * P.mu * GRAVITY)  # never shorter than the tyres allow
    assert ph.state[3] == pytest.approx(0.0, abs=1e-12)  # stopped, not reversing (round-off)


def test_speed_never_negative_and_yaw_wrapped() -> None:
    ph = SingleTrackPhysics(P, 200.0, from_state(State(0.0, 0.0, 0.6, 3.1, 0.3), P))
    for _ in range(2000):
        ph.step(0.0, -1.0 if ph.state[3] > 0.2 else 0.0)
        assert ph.state[3] >= 0.0
        assert -math.pi <= ph.state[4] < math.pi


def test_physics_rate_below_200hz_is_refused() -> None:
    with pytest.raises(ConfigError):
        SingleTrackPhysics(P, 100.0)
