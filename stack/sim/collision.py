"""The car's footprint against the ground-truth occupancy grid: collision and clearance.

The footprint is VehicleConfig's rectangle (``length_m`` x ``width_m``) around the **rear
axle**, the reference point of the paper's ``State`` and of ``stack.vehicle.bicycle``: in the
body frame of the rear-axle pose it spans ``x in [-rear_overhang, length - rear_overhang]``,
``y in [-width / 2, width / 2]``.

Obstacles are occupied cells and everything off the grid (unknown cells too when
``unknown_is_obstacle``). Built once per world: a Euclidean distance transform (OpenCV, exact
``DIST_MASK_PRECISE``) of the grid padded with one ring of obstacle cells, giving for every
cell centre the distance to the nearest obstacle cell centre.

- ``collides(pose)``: some footprint sample (a lattice over the rectangle at half a cell
  spacing) lies in an obstacle cell. A fast path skips the lattice when the cell under the
  footprint's centre is farther from every obstacle than the footprint's circumradius plus
  the lookup's worst-case error (sqrt(2) cells).
- ``clearance_m(pose)``: the distance from the footprint to the nearest obstacle [m], 0 in
  collision: the minimum over the rectangle's outline samples of the bilinearly interpolated
  centre distance minus half a cell (exact for a wall along grid lines; the outline spacing of
  half a cell bounds the error elsewhere to about a quarter cell).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from stack.core import OCCUPIED, UNKNOWN, ConfigError, OccupancyGrid, Pose2D
from stack.core.config import VehicleConfig
from stack.sim.footprint_kernel import FootprintGrid, centre_distance, outline_distance
from stack.sim.footprint_kernel import collides_at as footprint_collides


@dataclass(frozen=True, slots=True)
class Footprint:
    """The car's rectangle in the rear-axle body frame [m]."""

    length_m: float = 0.55
    width_m: float = 0.30
    rear_overhang_m: float = 0.11  # rear axle to the rear bumper

    def __post_init__(self) -> None:
        if not (self.length_m > 0 and self.width_m > 0 and 0 <= self.rear_overhang_m <= self.length_m):
            raise ConfigError(f"Footprint: need length, width > 0 and 0 <= rear_overhang <= length, "
                              f"got {self.length_m}, {self.width_m}, {self.rear_overhang_m}")

    @classmethod
    def from_config(cls, vehicle: VehicleConfig) -> Footprint:
        return cls(vehicle.length_m, vehicle.width_m, vehicle.rear_overhang_m)

    @property
    def centre_offset_m(self) -> float:
        """Body-x of the rectangle's centre ahead of the rear axle [m]."""
        return 0.5 * self.length_m - self.rear_overhang_m

    @property
    def circumradius_m(self) -> float:
        return 0.5 * math.hypot(self.length_m, self.width_m)

    def corners(self, pose: Pose2D) -> NDArray[np.float64]:
        """(4, 2) world corners [m], counter-clockwise from rear right."""
        x0, x1 = -self.rear_overhang_m, self.length_m - self.rear_overhang_m
        hw = 0.5 * self.width_m
        return pose.transform(np.array([[x0, -hw], [x1, -hw], [x1, hw], [x0, hw]]))

    def outline(self, spacing_m: float) -> NDArray[np.float64]:
        """(N, 2) body-frame points on the rectangle's edges, at most ``spacing_m`` apart."""
        x0, x1 = -self.rear_overhang_m, self.length_m - self.rear_overhang_m
        hw = 0.5 * self.width_m
        nx = max(1, math.ceil(self.length_m / spacing_m))
        ny = max(1, math.ceil(self.width_m / spacing_m))
        xs = np.linspace(x0, x1, nx + 1)
        ys = np.linspace(-hw, hw, ny + 1)[1:-1]
        return np.concatenate([
            np.stack([xs, np.full_like(xs, -hw)], 1), np.stack([xs, np.full_like(xs, hw)], 1),
            np.stack([np.full_like(ys, x0), ys], 1), np.stack([np.full_like(ys, x1), ys], 1),
        ])

    def lattice(self, spacing_m: float) -> NDArray[np.float64]:
        """(N, 2) body-frame points filling the rectangle (edges included), ``spacing_m`` apart."""
        x0, x1 = -self.rear_overhang_m, self.length_m - self.rear_overhang_m
        hw = 0.5 * self.width_m
        xs = np.linspace(x0, x1, max(1, math.ceil(self.length_m / spacing_m)) + 1)
        ys = np.linspace(-hw, hw, max(1, math.ceil(self.width_m / spacing_m)) + 1)
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx.ravel(), gy.ravel()], 1)


class CollisionChecker:
    """Footprint collision and clearance against one ground-truth grid (build once per world)."""

    def __init__(self, grid: OccupancyGrid, footprint: Footprint | None = None, *,
                 unknown_is_obstacle: bool = False) -> None:
        self.grid = grid
        self.footprint = footprint if footprint is not None else Footprint()
        res = grid.resolution
        obstacle = grid.data == OCCUPIED
        if unknown_is_obstacle:
            obstacle |= grid.data == UNKNOWN
        free = np.zeros((grid.height + 2, grid.width + 2), dtype=np.uint8)  # the ring stays 0
        free[1:-1, 1:-1] = ~obstacle
        dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        o = grid.origin
        spacing = 0.5 * res
        # (H+2, W+2) distance from each padded cell centre to the nearest obstacle centre [m]
        self.kernel = FootprintGrid(dist.astype(np.float64) * res, self.footprint.lattice(spacing),
                                    self.footprint.outline(spacing), o.x, o.y, math.cos(o.yaw), math.sin(o.yaw),
                                    1.0 / res, self.footprint.circumradius_m + math.sqrt(2.0) * res,
                                    self.footprint.centre_offset_m)
        self._half_cell = 0.5 * res

    def distance_at(self, x: float, y: float) -> float:
        """Distance from the centre of the cell containing (x, y) to the nearest obstacle
        cell centre [m]; 0 in an obstacle or off the grid."""
        return centre_distance(self.kernel, float(x), float(y))

    def collides(self, pose: Pose2D) -> bool:
        """Whether the footprint at the rear-axle ``pose`` overlaps an obstacle."""
        return self.collides_at(pose.x, pose.y, pose.yaw)

    def collides_at(self, x: float, y: float, yaw: float) -> bool:
        """``collides`` for a rear-axle pose given as floats [m, m, rad]."""
        return footprint_collides(self.kernel, float(x), float(y), float(yaw))

    def clearance_m(self, pose: Pose2D) -> float:
        """Distance from the footprint at the rear-axle ``pose`` to the nearest obstacle [m]."""
        if self.collides(pose):
            return 0.0
        dist = outline_distance(self.kernel, pose.x, pose.y, math.cos(pose.yaw), math.sin(pose.yaw))
        return max(0.0, dist - self._half_cell)
