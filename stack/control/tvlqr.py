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
from numba import njit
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
    """(M, 2, 5) gains of the backward recursion over (M, 5, 5) A and (M, 5, 2) B.

    Compiled (numba, ``_riccati_kernel``): in NumPy the ~100 steps of 5 x 5 products cost ~5 ms a
    replan, as much as the compiled DT solve (docs/bench.md); the kernel is the same recursion with
    the products written out."""
    if B.shape[2] != 2:
        raise ConfigError(f"riccati: the kernel is written for 2 inputs, got {B.shape[2]}")
    m = len(A)
    K = np.empty((m, B.shape[2], A.shape[1]))
    _riccati_kernel(np.ascontiguousarray(A, dtype=np.float64), np.ascontiguousarray(B, dtype=np.float64),
                    np.ascontiguousarray(Q, dtype=np.float64), np.ascontiguousarray(R, dtype=np.float64),
                    np.ascontiguousarray(Q_f, dtype=np.float64), K)
    return K


@njit(cache=True, nogil=True)
def _riccati_kernel(A: NDArray[np.float64], B: NDArray[np.float64], Q: NDArray[np.float64],
                    R: NDArray[np.float64], Q_f: NDArray[np.float64], K: NDArray[np.float64]) -> None:
    """The recursion of the module docstring into ``K``, for 2 inputs (S^-1 in closed form)."""
    m, n, nu = A.shape[0], A.shape[1], B.shape[2]
    P = Q_f.copy()
    bp = np.empty((nu, n))
    rhs = np.empty((nu, n))
    ak = np.empty((n, n))
    pak = np.empty((n, n))
    for j in range(m - 1, -1, -1):
        a, b = A[j], B[j]
        for i in range(nu):  # bp = B' P
            for c in range(n):
                acc = 0.0
                for r in range(n):
                    acc += b[r, i] * P[r, c]
                bp[i, c] = acc
        s00, s01, s10, s11 = R[0, 0], R[0, 1], R[1, 0], R[1, 1]  # S = R + B' P B
        for r in range(n):
            s00 += bp[0, r] * b[r, 0]
            s01 += bp[0, r] * b[r, 1]
            s10 += bp[1, r] * b[r, 0]
            s11 += bp[1, r] * b[r, 1]
        for i in range(nu):  # rhs = B' P A
            for c in range(n):
                acc = 0.0
                for r in range(n):
                    acc += bp[i, r] * a[r, c]
                rhs[i, c] = acc
        det = s00 * s11 - s01 * s10
        for c in range(n):  # K = -S^-1 rhs
            K[j, 0, c] = -(s11 * rhs[0, c] - s01 * rhs[1, c]) / det
            K[j, 1, c] = -(-s10 * rhs[0, c] + s00 * rhs[1, c]) / det
        for r in range(n):  # ak = A + B K
            for c in range(n):
                ak[r, c] = a[r, c] + b[r, 0] * K[j, 0, c] + b[r, 1] * K[j, 1, c]
        for r in range(n):  # pak = P ak
            for c in range(n):
                acc = 0.0
                for q in range(n):
                    acc += P[r, q] * ak[q, c]
                pak[r, c] = acc
        for r in range(n):  # P = Q + A' pak, kept symmetric against round-off over long horizons
            for c in range(n):
                acc = Q[r, c]
                for q in range(n):
                    acc += a[q, r] * pak[q, c]
                ak[r, c] = acc
        for r in range(n):
            for c in range(n):
                P[r, c] = 0.5 * (ak[r, c] + ak[c, r])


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
