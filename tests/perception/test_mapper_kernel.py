"""The compiled mapper (stack/perception/mapper_kernel.py) against the NumPy form it replaced:
the same log-odds, cell for cell, over real frames of simulated drives (with and without the
noise filter, every pixel and every second one, a map that grows)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.typing import NDArray

from stack.core import DepthFrame
from stack.core.config import MapperConfig, StackConfig
from stack.perception.depth_filter import filter_depth
from stack.perception.mapper import OccupancyMapper, log_odds_to_codes, update_log_odds
from stack.runtime.latency import LatencyRecorder
from stack.runtime.loop import Controls
from stack.runtime.simulated import SimPlatform
from stack.world.spec import load_world


def _neighbourhood_counts(flat: NDArray[np.intp], shape: tuple[int, int]) -> NDArray[np.intp]:
    h, w = shape
    counts = np.bincount(flat, minlength=h * w).reshape(h, w)
    padded = np.pad(counts, 1)
    near = sum(padded[1 + dr:1 + dr + h, 1 + dc:1 + dc + w] for dr in (-1, 0, 1) for dc in (-1, 0, 1))
    return np.asarray(near).ravel()


def _trace(start: NDArray[np.float64], targets_flat: NDArray[np.intp], width: int) -> tuple[NDArray, NDArray]:
    if targets_flat.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    end = np.stack([targets_flat % width, targets_flat // width], axis=1) + 0.5
    delta = end - start
    n = np.maximum(np.ceil(np.hypot(delta[:, 0], delta[:, 1]) / 0.5).astype(np.intp), 1)
    ray = np.repeat(np.arange(n.size), n)
    k = np.arange(ray.size) - np.repeat(np.cumsum(n) - n, n)
    t = (k / n[ray])[:, None]
    p = np.floor(start + t * delta[ray]).astype(np.intp)
    rows, cols = p[:, 1], p[:, 0]
    not_target = rows * width + cols != targets_flat[ray]
    return rows[not_target], cols[not_target]


class NumpyMapper(OccupancyMapper):
    """The mapper's integrate step as NumPy array operations (the form before the kernel)."""

    def integrate(self, frame: DepthFrame) -> None:
        cfg = self.config
        res = cfg.resolution_m
        cam = frame.pose_world
        k = frame.intrinsics
        s = cfg.pixel_stride
        vv, uu = np.mgrid[0:k.height:s, 0:k.width:s]
        left_n, up_n = -(uu.ravel() - k.cx) / k.fx, -(vv.ravel() - k.cy) / k.fy
        vi, ui = vv.ravel().astype(np.intp), uu.ravel().astype(np.intp)
        z = frame.depth_m[vi, ui].astype(np.float64)
        valid = z > 0
        z, left_n, up_n, col = z[valid], left_n[valid], up_n[valid], ui[valid]
        pts = np.stack([z, left_n * z, up_n * z], axis=1)
        in_range = np.einsum("ij,ij->i", pts, pts) <= cfg.range_max_m ** 2
        pts_cam, column = pts[in_range], col[in_range]
        if pts_cam.shape[0] == 0:
            return
        up = pts_cam[:, 2] + frame.height_m
        obstacle = (up >= cfg.obstacle_min_height_m) & (up <= cfg.obstacle_max_height_m)
        floor = up < cfg.obstacle_min_height_m
        fwd_left = pts_cam[:, :2]
        horiz = np.hypot(fwd_left[:, 0], fwd_left[:, 1])
        push = np.where(obstacle, 0.5 * res / np.maximum(horiz, 1e-9), 0.0)
        xy = cam.transform(fwd_left * (1.0 + push)[:, None])
        keep = obstacle | floor
        xy, obstacle, column, horiz = xy[keep], obstacle[keep], column[keep], horiz[keep]
        if xy.shape[0] == 0:
            return
        r0, r1, c0, c1 = self._frame_window(xy, cam.xy)
        win = self._log_odds[r0:r1, c0:c1]
        g = (xy - self._origin) / res - np.array([c0, r0])
        cells = np.floor(g).astype(np.intp)
        flat = cells[:, 1] * win.shape[1] + cells[:, 0]
        hit_flat = flat[obstacle]
        if cfg.noise_min_points > 1 and hit_flat.size:
            hit_flat = hit_flat[_neighbourhood_counts(hit_flat, win.shape)[hit_flat] >= cfg.noise_min_points]
        floor_flat = flat[~obstacle]
        order = np.lexsort((horiz, column))
        last = np.r_[column[order][1:] != column[order][:-1], True]
        targets = np.unique(flat[order[last]])
        cam_g = (cam.xy - self._origin) / res - np.array([c0, r0])
        miss_rows, miss_cols = _trace(cam_g, targets, win.shape[1])
        misses = (np.concatenate([miss_rows, floor_flat // win.shape[1]]),
                  np.concatenate([miss_cols, floor_flat % win.shape[1]]))
        hits = (hit_flat // win.shape[1], hit_flat % win.shape[1])
        update_log_odds(win, hits, misses, cfg)
        self.frames_integrated += 1


def _frames(world: str, n: int) -> tuple[list[DepthFrame], tuple[float, float, float, float]]:
    """n filtered frames along a turning, moving drive in ``world`` and the mapper's first bounds
    (small, so that the map grows)."""
    cfg = StackConfig()
    platform = SimPlatform(load_world(world), cfg, 0, LatencyRecorder("budget"), Controls())
    vehicle = platform.vehicle
    p = vehicle.pose()
    frames = []
    for k in range(n):
        pose = replace(p, x=p.x + 0.15 * k * np.cos(p.yaw), y=p.y + 0.15 * k * np.sin(p.yaw), yaw=p.yaw + 0.25 * k)
        frame = platform.camera.render(pose, 0.0, platform.rng)
        frames.append(filter_depth(frame, cfg.depth_filter))
    return frames, (p.x - 1.0, p.y - 1.0, p.x + 1.0, p.y + 1.0)


@pytest.mark.parametrize("world", ["s_bend:10011", "office:10004", "building_31"])
@pytest.mark.parametrize("config", [MapperConfig(), MapperConfig(noise_min_points=0),
                                    MapperConfig(pixel_stride=2)],
                         ids=["default", "no_noise_filter", "stride_2"])
def test_the_compiled_mapper_gives_the_numpy_forms_map_cell_for_cell(world: str, config: MapperConfig) -> None:
    frames, bounds = _frames(world, 24)
    compiled, reference = OccupancyMapper(config, bounds_xy=bounds), NumpyMapper(config, bounds_xy=bounds)
    for frame in frames:
        compiled.integrate(frame)
        reference.integrate(frame)
        assert compiled.origin_xy == reference.origin_xy
        np.testing.assert_array_equal(compiled.log_odds, reference.log_odds)
        # the codes kept window by window are the whole grid's thresholds
        np.testing.assert_array_equal(compiled.publish(0.0).data, log_odds_to_codes(reference.log_odds, config))
    assert compiled.frames_integrated == reference.frames_integrated > 0
    assert np.count_nonzero(compiled.log_odds > config.occupied_threshold) > 50  # walls were seen
