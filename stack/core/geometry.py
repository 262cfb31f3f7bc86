"""Planar poses and angle helpers (world frame: x forward/east, y left/north, yaw CCW) [m, rad]."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import NDArray


@overload
def wrap_angle(a: float) -> float: ...
@overload
def wrap_angle(a: NDArray[np.float64]) -> NDArray[np.float64]: ...
def wrap_angle(a: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
    """Wrap an angle (or an array of angles) to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose: position [m] and heading yaw [rad] in the world frame."""

    x: float
    y: float
    yaw: float = 0.0

    @property
    def xy(self) -> NDArray[np.float64]:
        """(2,) position [m]."""
        return np.array([self.x, self.y], dtype=np.float64)

    def transform(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map (N, 2) points from this pose's body frame to the parent (world) frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        p = np.asarray(points, dtype=np.float64)
        return np.stack([self.x + c * p[:, 0] - s * p[:, 1], self.y + s * p[:, 0] + c * p[:, 1]], axis=1)

    def inverse_transform(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map (N, 2) world points into this pose's body frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        p = np.asarray(points, dtype=np.float64) - np.array([self.x, self.y])
        return np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]], axis=1)

    def distance_to(self, x: float, y: float) -> float:
        """Euclidean distance from this pose's position to (x, y) [m]."""
        return math.hypot(x - self.x, y - self.y)
