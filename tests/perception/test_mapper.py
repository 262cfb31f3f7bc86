"""The occupancy mapper: log-odds rules, back-projection and ray tracing, range limit, growth."""

import math

import numpy as np
import pytest

from stack.core import FREE, OCCUPIED, UNKNOWN, CameraIntrinsics, ConfigError, DepthFrame, Pose2D
from stack.core.config import MapperConfig
from stack.perception.mapper import OccupancyMapper, log_odds_to_codes, update_log_odds

CFG = MapperConfig()
H, W = 90, 160
K = CameraIntrinsics(W, H, 84.2, 81.2, 79.5, 44.5)
CAM_H = 0.15


def cells(*rc: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([r for r, _ in rc], dtype=np.intp), np.array([c for _, c in rc], dtype=np.intp)


NONE = cells()


def test_one_hit_is_occupied_one_miss_is_free_both_is_a_hit() -> None:
    lo = np.zeros((3, 3), dtype=np.float32)
    update_log_odds(lo, cells((0, 0), (1, 1)), cells((1, 1), (2, 2)), CFG)
    assert lo[0, 0] == pytest.approx(0.85) and lo[1, 1] == pytest.approx(0.85)
    assert lo[2, 2] == pytest.approx(-0.4)
    codes = log_odds_to_codes(lo, CFG)
    assert codes[0, 0] == OCCUPIED and codes[2, 2] == FREE and codes[0, 1] == UNKNOWN


def test_duplicates_in_one_frame_count_once() -> None:
    lo = np.zeros((2, 2), dtype=np.float32)
    update_log_odds(lo, cells((0, 0), (0, 0), (0, 0)), cells((1, 1), (1, 1)), CFG)
    assert lo[0, 0] == pytest.approx(0.85) and lo[1, 1] == pytest.approx(-0.4)


def test_clamping_and_the_misses_needed_to_clear_a_wall() -> None:
    lo = np.zeros((1, 1), dtype=np.float32)
    for _ in range(20):
        update_log_odds(lo, cells((0, 0)), NONE, CFG)
    assert lo[0, 0] == pytest.approx(CFG.log_odds_max)
    # From the 3.5 clamp: 9 misses leave -0.1 (unknown), the 10th makes it free (-0.5 < -0.3).
    for _ in range(9):
        update_log_odds(lo, NONE, cells((0, 0)), CFG)
    assert lo[0, 0] == pytest.approx(-0.1, abs=1e-5)
    assert log_odds_to_codes(lo, CFG)[0, 0] == UNKNOWN
    update_log_odds(lo, NONE, cells((0, 0)), CFG)
    assert log_odds_to_codes(lo, CFG)[0, 0] == FREE
    for _ in range(20):
        update_log_odds(lo, NONE, cells((0, 0)), CFG)
    assert lo[0, 0] == pytest.approx(CFG.log_odds_min)


def wall_frame(z_wall: float, cam: Pose2D, max_height: float = 1.0) -> DepthFrame:
    """A level camera facing a fronto-parallel wall ``z_wall`` ahead (wall up to ``max_height``),
    with the floor in front of it."""
    y = (np.arange(H) - K.cy) / K.fy
    with np.errstate(divide="ignore"):
        floor = np.where(y > 0, CAM_H / y, np.inf)[:, None]
    height_at_wall = CAM_H - y * z_wall
    z = np.where((height_at_wall <= max_height)[:, None], np.minimum(z_wall, floor), floor)
    z = np.repeat(np.where(np.isfinite(z) & (z <= 3.0), z, 0.0), W, axis=1)
    return DepthFrame(z.astype(np.float32), K, cam, CAM_H, 0.0)


def value_at(grid, x: float, y: float) -> int:
    return int(grid.values_at(np.array([[x, y]]), outside=UNKNOWN)[0])


def test_wall_ahead_free_before_unknown_behind() -> None:
    mapper = OccupancyMapper(bounds_xy=(-1.0, -3.0, 5.0, 3.0))
    cam = Pose2D(0.0, 0.0, 0.0)
    mapper.integrate(wall_frame(2.0, cam))
    grid = mapper.publish(1.5)
    assert mapper.stamp_s == 1.5 and grid.data.shape == (120, 120)
    assert value_at(grid, 2.02, 0.0) == OCCUPIED  # the wall's cell (face at x = 2.0)
    for x in (0.2, 1.0, 1.9):
        assert value_at(grid, x, 0.0) == FREE
    assert value_at(grid, 2.3, 0.0) == UNKNOWN
    assert value_at(grid, -0.5, 0.0) == UNKNOWN  # behind the camera
    # The wall spans the FOV: its visible width at 2 m is 2 * 2 tan(43.5 deg) = 3.8 m.
    assert value_at(grid, 2.02, 1.7) == OCCUPIED and value_at(grid, 2.02, -1.7) == OCCUPIED
    assert value_at(grid, 2.02, 2.2) == UNKNOWN


def test_rotated_camera_maps_along_its_heading() -> None:
    mapper = OccupancyMapper(bounds_xy=(-3.0, -1.0, 3.0, 5.0))
    mapper.integrate(wall_frame(1.5, Pose2D(0.5, 0.0, math.pi / 2)))
    grid = mapper.publish(0.0)
    assert value_at(grid, 0.5, 1.52) == OCCUPIED
    assert value_at(grid, 0.5, 0.8) == FREE
    assert value_at(grid, 1.3, 0.0) == UNKNOWN  # to the camera's right, outside the FOV


def test_points_above_the_obstacle_band_are_ignored() -> None:
    mapper = OccupancyMapper(bounds_xy=(-1.0, -3.0, 5.0, 3.0))
    frame = wall_frame(2.0, Pose2D(0.0, 0.0, 0.0))
    keep_high = frame.depth_m.copy()
    y = (np.arange(H) - K.cy) / K.fy
    low_rows = CAM_H - y * 2.0 < CFG.obstacle_max_height_m + 0.05
    keep_high[low_rows] = 0.0  # only wall pixels above 0.85 m remain
    mapper.integrate(DepthFrame(keep_high, K, frame.pose_world, CAM_H, 0.0))
    assert np.all(mapper.publish(0.0).data == UNKNOWN)


def test_no_return_marks_nothing() -> None:
    mapper = OccupancyMapper()
    mapper.integrate(DepthFrame(np.zeros((H, W), dtype=np.float32), K, Pose2D(0.0, 0.0, 0.0), CAM_H, 0.0))
    assert np.all(mapper.publish(0.0).data == UNKNOWN)


def test_nothing_is_known_beyond_range_max() -> None:
    # A wall at z = 2.9 m: at the FOV edges its points are ~4 m away and must be dropped.
    mapper = OccupancyMapper(bounds_xy=(-1.0, -4.0, 5.0, 4.0))
    cam = Pose2D(0.0, 0.0, 0.0)
    mapper.integrate(wall_frame(2.9, cam))
    grid = mapper.publish(0.0)
    rows, cols = np.nonzero(grid.data != UNKNOWN)
    dist = np.hypot(*(grid.cell_to_world(rows, cols) - cam.xy).T)
    assert dist.max() <= CFG.range_max_m + 2 * CFG.resolution_m
    assert value_at(grid, 2.92, 0.0) == OCCUPIED


def test_map_grows_on_the_same_lattice_and_keeps_what_it_knew() -> None:
    mapper = OccupancyMapper(bounds_xy=(-1.0, -1.0, 1.0, 1.0))
    mapper.integrate(wall_frame(0.6, Pose2D(0.0, 0.0, 0.0)))
    before = mapper.publish(0.0)
    assert value_at(before, 0.62, 0.0) == OCCUPIED
    mapper.integrate(wall_frame(2.0, Pose2D(0.0, 0.0, math.pi)))  # looks at x = -2, off the map
    after = mapper.publish(1.0)
    assert after.origin.x <= -2.05 and after.height > before.height
    offset = (np.array([after.origin.x, after.origin.y]) - (-1.0)) / CFG.resolution_m
    np.testing.assert_allclose(offset, np.round(offset), atol=1e-9)
    assert value_at(after, 0.62, 0.0) == OCCUPIED
    assert value_at(after, -2.02, 0.0) == OCCUPIED
    assert value_at(after, 0.3, 0.0) == FREE


def test_bad_bounds_are_rejected() -> None:
    with pytest.raises(ConfigError, match="bounds_xy"):
        OccupancyMapper(bounds_xy=(1.0, 0.0, 0.0, 1.0))


def test_the_noise_filter_drops_a_lone_ghost_point_and_keeps_the_wall() -> None:
    frame = wall_frame(2.5, Pose2D(0.0, 0.0, 0.0))
    z = frame.depth_m.copy()
    v = int(np.argmin(np.abs((np.arange(H) - K.cy) / K.fy * 1.2 - (CAM_H - 0.3))))  # a row 0.3 m up at 1.2 m
    z[v, W // 2] = 1.2  # one mixed pixel at 1.2 m, in the obstacle band, in front of the wall
    ghost = DepthFrame(z, K, frame.pose_world, CAM_H, 0.0)
    plain = OccupancyMapper(MapperConfig(noise_min_points=0), bounds_xy=(-1.0, -3.0, 5.0, 3.0))
    plain.integrate(ghost)
    assert value_at(plain.publish(0.0), 1.22, -0.01) == OCCUPIED  # without the filter: a phantom obstacle
    filtered = OccupancyMapper(bounds_xy=(-1.0, -3.0, 5.0, 3.0))  # the default: 6 points
    filtered.integrate(ghost)
    grid = filtered.publish(0.0)
    assert value_at(grid, 1.22, -0.01) != OCCUPIED
    assert value_at(grid, 2.52, 0.0) == OCCUPIED and value_at(grid, 2.52, 1.5) == OCCUPIED  # the wall stays
