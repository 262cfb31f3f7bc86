"""TVLQR (Sec. IV-B-2/3): golden gains against scipy's DARE, resampling, sign convention."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from stack.control import resample, tvlqr
from stack.core import Trajectory
from stack.core.config import TVLQRConfig, VehicleConfig
from stack.vehicle import bicycle

VEH = VehicleConfig()
CFG = TVLQRConfig()


def straight(v: float, duration_s: float, knots: int, theta: float = 0.0) -> Trajectory:
    dt = duration_s / (knots - 1)
    s = v * dt * np.arange(knots)
    states = np.stack([s * np.cos(theta), s * np.sin(theta), np.full(knots, v),
                       np.full(knots, theta), np.zeros(knots)], axis=1)
    return Trajectory(states, np.zeros((knots - 1, 2)), dt)


@pytest.mark.parametrize(("v", "theta"), [(2.0, 0.0), (4.0, 1.1)])
def test_first_gain_on_a_long_constant_segment_is_the_dare_gain(v, theta):
    gains = tvlqr(straight(v, 30.0, 31, theta), CFG, VEH)
    A, B = bicycle.discretize(gains.x_ref[0], 1.0 / CFG.rate_hz, VEH.wheelbase_m)
    Q, R = np.diag(CFG.Q), np.diag(CFG.R)
    P = solve_discrete_are(A, B, Q, R)
    K_dare = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(gains.K[0], K_dare, rtol=1e-9, atol=1e-9)
    # The paper's convention u = K (x - x0) + u0: A + B K is stable.
    assert np.max(np.abs(np.linalg.eigvals(A + B @ gains.K[0]))) < 1.0


def test_last_gain_comes_from_the_terminal_cost():
    gains = tvlqr(straight(2.0, 2.0, 10), CFG, VEH)
    A, B = bicycle.discretize(gains.x_ref[-1], 1.0 / CFG.rate_hz, VEH.wheelbase_m)
    Qf, R = np.diag(CFG.Q_f), np.diag(CFG.R)
    np.testing.assert_allclose(gains.K[-1], -np.linalg.solve(R + B.T @ Qf @ B, B.T @ Qf @ A),
                               rtol=1e-12)


def test_resampling_runs_at_the_tracking_rate_through_the_knots():
    rng = np.random.default_rng(3)
    knots, dt = 10, 0.2
    states = np.zeros((knots, 5))
    states[0] = [0.0, 0.0, 2.0, 0.3, 0.0]
    inputs = np.stack([rng.uniform(-1, 1, knots - 1), rng.uniform(-0.5, 0.5, knots - 1)], axis=1)
    for k in range(knots - 1):
        states[k + 1] = bicycle.rk4_step(states[k], inputs[k], dt, VEH.wheelbase_m)
    traj = Trajectory(states, inputs, dt, t0=7.0)
    times, x_ref, u_ref = resample(traj, 50.0, VEH.wheelbase_m)
    assert len(times) == 91
    np.testing.assert_allclose(np.diff(times), 0.02)
    assert times[0] == 7.0
    # Every 10th sample is a knot; the inputs are the knots' held inputs.
    np.testing.assert_allclose(x_ref[::10], states, atol=1e-12)
    np.testing.assert_array_equal(u_ref[:90], np.repeat(inputs, 10, axis=0))
    gains = tvlqr(traj, CFG, VEH)
    assert gains.K.shape == (91, 2, 5)
    np.testing.assert_array_equal(gains.times, times)


def _riccati_numpy(A, B, Q, R, Q_f):  # type: ignore[no-untyped-def]
    """The recursion as NumPy products, the reference the compiled kernel is checked against."""
    K = np.empty((len(A), B.shape[2], A.shape[1]))
    P = Q_f
    for j in range(len(A) - 1, -1, -1):
        a, b = A[j], B[j]
        bp = b.T @ P
        K[j] = -np.linalg.solve(R + bp @ b, bp @ a)
        P = Q + a.T @ P @ (a + b @ K[j])
        P = 0.5 * (P + P.T)
    return K


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_compiled_recursion_gives_the_numpy_recursion_s_gains(seed: int) -> None:
    from stack.control import riccati

    rng = np.random.default_rng(seed)
    cfg, veh = TVLQRConfig(), VehicleConfig()
    x = np.column_stack([rng.uniform(-5, 5, 100), rng.uniform(-5, 5, 100), rng.uniform(0.5, 4.0, 100),
                         rng.uniform(-np.pi, np.pi, 100), rng.uniform(-0.3, 0.3, 100)])
    A, B = bicycle.discretize_many(x, 1.0 / cfg.rate_hz, veh.wheelbase_m)
    args = (A, B, np.diag(cfg.Q), np.diag(cfg.R), np.diag(cfg.Q_f))
    np.testing.assert_allclose(riccati(*args), _riccati_numpy(*args), rtol=1e-9, atol=1e-12)
