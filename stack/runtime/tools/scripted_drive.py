"""A scripted drive: the perception stages of the paper's Sec. IV-A along a fixed route.

No dynamics: a pose moves along the route polyline at a constant speed (arc length s = v t),
heading along the route's tangent, taken over a chord of +-``heading_chord_m`` so that corners
are turned smoothly instead of in one step. At the camera rate the simulated D435 renders a
frame, the gradient filter cleans it and the mapper integrates it; the mapper publishes at its
own rate (the paper's ~3 Hz), and once more at the end. Used by ``prednav map demo`` and by
dataset collection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from stack.core import ConfigError, DepthFrame, OccupancyGrid, Pose2D
from stack.core.config import DepthCameraConfig, DepthFilterConfig, MapperConfig
from stack.perception.depth_filter import filter_depth
from stack.perception.mapper import OccupancyMapper
from stack.sim.depth_camera import DepthCamera


@dataclass(frozen=True, slots=True)
class FramePair:
    """One camera frame before and after the gradient filter."""

    raw: DepthFrame
    filtered: DepthFrame


@dataclass(frozen=True, slots=True)
class MapSnapshot:
    """A published map and the car pose when it was published."""

    stamp_s: float  # [s]
    pose_world: Pose2D  # car pose at publication
    grid: OccupancyGrid


@dataclass(frozen=True, slots=True)
class DriveResult:
    """What a scripted drive produced."""

    poses: tuple[Pose2D, ...]  # car pose at each camera frame (world frame)
    stamps_s: NDArray[np.float64]  # (F,) camera frame times [s]
    observed: OccupancyGrid  # the map published at the end of the drive
    frames: tuple[FramePair, ...] = ()  # every frame, when asked for
    snapshots: tuple[MapSnapshot, ...] = field(default=())  # every publication, when asked for


def route_length(route: NDArray[np.float64]) -> float:
    """Length of an (M, 2) polyline [m]."""
    return float(np.sum(np.hypot(*np.diff(route, axis=0).T)))


def pose_along(route: NDArray[np.float64], s: float, heading_chord_m: float = 0.3) -> Pose2D:
    """The pose at arc length ``s`` [m] along an (M, 2) route, heading along its tangent."""
    seg = np.hypot(*np.diff(route, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(cum[-1])

    def point(si: float) -> NDArray[np.float64]:
        si = min(max(si, 0.0), total)
        i = int(np.clip(np.searchsorted(cum, si, side="right") - 1, 0, len(seg) - 1))
        f = 0.0 if seg[i] == 0 else (si - cum[i]) / seg[i]
        return route[i] + f * (route[i + 1] - route[i])

    p = point(s)
    ahead, behind = point(s + heading_chord_m), point(s - heading_chord_m)
    d = ahead - behind
    return Pose2D(float(p[0]), float(p[1]), math.atan2(float(d[1]), float(d[0])))


def drive_route(truth: OccupancyGrid, route: NDArray[np.float64], *, speed_mps: float = 1.0,
                rng: np.random.Generator,
                camera: DepthCameraConfig | None = None,
                depth_filter: DepthFilterConfig | None = None,
                mapper: MapperConfig | None = None,
                keep_frames: bool = False, keep_snapshots: bool = False) -> DriveResult:
    """Drive ``route`` ((M, 2) world xy [m], M >= 2) through ``truth`` and map what is seen.

    The observed (world-aligned) map starts on the ground truth's bounding box, on its lattice
    when the ground truth is world-aligned, and grows if the drive sees past it.
    """
    camera = camera or DepthCameraConfig()
    mapper = mapper or MapperConfig()
    route = np.asarray(route, dtype=np.float64)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 2:
        raise ConfigError(f"drive_route: route must be (M, 2) with M >= 2, got shape {route.shape}")
    if not (speed_mps > 0 and math.isfinite(speed_mps)):
        raise ConfigError(f"drive_route: speed_mps must be a positive number, got {speed_mps}")
    length = route_length(route)
    sensor = DepthCamera(truth, camera)
    w, h = truth.extent_m
    corners = truth.origin.transform(np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]]))
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    mapping = OccupancyMapper(mapper, bounds_xy=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
    n_frames = int(math.floor(length / speed_mps * camera.rate_hz)) + 1
    stamps = np.arange(n_frames) / camera.rate_hz
    publish_dt = 1.0 / mapper.rate_hz
    next_publish = publish_dt
    poses: list[Pose2D] = []
    frames: list[FramePair] = []
    snapshots: list[MapSnapshot] = []
    for t in stamps:
        pose = pose_along(route, min(speed_mps * float(t), length))
        poses.append(pose)
        raw = sensor.render(pose, float(t), rng)
        filtered = filter_depth(raw, depth_filter)
        mapping.integrate(filtered)
        if keep_frames:
            frames.append(FramePair(raw, filtered))
        if t + 1e-9 >= next_publish:
            grid = mapping.publish(float(t))
            next_publish += publish_dt
            if keep_snapshots:
                snapshots.append(MapSnapshot(float(t), pose, grid))
    observed = mapping.publish(float(stamps[-1]))
    if keep_snapshots:
        snapshots.append(MapSnapshot(float(stamps[-1]), poses[-1], observed))
    return DriveResult(tuple(poses), stamps, observed, tuple(frames), tuple(snapshots))
