"""Clearance field and the collision checker every planning step shares (Sec. IV-B-2).

The field is OpenCV's exact Euclidean distance transform (``DIST_L2`` with
``DIST_MASK_PRECISE``, Felzenszwalb & Huttenlocher 2012) of the planning map: occupied cells
(code >= 50, i.e. ROS' ``OCCUPIED`` = 100) are the obstacles; unknown cells count as free when
``ClearanceConfig.unknown_is_free`` (the paper's optimistic planner), otherwise as obstacles.
A value is the distance [m] from a cell centre to the centre of the nearest obstacle cell, so
an obstacle's edge is half a cell closer than the value says.

``ClearanceChecker`` answers "is this point at least ``radius_m`` from every obstacle": the RRT
validity callback (one point, pure Python, returns a Python ``bool`` as OMPL's bindings need),
line-of-sight for pruning and warm-start truncation, and the smoothed-curve check. It reads the
field bilinearly, like ``DistanceField.at``; the one-point and segment tests run compiled
(``stack.planning.clearance_kernels``), the many-point ones in numpy. Off the field it uses the lower bound
``d(p)^2 >= d(q)^2 + |p - q|^2`` (q = p projected onto the field, which is convex and holds every
obstacle) when outside counts as free, and rejects the point otherwise.

A *relaxed zone* lets a robot that ended up closer than ``radius_m`` to a wall leave: inside a
disc around the start, points need only the reduced ``relaxed_clearance_m``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from stack.core import DistanceField, OccupancyGrid, Pose2D
from stack.core.config import ClearanceConfig
from stack.planning import clearance_kernels as kern

OCCUPIED_FROM = 50  # cell codes >= this are obstacles (ROS probability semantics)
NO_OBSTACLE_M = 1.0e6  # clearance reported when a map holds no obstacle at all [m]


def build_clearance(grid: OccupancyGrid, config: ClearanceConfig) -> DistanceField:
    """Distance [m] from each cell centre of ``grid`` to the nearest obstacle cell centre."""
    free = grid.data < OCCUPIED_FROM
    if not config.unknown_is_free:
        free &= grid.data >= 0
    src = free.view(np.uint8)
    if not config.unknown_is_free:
        # Beyond the map is unknown too: a one-cell obstacle ring makes the border count.
        src = np.asarray(cv2.copyMakeBorder(src, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0), dtype=np.uint8)
    dist: NDArray[np.float32]
    if src.all():  # no obstacle anywhere: every point is (practically) unboundedly clear
        dist = np.full(grid.data.shape, np.float32(NO_OBSTACLE_M / grid.resolution))
    else:
        dist = np.asarray(cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE, dstType=cv2.CV_32F),
                          dtype=np.float32)
        if not config.unknown_is_free:
            dist = dist[1:-1, 1:-1]
    dist *= np.float32(grid.resolution)
    dist = np.ascontiguousarray(dist)
    dist.flags.writeable = False
    return DistanceField(dist, grid.resolution, grid.origin)


def crop_grid(grid: OccupancyGrid, lo_xy: NDArray[np.float64], hi_xy: NDArray[np.float64]) -> OccupancyGrid:
    """The part of ``grid`` covering the world box [lo_xy, hi_xy] [m] (whole cells, same yaw)."""
    corners = np.array([[lo_xy[0], lo_xy[1]], [hi_xy[0], lo_xy[1]], [lo_xy[0], hi_xy[1]],
                        [hi_xy[0], hi_xy[1]]])
    g = grid.world_to_grid(corners)
    c0 = max(int(np.floor(g[:, 0].min())), 0)
    r0 = max(int(np.floor(g[:, 1].min())), 0)
    c1 = min(int(np.ceil(g[:, 0].max())), grid.width)
    r1 = min(int(np.ceil(g[:, 1].max())), grid.height)
    if c0 == 0 and r0 == 0 and c1 == grid.width and r1 == grid.height:
        return grid
    if c1 - c0 < 2 or r1 - r0 < 2:
        c0, r0, c1, r1 = 0, 0, grid.width, grid.height
    o = grid.origin.transform(np.array([[c0 * grid.resolution, r0 * grid.resolution]]))[0]
    return OccupancyGrid(grid.data[r0:r1, c0:c1], grid.resolution,
                         Pose2D(float(o[0]), float(o[1]), grid.origin.yaw))


@dataclass(frozen=True, slots=True)
class ClearanceChecker:
    """Point and segment clearance tests against a DistanceField (see the module docstring)."""

    field: DistanceField
    radius_m: float  # required clearance [m]
    outside_free: bool = True  # points off the field are free space (unknown_is_free)
    relax_center: tuple[float, float] | None = None  # world xy of the relaxed zone's centre [m]
    relax_radius_m: float = 0.0  # radius of the relaxed zone [m]
    relaxed_clearance_m: float = 0.0  # clearance required inside the zone [m]
    # dataclasses.field in full: the attribute ``field`` above shadows the bare name here.
    _view: NDArray[np.float32] = dataclasses.field(init=False, repr=False)
    _frame: tuple[float, ...] = dataclasses.field(init=False, repr=False)
    _kframe: NDArray[np.float64] = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        d = np.ascontiguousarray(self.field.distance_m, dtype=np.float32)
        h, w = d.shape
        if h < 2 or w < 2:
            raise ValueError(f"ClearanceChecker: field must be at least 2x2 cells, got {d.shape}")
        o = self.field.origin
        object.__setattr__(self, "_view", d)
        object.__setattr__(self, "_frame", (float(o.x), float(o.y), math.cos(o.yaw), math.sin(o.yaw),
                                            1.0 / float(self.field.resolution), float(w - 1), float(h - 1)))
        object.__setattr__(self, "radius_m", float(self.radius_m))
        relax = None if self.relax_center is None else (*self.relax_center, float(self.relax_radius_m),
                                                         float(self.relaxed_clearance_m))
        object.__setattr__(self, "_kframe", kern.pack_frame(
            float(o.x), float(o.y), float(o.yaw), float(self.field.resolution), w, h,
            outside_free=self.outside_free, radius_m=self.radius_m, relax=relax, step_m=self.step_m))

    @property
    def kernel_args(self) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
        """The field and packed frame that ``clearance_kernels`` take, for compiled callers
        (the grid guide's search)."""
        return self._view, self._kframe

    @property
    def step_m(self) -> float:
        """Spacing of the samples a segment check evaluates [m] (half a cell)."""
        return 0.5 * self.field.resolution

    def with_radius(self, radius_m: float) -> ClearanceChecker:
        """The same checker with another required clearance (and no relaxed zone)."""
        return ClearanceChecker(self.field, radius_m, self.outside_free)

    def relaxed(self, center_xy: NDArray[np.float64], zone_radius_m: float,
                clearance_m: float) -> ClearanceChecker:
        """This checker with a relaxed zone of ``zone_radius_m`` around ``center_xy``."""
        return ClearanceChecker(self.field, self.radius_m, self.outside_free,
                                (float(center_xy[0]), float(center_xy[1])), zone_radius_m, clearance_m)

    # ------------------------------------------------------------------ one point (OMPL's hot path)

    def clearance_at(self, x: float, y: float) -> float:
        """Clearance [m] at one world point (off the field: the lower bound, or 0 if not free)."""
        return kern.clearance_point(self._view, self._kframe, x, y)

    def is_valid(self, x: float, y: float) -> bool:
        """Whether a world point [m] has the required clearance (a Python bool, as OMPL needs)."""
        return kern.point_valid(self._view, self._kframe, x, y)

    # ------------------------------------------------------------------ many points

    def clearance_many(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N,) clearance [m] at (N, 2) world points (same rules as ``clearance_at``)."""
        ox, oy, c, s, inv, wmax, hmax = self._frame
        p = np.atleast_2d(xy)
        dx, dy = p[:, 0] - ox, p[:, 1] - oy
        gx = (c * dx + s * dy) * inv - 0.5
        gy = (-s * dx + c * dy) * inv - 0.5
        cx = np.clip(gx, 0.0, wmax)
        cy = np.clip(gy, 0.0, hmax)
        x0 = np.minimum(cx.astype(np.intp), int(wmax) - 1)
        y0 = np.minimum(cy.astype(np.intp), int(hmax) - 1)
        fx, fy = cx - x0, cy - y0
        d = self.field.distance_m
        out = ((d[y0, x0] * (1.0 - fx) + d[y0, x0 + 1] * fx) * (1.0 - fy)
               + (d[y0 + 1, x0] * (1.0 - fx) + d[y0 + 1, x0 + 1] * fx) * fy)
        off2 = ((gx - cx) ** 2 + (gy - cy) ** 2) / (inv * inv)
        outside = off2 > 0.0
        if outside.any():
            out = np.where(outside, np.sqrt(out * out + off2) if self.outside_free else 0.0, out)
        return out

    def valid_many(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(N,) validity of (N, 2) world points."""
        p = np.atleast_2d(xy)
        d = self.clearance_many(p)
        ok = d >= self.radius_m
        if self.relax_center is not None:
            near = np.hypot(p[:, 0] - self.relax_center[0], p[:, 1] - self.relax_center[1])
            ok |= (near <= self.relax_radius_m) & (d >= self.relaxed_clearance_m)
        return ok

    def segment_samples(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        """(M, 2) points from a to b (both included) at most ``step_m`` apart."""
        n = max(int(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / self.step_m)), 1)
        t = np.linspace(0.0, 1.0, n + 1)[:, None]
        return a + t * (b - a)

    def trace(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float | None:
        """Walk the segment a -> b; None if it is clear, else the arc length [m] of the last
        valid sample before the first invalid one (-1.0 if ``a`` itself is invalid). Sphere
        tracing, never below ``step_m`` (``clearance_kernels.trace_segment``)."""
        r = kern.trace_segment(self._view, self._kframe, float(a[0]), float(a[1]), float(b[0]), float(b[1]))
        return None if r == kern.CLEAR else float(r)

    def segment_clearance(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        """The least clearance [m] along the segment a -> b (samples ``step_m`` apart)."""
        return float(kern.segment_min_clearance(self._view, self._kframe, float(a[0]), float(a[1]),
                                                float(b[0]), float(b[1])))

    def trace_xy(self, ax: float, ay: float, bx: float, by: float) -> bool:
        """Whether the segment (ax, ay) -> (bx, by) is clear: RRT's motion check, without arrays."""
        return kern.trace_segment(self._view, self._kframe, ax, ay, bx, by) == kern.CLEAR

    def segment_valid(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        """Whether the straight segment a -> b keeps the required clearance everywhere."""
        return self.trace(a, b) is None

    def truncate(self, polyline: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
        """The longest collision-free prefix of a (N, 2) polyline, and whether it is all of it.

        The prefix ends at the last valid sample before the first collision (so it may end
        part-way along a segment); an invalid first vertex gives an empty (0, 2) prefix.
        """
        pts = np.asarray(polyline, dtype=np.float64)
        if len(pts) == 0 or not self.is_valid(float(pts[0, 0]), float(pts[0, 1])):
            return np.empty((0, 2)), False
        for i in range(len(pts) - 1):
            last = self.trace(pts[i], pts[i + 1])
            if last is not None:
                kept = list(pts[: i + 1])
                seg = pts[i + 1] - pts[i]
                if last > 0.0:
                    kept.append(pts[i] + seg * (last / float(np.hypot(*seg))))
                return np.asarray(kept), False
        return pts, True
