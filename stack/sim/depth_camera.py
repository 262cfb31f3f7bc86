"""A RealSense D435-like depth camera rendered from a 2-D ground-truth grid (paper Sec. III-B, IV-A).

The world is the ground-truth ``OccupancyGrid`` with every occupied cell extruded from the floor
to ``wall_height_m``; the floor is the plane z = 0 and there is no ceiling. The camera sits at
``height_m`` above the floor, ``forward_offset_m`` ahead of the car pose along its heading, and
looks level along the heading. Pixels follow the pinhole model with OpenCV's convention (pixel
centres at integer coordinates, u right, v down)::

    fx = (W / 2) / tan(hfov / 2)      fy = (H / 2) / tan(vfov / 2)
    cx = (W - 1) / 2                  cy = (H - 1) / 2

Rendering is column-wise. Every image column u is one vertical plane through the camera at
bearing alpha_u = atan(-(u - cx) / fx) (left positive). A horizontal ray is marched through the
grid at half-cell steps; between the last free and the first wall sample the entry into the
wall cell is found exactly (one DDA step), so a wall face at horizontal range r gives the
z-depth z_wall = r cos(alpha_u). The column is then
filled analytically: with y_v = (v - cy) / fy (down positive) the floor is met at
z_floor = h / y_v (rows below the horizon), and the wall is seen in row v when z_wall < z_floor
and the ray's height there, h - y_v z_wall, is below the wall's top. Rows that pass over the
walls see nothing (no return).

Sensor effects, in the order the D435's stereo pipeline produces them:

* mixed ("ghost", "flying") pixels: where two horizontally adjacent pixels straddle a depth
  discontinuity (|z_a - z_b| > ghost_jump_ratio x the nearer depth), with probability
  ``ghost_prob`` one of the two takes a value uniformly between foreground and background —
  the artefact the paper's gradient filter removes;
* depth noise: Gaussian with std = noise_std_at_1m x z^2 (the D435's RMS error grows with the
  square of the distance, since stereo disparity is inversely proportional to depth);
* range limits: z > range_m (the paper's 3 m) or z < min_range_m reads 0 (no return).

The default 160 x 90 resolution is the D435's 848 x 480 / 1280 x 720 depth stream decimated
(as the realsense decimation filter does) to what the 3 Hz mapper can use.
Reference: Intel RealSense D400 Series datasheet (depth FOV 87 x 58 deg, RMS error ~ z^2).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from stack.core import CameraIntrinsics, ConfigError, DepthFrame, OccupancyGrid, Pose2D
from stack.core.config import DepthCameraConfig
from stack.sim.depth_kernel import depth_edges, fill_columns, noisy_depth
from stack.sim.depth_kernel import wall_range as kernel_wall_range

#: Ground-truth codes at or above this value are walls.
_WALL_CODE = 50
#: Rays are marched this far beyond the range limit, so that edges against a background just
#: beyond the range still produce mixed pixels (which may land inside the range).
_MARCH_OVERSCAN = 1.5


def intrinsics_for(config: DepthCameraConfig) -> CameraIntrinsics:
    """Pinhole intrinsics of the simulated camera for ``config``'s resolution and FOV [px]."""
    w, h = config.width_px, config.height_px
    fx = (w / 2.0) / math.tan(math.radians(config.hfov_deg) / 2.0)
    fy = (h / 2.0) / math.tan(math.radians(config.vfov_deg) / 2.0)
    return CameraIntrinsics(width=w, height=h, fx=fx, fy=fy, cx=(w - 1) / 2.0, cy=(h - 1) / 2.0)


def camera_pose(car_pose: Pose2D, config: DepthCameraConfig) -> Pose2D:
    """World pose of the camera: ``forward_offset_m`` ahead of the car pose, same heading."""
    c, s = math.cos(car_pose.yaw), math.sin(car_pose.yaw)
    d = config.forward_offset_m
    return Pose2D(car_pose.x + d * c, car_pose.y + d * s, car_pose.yaw)


class DepthCamera:
    """Renders ``DepthFrame`` values of one ground-truth world; build once per world.

    Args:
        truth: the ground-truth grid; cells >= 50 are walls, everything else (including
            unknown and off-grid space) is open.
        config: camera parameters.
    """

    def __init__(self, truth: OccupancyGrid, config: DepthCameraConfig | None = None) -> None:
        config = config or DepthCameraConfig()
        if config.height_m >= config.wall_height_m:
            raise ConfigError(
                f"DepthCameraConfig.height_m ({config.height_m}) must be below wall_height_m "
                f"({config.wall_height_m}): the renderer assumes rays cannot look over walls downwards"
            )
        self.config = config
        self.truth = truth
        self.intrinsics = intrinsics_for(config)
        # Padded by one False cell on every side: clipped indices of rays leaving the grid read it.
        self._walls = np.pad(truth.data >= _WALL_CODE, 1, constant_values=False)
        k = self.intrinsics
        u = np.arange(k.width, dtype=np.float64)
        v = np.arange(k.height, dtype=np.float64)
        self._bearing = np.arctan(-(u - k.cx) / k.fx)  # (W,) column bearing, left positive [rad]
        self._cos_bearing = np.cos(self._bearing)  # (W,)
        self._y_down = (v - k.cy) / k.fy  # (H,) normalised image y, down positive
        with np.errstate(divide="ignore"):
            z_floor = np.where(self._y_down > 0, config.height_m / self._y_down, np.inf)
        self._z_floor_rows = z_floor  # (H,) z-depth where each row meets the floor [m]
        step = 0.5  # [cells]
        reach_m = _MARCH_OVERSCAN * config.range_m / float(self._cos_bearing.min())
        n = int(math.ceil(reach_m / truth.resolution / step))
        self._t = (np.arange(n, dtype=np.float64) + 0.5) * step  # (K,) sample distances [cells]
        self._t32 = self._t.astype(np.float32)  # the march's positions are float32, truncated to cells

    def pose_of(self, car_pose: Pose2D) -> Pose2D:
        """The camera's world pose for a car pose."""
        return camera_pose(car_pose, self.config)

    def wall_range(self, cam: Pose2D) -> NDArray[np.float64]:
        """(W,) horizontal range from ``cam`` to the first wall along each column's bearing [m];
        inf where there is none within the marched reach (the march: stack/sim/depth_kernel.py)."""
        grid = self.truth
        g = grid.world_to_grid(cam.xy[None, :])[0]  # camera in grid coordinates [cells]
        theta = cam.yaw - grid.origin.yaw + self._bearing  # (W,) in the grid frame
        # NumPy's cos and sin, not the kernel's: they need not round alike
        return kernel_wall_range(self._walls, float(g[0]), float(g[1]), np.cos(theta), np.sin(theta), self._t,
                                 self._t32, grid.resolution)

    def ideal_depth(self, cam: Pose2D) -> NDArray[np.float64]:
        """(H, W) noise-free z-depth from camera pose ``cam``, no range limit; inf = no surface."""
        z_wall = self.wall_range(cam) * self._cos_bearing  # (W,)
        return fill_columns(z_wall, self._y_down, self._z_floor_rows, self.config.height_m,
                            self.config.wall_height_m)

    def render(self, car_pose: Pose2D, stamp_s: float, rng: np.random.Generator) -> DepthFrame:
        """One depth frame from the car at ``car_pose`` (ghosts, noise, range limits applied)."""
        cfg = self.config
        cam = self.pose_of(car_pose)
        z = self.ideal_depth(cam)
        if cfg.ghost_prob > 0:
            z = _add_ghosts(z, cfg.ghost_prob, cfg.ghost_jump_ratio, rng)
        normals = rng.standard_normal(z.shape) if cfg.noise_std_at_1m > 0 else np.zeros(z.shape)
        depth = noisy_depth(z, normals, cfg.noise_std_at_1m, cfg.range_m, cfg.min_range_m)
        return DepthFrame(depth_m=depth, intrinsics=self.intrinsics, pose_world=cam,
                          height_m=cfg.height_m, stamp_s=float(stamp_s))


def _add_ghosts(z: NDArray[np.float64], prob: float, jump_ratio: float,
                rng: np.random.Generator) -> NDArray[np.float64]:
    """Mixed pixels at horizontal depth discontinuities of the (H, W) ideal depth ``z``.

    A pair of horizontal neighbours (a, b), both with a surface, is an edge when
    |a - b| > jump_ratio x min(a, b). With probability ``prob`` one of the two (chosen at
    random) takes min + w (max - min), w ~ U(0, 1). Only columns can be discontinuous in this
    world (the floor meets every wall), so vertical neighbours never are.
    """
    rows, cols, near, far = depth_edges(z, jump_ratio)
    if rows.size == 0:
        return z
    keep = rng.random(rows.size) < prob
    rows, cols = rows[keep], cols[keep]
    right = rng.random(rows.size) < 0.5
    w = rng.random(rows.size)
    out = z.copy()
    lo, hi = near[keep], far[keep]
    out[rows, cols + right.astype(np.intp)] = lo + w * (hi - lo)
    return out
