"""Time-varying LQR along a direct-transcription trajectory (Sec. IV-B-2, eq. 5; IV-B-3 costs).

The DT trajectory is resampled at the tracking rate (50 Hz): inside interval k the nominal state
is the bicycle integrated from knot k with the knot's input held (``bicycle.rk4_step``, the
model the DT's defects use), the nominal input is u_k. Along it the bicycle is linearised and
discretised (``bicycle.discretize``), and the discrete Riccati recursion runs backwards from
P_M = Q_f:

    K_j = -(R + B_j' P_{j+1} B_j)^-1 B_j' P_{j+1} A_j
    P_j = Q + A_j' P_{j+1} (A_j + B_j K_j)

so that u = K_j (x - x0_j) + u0_j (the paper's convention: K carries the minus sign). On a
constant segment K_0 converges to the infinite-horizon gain of ``scipy.linalg.solve_discrete_are``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from stack.core import ConfigError, Gains, Trajectory
from stack.core.config import TVLQRConfig, VehicleConfig
from stack.vehicle import bicycle


def resample(trajectory: Trajectory, rate_hz: float,
             wheelbase_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(M,) times [s], (M, 5) states and (M, 2) inputs at ``rate_hz`` over the trajectory."""
    step = 1.0 / rate_hz
    m = int(math.floor(trajectory.duration_s / step + 1e-9)) + 1
    tau = step * np.arange(m, dtype=np.float64)  # time since the first knot
    # The small offset keeps a sample that falls on a knot in that knot's interval despite round-off.
    k = np.minimum(np.floor(tau / trajectory.dt + 1e-9).astype(np.intp), len(trajectory.inputs) - 1)
    states = bicycle.rk4_step_many(trajectory.states[k], trajectory.inputs[k], tau - k * trajectory.dt,
                                   wheelbase_m)
    return trajectory.t0 + tau, states, trajectory.inputs[k]


def riccati(A: NDArray[np.float64], B: NDArray[np.float64], Q: NDArray[np.float64],
            R: NDArray[np.float64], Q_f: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 2, 5) gains of the backward recursion over (M, 5, 5) A and (M, 5, 2) B."""
    m = len(A)
    K = np.empty((m, B.shape[2], A.shape[1]))
    P = Q_f
    for j in range(m - 1, -1, -1):
        a, b = A[j], B[j]
        bp = b.T @ P
        K[j] = -_solve2(R + bp @ b, bp @ a)
        P = Q + a.T @ P @ (a + b @ K[j])
        P = 0.5 * (P + P.T)  # keep it symmetric against round-off over long horizons
    return K


def _solve2(S: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """S^-1 rhs for a symmetric positive definite 2 x 2 S (R + B'PB), in closed form: the
    general solver's call overhead dominated the recursion at 2 inputs."""
    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    inv = np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
    return inv @ rhs


def tvlqr(trajectory: Trajectory, config: TVLQRConfig | None = None,
          vehicle: VehicleConfig | None = None) -> Gains:
    """Gains at the tracking rate along ``trajectory`` (times on the loop's clock)."""
    config = config if config is not None else TVLQRConfig()
    vehicle = vehicle if vehicle is not None else VehicleConfig()
    if not np.all(np.isfinite(trajectory.states)) or not np.all(np.isfinite(trajectory.inputs)):
        raise ConfigError("tvlqr: trajectory must be finite")
    times, x_ref, u_ref = resample(trajectory, config.rate_hz, vehicle.wheelbase_m)
    step = 1.0 / config.rate_hz
    A, B = bicycle.discretize_many(x_ref, step, vehicle.wheelbase_m)
    K = riccati(A, B, np.diag(config.Q), np.diag(config.R), np.diag(config.Q_f))
    return Gains(K, times, x_ref, u_ref)
