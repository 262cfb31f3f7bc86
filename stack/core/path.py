"""Planned paths, trajectories and tracking gains (paper Sec. IV-B-2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stack.core.errors import ConfigError
from stack.core.state import INPUT_DIM, STATE_DIM


@dataclass(frozen=True, slots=True)
class Path:
    """A geometric path sampled densely, with its velocity and time parameterisation.

    All arrays have the same length N >= 2 and are in the world frame.
    """

    xy: NDArray[np.float64]  # (N, 2) waypoints [m]
    s: NDArray[np.float64]  # (N,) arc length from the first waypoint [m]
    kappa: NDArray[np.float64]  # (N,) signed curvature [1/m]
    v: NDArray[np.float64]  # (N,) speed profile v(s) [m/s]
    t: NDArray[np.float64]  # (N,) time along the path t(s) = int ds / v [s]

    def __post_init__(self) -> None:
        n = len(self.xy)
        if self.xy.shape != (n, 2) or n < 2:
            raise ConfigError(f"Path.xy must be (N>=2, 2), got {self.xy.shape}")
        for name in ("s", "kappa", "v", "t"):
            if getattr(self, name).shape != (n,):
                raise ConfigError(f"Path.{name} must be ({n},), got {getattr(self, name).shape}")

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])

    @property
    def heading(self) -> NDArray[np.float64]:
        """(N,) tangent heading [rad] from finite differences."""
        d = np.gradient(self.xy, axis=0)
        return np.arctan2(d[:, 1], d[:, 0])


@dataclass(frozen=True, slots=True)
class Trajectory:
    """A dynamically feasible trajectory from direct transcription: N knots, one dt."""

    states: NDArray[np.float64]  # (N, 5) knot states [x, y, v, theta, delta]
    inputs: NDArray[np.float64]  # (N-1, 2) inputs held over each interval [u0, u1]
    dt: float  # knot spacing [s]
    t0: float = 0.0  # time of the first knot (the loop's clock) [s]

    def __post_init__(self) -> None:
        n = len(self.states)
        if self.states.shape != (n, STATE_DIM) or n < 2:
            raise ConfigError(f"Trajectory.states must be (N>=2, 5), got {self.states.shape}")
        if self.inputs.shape != (n - 1, INPUT_DIM):
            raise ConfigError(f"Trajectory.inputs must be ({n - 1}, 2), got {self.inputs.shape}")
        if not self.dt > 0:
            raise ConfigError(f"Trajectory.dt must be > 0, got {self.dt}")

    @property
    def times(self) -> NDArray[np.float64]:
        """(N,) knot times [s]."""
        return self.t0 + self.dt * np.arange(len(self.states), dtype=np.float64)

    @property
    def duration_s(self) -> float:
        return self.dt * (len(self.states) - 1)


@dataclass(frozen=True, slots=True)
class Gains:
    """Time-varying LQR gains along a trajectory: u = K_k (x - x0_k) + u0_k."""

    K: NDArray[np.float64]  # (M, 2, 5) feedback gain per tracking step
    times: NDArray[np.float64]  # (M,) time at which each gain starts to apply [s]
    x_ref: NDArray[np.float64]  # (M, 5) nominal state at each step
    u_ref: NDArray[np.float64]  # (M, 2) nominal input at each step

    def __post_init__(self) -> None:
        m = len(self.times)
        if self.K.shape != (m, INPUT_DIM, STATE_DIM):
            raise ConfigError(f"Gains.K must be ({m}, 2, 5), got {self.K.shape}")
        if self.x_ref.shape != (m, STATE_DIM) or self.u_ref.shape != (m, INPUT_DIM):
            raise ConfigError("Gains.x_ref / u_ref do not match Gains.times")
