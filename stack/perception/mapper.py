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


def update_log_odds(log_odds: NDArray[np.float32], hits: tuple[NDArray[np.intp], NDArray[np.intp]],
                    misses: tuple[NDArray[np.intp], NDArray[np.intp]], config: MapperConfig) -> None:
    """One frame's update, in place: each listed cell once, hits win over misses, then clamp.

    ``hits`` and ``misses`` are (rows, cols) index arrays into ``log_odds`` (duplicates allowed).
    """
    hit_mask = np.zeros(log_odds.shape, dtype=bool)
    hit_mask[hits] = True
    miss_mask = np.zeros(log_odds.shape, dtype=bool)
    miss_mask[misses] = True
    miss_mask &= ~hit_mask
    log_odds[hit_mask] += np.float32(config.log_odds_hit)
    log_odds[miss_mask] += np.float32(config.log_odds_miss)
    np.clip(log_odds, config.log_odds_min, config.log_odds_max, out=log_odds)


def _neighbourhood_counts(flat: NDArray[np.intp], shape: tuple[int, ...]) -> NDArray[np.intp]:
    """(H*W,) number of the points (flat cell indices) in each cell's 3x3 neighbourhood."""
    h, w = shape
    counts = np.bincount(flat, minlength=h * w).reshape(h, w)
    padded = np.pad(counts, 1)
    near = sum(padded[1 + dr:1 + dr + h, 1 + dc:1 + dc + w] for dr in (-1, 0, 1) for dc in (-1, 0, 1))
    return np.asarray(near).ravel()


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
        """Add one (filtered) depth frame to the map."""
        cfg = self.config
        res = cfg.resolution_m
        cam = frame.pose_world
        pts_cam, column = self._back_project(frame)  # (N, 3) forward, left, up [m]; (N,) image column
        if pts_cam.shape[0] == 0:
            return
        up = pts_cam[:, 2] + frame.height_m
        obstacle = (up >= cfg.obstacle_min_height_m) & (up <= cfg.obstacle_max_height_m)
        floor = up < cfg.obstacle_min_height_m
        fwd_left = pts_cam[:, :2]
        horiz = np.hypot(fwd_left[:, 0], fwd_left[:, 1])
        # Bin hits half a cell behind the surface (see the module docstring).
        push = np.where(obstacle, 0.5 * res / np.maximum(horiz, 1e-9), 0.0)
        xy = cam.transform(fwd_left * (1.0 + push)[:, None])
        keep = obstacle | floor
        xy, obstacle, column, horiz = xy[keep], obstacle[keep], column[keep], horiz[keep]
        if xy.shape[0] == 0:
            return
        lo = np.minimum(xy.min(axis=0), cam.xy) - res
        hi = np.maximum(xy.max(axis=0), cam.xy) + res
        self._ensure_covers(lo, hi)
        # Work in a window around this frame: cheap clamping and masks.
        r0, c0 = np.floor((lo - self._origin)[::-1] / res).astype(np.intp)
        r1, c1 = np.ceil((hi - self._origin)[::-1] / res).astype(np.intp) + 1
        win = self._log_odds[r0:r1, c0:c1]
        g = (xy - self._origin) / res - np.array([c0, r0])  # window grid coordinates [cells]
        cells = np.floor(g).astype(np.intp)
        flat = cells[:, 1] * win.shape[1] + cells[:, 0]
        hit_flat = flat[obstacle]  # duplicates are fine: update_log_odds updates each cell once
        if cfg.noise_min_points > 1 and hit_flat.size:
            hit_flat = hit_flat[_neighbourhood_counts(hit_flat, win.shape)[hit_flat] >= cfg.noise_min_points]
        floor_flat = flat[~obstacle]
        order = np.lexsort((horiz, column))  # by column, then distance: the last of a column is farthest
        last = np.r_[column[order][1:] != column[order][:-1], True]
        targets = np.unique(flat[order[last]])
        cam_g = (cam.xy - self._origin) / res - np.array([c0, r0])
        miss_rows, miss_cols = _trace(cam_g, targets, win.shape[1])
        # a ray passes the cells of the column's nearer hits; those stay hits (hit wins below)
        misses = (np.concatenate([miss_rows, floor_flat // win.shape[1]]),
                  np.concatenate([miss_cols, floor_flat % win.shape[1]]))
        hits = (hit_flat // win.shape[1], hit_flat % win.shape[1])
        update_log_odds(win, hits, misses, cfg)
        self.frames_integrated += 1

    def publish(self, stamp_s: float) -> OccupancyGrid:
        """The current map as ROS codes (-1 / 0 / 100), world-aligned; records ``stamp_s``."""
        self.stamp_s = float(stamp_s)
        codes = log_odds_to_codes(self._log_odds, self.config)
        codes.flags.writeable = False  # OccupancyGrid keeps read-only arrays without a copy
        return OccupancyGrid(codes, self.config.resolution_m, Pose2D(*self.origin_xy, 0.0))

    def _back_project(self, frame: DepthFrame) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """(N, 3) forward, left, up-relative-to-camera points of the strided valid pixels [m],
        and (N,) the image column of each."""
        k = frame.intrinsics
        if k not in self._rays:
            s = self.config.pixel_stride
            vv, uu = np.mgrid[0:k.height:s, 0:k.width:s]
            self._rays[k] = (-(uu.ravel() - k.cx) / k.fx, -(vv.ravel() - k.cy) / k.fy,
                             vv.ravel().astype(np.intp), uu.ravel().astype(np.intp))
        left_n, up_n, vi, ui = self._rays[k]
        z = frame.depth_m[vi, ui].astype(np.float64)
        valid = z > 0
        z, left_n, up_n, col = z[valid], left_n[valid], up_n[valid], ui[valid]
        pts = np.stack([z, left_n * z, up_n * z], axis=1)
        in_range = np.einsum("ij,ij->i", pts, pts) <= self.config.range_max_m ** 2
        return pts[in_range], col[in_range]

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
        self._origin = self._origin - grow_lo * res


def _trace(start: NDArray[np.float64], targets_flat: NDArray[np.intp],
           width: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Cells crossed by the segments from ``start`` (grid coords) to each target cell's centre,
    the target cell itself excluded; sampled at half-cell steps. Returns (rows, cols)."""
    if targets_flat.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    end = np.stack([targets_flat % width, targets_flat // width], axis=1) + 0.5  # (T, 2) [cells]
    delta = end - start
    n = np.maximum(np.ceil(np.hypot(delta[:, 0], delta[:, 1]) / 0.5).astype(np.intp), 1)
    ray = np.repeat(np.arange(n.size), n)
    k = np.arange(ray.size) - np.repeat(np.cumsum(n) - n, n)  # 0 .. n_i - 1 within each ray
    t = (k / n[ray])[:, None]
    p = np.floor(start + t * delta[ray]).astype(np.intp)
    rows, cols = p[:, 1], p[:, 0]
    not_target = rows * width + cols != targets_flat[ray]
    return rows[not_target], cols[not_target]
