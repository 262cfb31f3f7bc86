"""Occupancy mapping from filtered depth, as RTAB-Map's 2-D grid does it in the paper (Sec. IV-A).

Per frame (``integrate``):

1. Back-project every ``pixel_stride``-th valid pixel (u, v, z) with the pinhole intrinsics::

       x_right = (u - cx) / fx * z      y_down = (v - cy) / fy * z
       forward = z,  left = -x_right,   up = h_camera - y_down

   and drop points farther than ``range_max_m`` from the camera (RTAB-Map's Grid/RangeMax).
2. Points with ``obstacle_min_height_m <= up <= obstacle_max_height_m`` are obstacles, points
   below the band are floor, points above it are ignored (Grid/MinObstacleHeight,
   Grid/MaxObstacleHeight, Grid/MinGroundHeight).
3. Cells of obstacle points are hits. Free space is ray-traced from the camera to every obstacle
   cell and every floor cell (Grid/RayTracing); floor cells are free too. Pixels with no return
   mark nothing, so nothing beyond the range limit becomes known. Each cell is updated at most
   once per frame, and a hit wins over a miss in the same frame. All pixels of one image column
   lie in one vertical plane through the camera, so their 2-D rays are collinear: one ray per
   column, to its farthest point, crosses the cells of all the others (the same free cells at a
   fraction of the cost; with the disparity-domain filter keeping the far floor, tracing every
   floor cell had doubled the per-frame time).
4. Log-odds update with clamping, RTAB-Map's defaults: hit +0.85 (p = 0.7), miss -0.4 (p = 0.4),
   clamped to [-2.0, 3.5] (p in [0.12, 0.97]).

``publish`` thresholds the log-odds into ROS codes: > occupied_threshold -> 100, < free_threshold
-> 0, otherwise (never seen, or contradictory evidence) -> -1.

An obstacle point on a wall face lies on the boundary of the wall's cell; binning it exactly
would put about half the hits into the free cell in front. Hits are therefore binned half a
cell beyond the measured surface along the ray.

The global map is world-aligned and grows by ``margin_m`` whenever a frame reaches past its
edge (the real car's bounds are unknown); cells stay on the lattice of the initial bounds.
Reference: Labbe & Michaud, "RTAB-Map as an open-source lidar and visual SLAM library", JFR 2019.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from stack.core import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    CameraIntrinsics,
    ConfigError,
    DepthFrame,
    OccupancyGrid,
    Pose2D,
)
from stack.core.config import MapperConfig
from stack.perception.mapper_kernel import project, update


def update_log_odds(log_odds: NDArray[np.float32], hits: tuple[NDArray[np.intp], NDArray[np.intp]],
                    misses: tuple[NDArray[np.intp], NDArray[np.intp]], config: MapperConfig) -> None:
    """One frame's update, in place: each listed cell once, hits win over misses, then clamp.

    ``hits`` and ``misses`` are (rows, cols) index arrays into ``log_odds`` (duplicates allowed).
    The rule as array operations, for callers with their own hits and misses; ``integrate`` applies
    it inside the compiled ``mapper_kernel.update``, which the tests hold against this form.
    """
    hit_mask = np.zeros(log_odds.shape, dtype=bool)
    hit_mask[hits] = True
    miss_mask = np.zeros(log_odds.shape, dtype=bool)
    miss_mask[misses] = True
    miss_mask &= ~hit_mask
    log_odds[hit_mask] += np.float32(config.log_odds_hit)
    log_odds[miss_mask] += np.float32(config.log_odds_miss)
    np.clip(log_odds, config.log_odds_min, config.log_odds_max, out=log_odds)


def log_odds_to_codes(log_odds: NDArray[np.float32], config: MapperConfig) -> NDArray[np.int8]:
    """ROS codes of a log-odds array: occupied above, free below the thresholds, else unknown."""
    codes = np.full(log_odds.shape, UNKNOWN, dtype=np.int8)
    codes[log_odds > config.occupied_threshold] = OCCUPIED
    codes[log_odds < config.free_threshold] = FREE
    return codes


class OccupancyMapper:
    """A growing global log-odds grid fed with depth frames.

    Args:
        config: mapping parameters.
        bounds_xy: initial (xmin, ymin, xmax, ymax) covered [m], world frame; the lattice of the
            map's cells is anchored at (xmin, ymin). Default: a square of ``margin_m`` around
            the world origin.
    """

    def __init__(self, config: MapperConfig | None = None, *,
                 bounds_xy: tuple[float, float, float, float] | None = None) -> None:
        config = config or MapperConfig()
        self.config = config
        m = config.margin_m
        xmin, ymin, xmax, ymax = bounds_xy if bounds_xy is not None else (-m, -m, m, m)
        if not (xmax > xmin and ymax > ymin):
            raise ConfigError(
                f"OccupancyMapper: bounds_xy must have xmax > xmin and ymax > ymin, got {bounds_xy}")
        res = config.resolution_m
        self._origin = np.array([xmin, ymin], dtype=np.float64)  # world xy of cell (0, 0)'s corner [m]
        shape = (int(math.ceil((ymax - ymin) / res)), int(math.ceil((xmax - xmin) / res)))
        self._log_odds = np.zeros(shape, dtype=np.float32)  # (H, W), row = +y, col = +x
        # its ROS codes, kept up to date window by window: thresholding the whole grid at each
        # 15 Hz publish cost 1.3 ms on a 70 x 90 m building
        self._codes = log_odds_to_codes(self._log_odds, config)
        self._rays: dict[CameraIntrinsics, tuple[NDArray[np.float64], NDArray[np.float64],
                                                 NDArray[np.intp], NDArray[np.intp]]] = {}
        self.frames_integrated = 0
        self.stamp_s: float | None = None  # stamp of the last published map [s]

    @property
    def log_odds(self) -> NDArray[np.float32]:
        """A read-only view of the (H, W) log-odds grid (row = +y, col = +x)."""
        view = self._log_odds.view()
        view.flags.writeable = False
        return view

    @property
    def origin_xy(self) -> tuple[float, float]:
        """World xy of cell (0, 0)'s lower-left corner [m]."""
        return float(self._origin[0]), float(self._origin[1])

    def integrate(self, frame: DepthFrame) -> None:
        """Add one (filtered) depth frame to the map (the loops compiled: perception/mapper_kernel.py)."""
        cfg = self.config
        res = cfg.resolution_m
        cam = frame.pose_world
        left_n, up_n, vi, ui = self._pixel_rays(frame)
        xy, obstacle, column, horiz = project(
            frame.depth_m, left_n, up_n, vi, ui, cfg.range_max_m ** 2, frame.height_m, cfg.obstacle_min_height_m,
            cfg.obstacle_max_height_m, res, cam.x, cam.y, math.cos(cam.yaw), math.sin(cam.yaw))
        if xy.shape[0] == 0:
            return
        r0, r1, c0, c1 = self._frame_window(xy, cam.xy)
        cam_g = (cam.xy - self._origin) / res - np.array([c0, r0])  # the camera in window cells
        win = self._log_odds[r0:r1, c0:c1]
        update(win, xy, obstacle, column, horiz, float(self._origin[0]), float(self._origin[1]), res, c0,
               r0, float(cam_g[0]), float(cam_g[1]), cfg.noise_min_points, cfg.log_odds_hit,
               cfg.log_odds_miss, cfg.log_odds_min, cfg.log_odds_max)
        self._codes[r0:r1, c0:c1] = log_odds_to_codes(win, cfg)
        self.frames_integrated += 1

    def publish(self, stamp_s: float) -> OccupancyGrid:
        """The current map as ROS codes (-1 / 0 / 100), world-aligned; records ``stamp_s``."""
        self.stamp_s = float(stamp_s)
        codes = self._codes.copy()
        codes.flags.writeable = False  # OccupancyGrid keeps read-only arrays without a copy
        return OccupancyGrid(codes, self.config.resolution_m, Pose2D(*self.origin_xy, 0.0))

    def _frame_window(self, xy: NDArray[np.float64], cam_xy: NDArray[np.float64]) -> tuple[int, int, int, int]:
        """Rows r0:r1 and columns c0:c1 of the cells around a frame's points and the camera (the
        work is done in this window: cheap clamping and masks), the map grown to cover them."""
        res = self.config.resolution_m
        # per column: NumPy reduces an (N, 2) array over axis 0 ~30x slower (0.47 against 0.017 ms)
        x, y = xy[:, 0], xy[:, 1]
        lo = np.minimum(np.array([x.min(), y.min()]), cam_xy) - res
        hi = np.maximum(np.array([x.max(), y.max()]), cam_xy) + res
        self._ensure_covers(lo, hi)
        r0, c0 = np.floor((lo - self._origin)[::-1] / res).astype(np.intp)
        r1, c1 = np.ceil((hi - self._origin)[::-1] / res).astype(np.intp) + 1
        return int(r0), int(r1), int(c0), int(c1)

    def _pixel_rays(self, frame: DepthFrame) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                      NDArray[np.intp], NDArray[np.intp]]:
        """Of every ``pixel_stride``-th pixel: left / up per metre of depth, row and column (cached
        per camera)."""
        k = frame.intrinsics
        if k not in self._rays:
            s = self.config.pixel_stride
            vv, uu = np.mgrid[0:k.height:s, 0:k.width:s]
            self._rays[k] = (-(uu.ravel() - k.cx) / k.fx, -(vv.ravel() - k.cy) / k.fy,
                             vv.ravel().astype(np.intp), uu.ravel().astype(np.intp))
        return self._rays[k]

    def _ensure_covers(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
        """Grow the grid (by margin_m, on the same lattice) so that it covers [lo, hi]."""
        res, m = self.config.resolution_m, self.config.margin_m
        h, w = self._log_odds.shape
        top = self._origin + np.array([w, h]) * res
        if np.all(lo >= self._origin) and np.all(hi <= top):
            return
        grow_lo = np.where(lo < self._origin, np.ceil((self._origin - lo + m) / res), 0).astype(np.intp)
        grow_hi = np.where(hi > top, np.ceil((hi - top + m) / res), 0).astype(np.intp)
        new = np.zeros((h + grow_lo[1] + grow_hi[1], w + grow_lo[0] + grow_hi[0]), dtype=np.float32)
        new[grow_lo[1]:grow_lo[1] + h, grow_lo[0]:grow_lo[0] + w] = self._log_odds
        self._log_odds = new
        codes = np.full(new.shape, UNKNOWN, dtype=np.int8)
        codes[grow_lo[1]:grow_lo[1] + h, grow_lo[0]:grow_lo[0] + w] = self._codes
        self._codes = codes
        self._origin = self._origin - grow_lo * res
