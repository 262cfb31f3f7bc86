"""The compiled depth renderer (stack/sim/depth_kernel.py) against the NumPy form it replaced:
the same frames to the bit, the random draws included, from random poses in generated and real
worlds (poses inside walls, off the map and along grid lines included)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from stack.core import Pose2D
from stack.core.config import DepthCameraConfig
from stack.sim import depth_camera
from stack.sim.depth_camera import DepthCamera
from stack.world.spec import load_world


class NumpyCamera(DepthCamera):
    """The march and the column fill as NumPy array operations (the forms before the kernels)."""

    def wall_range(self, cam: Pose2D) -> NDArray[np.float64]:
        grid = self.truth
        walls_flat = self._walls.ravel()
        g = grid.world_to_grid(cam.xy[None, :])[0]
        theta = cam.yaw - grid.origin.yaw + self._bearing
        dx, dy = np.cos(theta), np.sin(theta)
        t32 = self._t32[None, :]
        cols = (np.float32(g[0] + 1.0) + dx.astype(np.float32)[:, None] * t32).astype(np.int32)
        rows = (np.float32(g[1] + 1.0) + dy.astype(np.float32)[:, None] * t32).astype(np.int32)
        np.clip(cols, 0, grid.width + 1, out=cols)
        np.clip(rows, 0, grid.height + 1, out=rows)
        rows *= grid.width + 2
        rows += cols
        hit = walls_flat[rows]
        first = np.argmax(hit, axis=1)
        has = hit[np.arange(hit.shape[0]), first]
        out = np.full(hit.shape[0], np.inf)
        if not has.any():
            return out
        idx = np.flatnonzero(has)
        k = first[idx]
        t_prev = np.where(k > 0, self._t[np.maximum(k - 1, 0)], 0.0)
        t_enter = self._refine(g, dx[idx], dy[idx], t_prev, self._t[k])
        out[idx] = t_enter * grid.resolution
        return out

    def _refine(self, g: NDArray[np.float64], dx: NDArray[np.float64], dy: NDArray[np.float64],
                t_prev: NDArray[np.float64], t_hit: NDArray[np.float64]) -> NDArray[np.float64]:
        cands = []
        for o, d in ((g[0], dx), (g[1], dy)):
            p = o + d * t_prev
            with np.errstate(divide="ignore", invalid="ignore"):
                t_b = np.where(d > 0, (np.floor(p) + 1.0 - o) / d,
                               np.where(d < 0, (np.floor(p) - o) / d, np.inf))
            cands.append(np.where((t_b > t_prev) & (t_b <= t_hit), t_b, np.inf))
        first_c, second_c = np.minimum(*cands), np.maximum(*cands)
        out = np.where(np.isfinite(second_c) & ~self._wall_at(g, dx, dy, first_c), second_c, first_c)
        return np.where(np.isfinite(out), out, t_prev)

    def _wall_at(self, g: NDArray[np.float64], dx: NDArray[np.float64], dy: NDArray[np.float64],
                 t: NDArray[np.float64]) -> NDArray[np.bool_]:
        tt = np.where(np.isfinite(t), t, 0.0) + 1e-7
        h, w = self.truth.height, self.truth.width
        cols = np.clip(np.floor(g[0] + dx * tt).astype(np.intp) + 1, 0, w + 1)
        rows = np.clip(np.floor(g[1] + dy * tt).astype(np.intp) + 1, 0, h + 1)
        return self._walls[rows, cols] & np.isfinite(t)

    def ideal_depth(self, cam: Pose2D) -> NDArray[np.float64]:
        z_wall = (self.wall_range(cam) * self._cos_bearing)[None, :]
        z_floor = self._z_floor_rows[:, None]
        wall_top_ok = self.config.height_m - self._y_down[:, None] * z_wall <= self.config.wall_height_m
        sees_wall = (z_wall < z_floor) & wall_top_ok
        return np.where(sees_wall, z_wall, np.broadcast_to(z_floor, sees_wall.shape))


def _numpy_edges(z: NDArray[np.float64], jump_ratio: float) -> tuple[NDArray[np.intp], NDArray[np.intp],
                                                                     NDArray[np.float64], NDArray[np.float64]]:
    """``depth_kernel.depth_edges`` as NumPy array operations (the form before the kernel)."""
    a, b = z[:, :-1], z[:, 1:]
    near, far = np.minimum(a, b), np.maximum(a, b)
    with np.errstate(invalid="ignore"):
        edge = np.isfinite(far) & (far - near > jump_ratio * near)
    rows, cols = np.nonzero(edge)
    return rows, cols, near[rows, cols], far[rows, cols]


def _numpy_noisy(z: NDArray[np.float64], normals: NDArray[np.float64], std_at_1m: float, range_m: float,
                 min_range_m: float) -> NDArray[np.float32]:
    """``depth_kernel.noisy_depth`` as NumPy array operations (the form before the kernel)."""
    finite = np.isfinite(z)
    z = z + normals * (std_at_1m * np.where(finite, z, 0.0) ** 2)
    valid = finite & (z <= range_m) & (z >= min_range_m)
    return np.where(valid, z, 0.0).astype(np.float32)


def _poses(camera: DepthCamera, n: int, rng: np.random.Generator) -> list[Pose2D]:
    """Random poses over the world's extent and a little beyond; some exactly on cell lines and
    axis-aligned (rays with zero direction components)."""
    grid = camera.truth
    lo = grid.cell_to_world(np.array([0]), np.array([0]))[0] - 1.0
    hi = grid.cell_to_world(np.array([grid.height - 1]), np.array([grid.width - 1]))[0] + 1.0
    poses = []
    for i in range(n):
        x, y = rng.uniform(np.minimum(lo, hi), np.maximum(lo, hi))
        yaw = rng.uniform(-np.pi, np.pi)
        if i % 5 == 0:  # on a cell line, along an axis
            x = float(np.round(x / grid.resolution) * grid.resolution)
            yaw = float(rng.integers(-2, 2) * np.pi / 2)
        poses.append(Pose2D(float(x), float(y), float(yaw)))
    return poses


@pytest.mark.parametrize("world", ["s_bend:10011", "office:10004", "building_31", "depot", "stata_basement"])
@pytest.mark.parametrize("config", [DepthCameraConfig(), DepthCameraConfig(noise_std_at_1m=0.0),
                                    DepthCameraConfig(ghost_prob=1.0, noise_std_at_1m=0.05)],
                         ids=["default", "no_noise", "every_ghost"])
def test_the_compiled_renderer_gives_the_numpy_forms_frames_to_the_bit(world: str, config: DepthCameraConfig,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    truth = load_world(world).grid
    compiled, reference = DepthCamera(truth, config), NumpyCamera(truth, config)
    rng = np.random.default_rng(7)
    seen_walls = 0
    for pose in _poses(compiled, 60, rng):
        cam = compiled.pose_of(pose)
        r_c, r_n = compiled.wall_range(cam), reference.wall_range(cam)
        np.testing.assert_array_equal(r_c, r_n)
        seen_walls += int(np.isfinite(r_c).sum())
        np.testing.assert_array_equal(compiled.ideal_depth(cam), reference.ideal_depth(cam))
        a = compiled.render(pose, 1.5, np.random.default_rng(3))
        with monkeypatch.context() as m:  # the same render, its compiled steps in their NumPy forms
            m.setattr(depth_camera, "depth_edges", _numpy_edges)
            m.setattr(depth_camera, "noisy_depth", _numpy_noisy)
            b = reference.render(pose, 1.5, np.random.default_rng(3))
        np.testing.assert_array_equal(a.depth_m, b.depth_m)
        assert a.depth_m.dtype == b.depth_m.dtype == np.float32
    assert seen_walls > 60 * 160 // 4  # most rays met a wall: the comparison saw hits, not only misses
