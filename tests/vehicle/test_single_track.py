"""Single-track truth: derivatives against hand-computed values, limits, frame conversions."""

import math

import numpy as np
import pytest

from stack.core import ConfigError, State
from stack.core.config import SingleTrackConfig, VehicleConfig
from stack.vehicle import bicycle
from stack.vehicle.single_track import (
    GRAVITY,
    SingleTrackParams,
    SingleTrackState,
    derivatives,
    from_state,
    kinematic_projection,
    to_state,
)

P = SingleTrackParams.from_config(SingleTrackConfig(), VehicleConfig())
# f1tenth_gym's 1/10-scale car
MU, CSF, CSR, LF, LR, H, M, IZ = 1.0489, 4.718, 5.4562, 0.15875, 0.17145, 0.074, 3.74, 0.04712
L = LF + LR
G = 9.81


def test_dynamic_branch_matches_commonroad_linear_st_to_many_digits() -> None:
    # inside the friction limit the model is CommonRoad's / f1tenth_gym's linear-tyre ST model;
    # golden values from its expanded equations (CommonRoad vehicle models doc, ST model)
    x = np.array([1.0, 2.0, 0.05, 2.0, 0.3, 0.4, 0.01])  # x, y, delta, v, yaw, r, beta
    u = np.array([0.5, 1.0])  # steer_vel, accel
    expected = [1.9046671397714268, 0.610117272886887, 0.5, 1.0, 0.4, -6.840888562199311,
                0.042794944621435516]
    np.testing.assert_allclose(derivatives(x, u, P), expected, rtol=1e-12, atol=1e-13)
    # and the same numbers written out term by term
    d, v, r, b, a = 0.05, 2.0, 0.4, 0.01, 1.0
    zf, zr = G * LR - a * H, G * LF + a * H
    r_dot = (-MU * M / (v * IZ * L) * (LF**2 * CSF * zf + LR**2 * CSR * zr) * r
             + MU * M / (IZ * L) * (LR * CSR * zr - LF * CSF * zf) * b
             + MU * M / (IZ * L) * LF * CSF * zf * d)
    b_dot = ((MU / (v**2 * L) * (CSR * zr * LR - CSF * zf * LF) - 1) * r
             - MU / (v * L) * (CSR * zr + CSF * zf) * b + MU / (v * L) * CSF * zf * d)
    assert derivatives(x, u, P)[5] == pytest.approx(r_dot, rel=1e-13)
    assert derivatives(x, u, P)[6] == pytest.approx(b_dot, rel=1e-13)


def test_tyre_forces_saturate_at_the_friction_ellipse() -> None:
    # both axles far beyond their peak slip, braking at 5 m/s^2: each lateral force is
    # mu Fz sqrt(1 - (a / mu g)^2), however large the slip angle
    x = np.array([0.0, 0.0, 0.3, 3.0, 0.0, 0.0, -0.3])
    a = -5.0
    rho = math.sqrt(1 - (a / (MU * G)) ** 2)
    ff = MU * M * (G * LR - a * H) / L * rho  # front slip +0.6 rad -> +peak
    fr = MU * M * (G * LF + a * H) / L * rho  # rear slip +0.3 rad -> +peak
    f = derivatives(x, np.array([0.0, a]), P)
    assert f[5] == pytest.approx((LF * ff - LR * fr) / IZ, rel=1e-13)
    assert f[6] == pytest.approx((ff + fr) / (M * 3.0), rel=1e-13)
    # doubling the slip changes nothing once saturated
    x2 = x.copy()
    x2[6] = -0.6
    f2 = derivatives(x2, np.array([0.0, a]), P)
    assert f2[5] == pytest.approx(f[5], rel=1e-13)


def test_kinematic_branch_below_switching_speed() -> None:
    x = np.array([0.0, 0.0, 0.2, 0.3, 1.0, 0.0, 0.0])
    sv, a = 0.7, -0.5
    f = derivatives(x, np.array([sv, a]), P)
    k = LR / L
    beta = math.atan(k * math.tan(0.2))
    beta_dot = k * sv / math.cos(0.2) ** 2 / (1 + (k * math.tan(0.2)) ** 2)
    # yaw rate v cos(beta) tan(delta) / L = v sin(beta) / lr, differentiated in that form
    r_dot = (a * math.sin(beta) + 0.3 * math.cos(beta) * beta_dot) / LR
    expected = [0.3 * math.cos(1.0 + beta), 0.3 * math.sin(1.0 + beta), sv, a,
                0.3 * math.sin(beta) / LR, r_dot, beta_dot]
    np.testing.assert_allclose(f, expected, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(
        f, [0.1347759306563881, 0.26802135832001234, 0.7, -0.5, 0.18315848833118636,
            0.34599511436472774, 0.37425062306140067], rtol=1e-9)


def test_kinematic_branch_rear_axle_moves_as_the_paper_bicycle() -> None:
    state = State(1.0, -2.0, 0.4, 0.6, 0.25)
    st = from_state(state, P)
    f = derivatives(st.as_array(), np.array([0.3, 0.2]), P)
    # rear axle = CoG - lr (cos yaw, sin yaw): its velocity is the bicycle's x', y'
    fb = bicycle.f(state.as_array(), np.array([0.2, 0.3]), L)
    rear_dx = f[0] + LR * math.sin(st.yaw) * f[4]
    rear_dy = f[1] - LR * math.cos(st.yaw) * f[4]
    assert rear_dx == pytest.approx(fb[0], rel=1e-12)
    assert rear_dy == pytest.approx(fb[1], rel=1e-12)
    assert f[4] == pytest.approx(fb[3], rel=1e-12)


def test_bicycle_derivative_golden() -> None:
    f = bicycle.f(np.array([0.0, 0.0, 2.0, 0.5, 0.1]), np.array([1.0, -0.2]), 0.33)
    np.testing.assert_allclose(
        f, [2 * math.cos(0.5), 2 * math.sin(0.5), 1.0, 2 * math.tan(0.1) / 0.33, -0.2], rtol=1e-14)
    assert f[3] == pytest.approx(0.6080889217300033, rel=1e-12)  # 2 tan(0.1) / 0.33


def test_acceleration_is_friction_limited() -> None:
    x = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    assert derivatives(x, np.array([0.0, 50.0]), P)[3] == pytest.approx(MU * GRAVITY)
    assert derivatives(x, np.array([0.0, -50.0]), P)[3] == pytest.approx(-MU * GRAVITY)


def test_steering_rate_and_stops_are_enforced() -> None:
    x = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    assert derivatives(x, np.array([5.0, 0.0]), P)[2] == 1.5
    assert derivatives(x, np.array([-5.0, 0.0]), P)[2] == -1.5
    at_stop = x.copy()
    at_stop[2] = 0.3
    assert derivatives(at_stop, np.array([1.0, 0.0]), P)[2] == 0.0
    assert derivatives(at_stop, np.array([-1.0, 0.0]), P)[2] == -1.0


def test_state_conversions_round_trip_and_reference_point() -> None:
    s = State(3.0, 4.0, 2.0, -2.5, -0.2)
    st = from_state(s, P)
    assert st.x == pytest.approx(3.0 + LR * math.cos(-2.5))  # CoG lr ahead of the rear axle
    assert (st.yaw_rate, st.slip_beta) == pytest.approx(kinematic_projection(P, st.delta, st.v))
    back = to_state(st, P)
    np.testing.assert_allclose(back.as_array(), s.as_array(), atol=1e-12)
    assert SingleTrackState.from_array(st.as_array()) == st


def test_bad_shapes_raise() -> None:
    with pytest.raises(ConfigError):
        derivatives(np.zeros(5), np.zeros(2), P)
