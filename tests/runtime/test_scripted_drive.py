"""A scripted drive through a hand-built corridor: the observed map agrees with the ground truth
where it claims to know, and knows nothing beyond the sensor's 3 m range."""

import math

import numpy as np
import pytest

from stack.core import FREE, UNKNOWN, ConfigError, OccupancyGrid
from stack.core.config import DepthCameraConfig, MapperConfig
from stack.runtime.tools.scripted_drive import DriveResult, drive_route, pose_along, route_length
from stack.sim.depth_camera import camera_pose

RES = 0.05
SPEED = 2.0
ROUTE = np.array([[1.5, 2.0], [12.0, 2.0], [12.0, 10.5]])
#: Known cells may lie this far past the 3 m range: a hit is binned half a cell behind the
#: surface and a cell centre is up to half a diagonal from the point that marked it.
RANGE_TOLERANCE_M = 2 * RES


def l_corridor() -> OccupancyGrid:
    """16 x 12 m: a 2 m corridor along y = 2 turning left at x = 12, and a side room with a 1 m
    door (depth edges for the ghost pixels)."""
    data = np.full((240, 320), 100, dtype=np.int8)

    def free(x0: float, y0: float, x1: float, y1: float) -> None:
        data[round(y0 / RES):round(y1 / RES), round(x0 / RES):round(x1 / RES)] = 0

    free(1.0, 1.0, 13.0, 3.0)
    free(11.0, 1.0, 13.0, 11.0)
    free(5.0, 3.2, 8.0, 6.0)  # the side room, behind a 0.2 m wall
    free(6.0, 3.0, 7.0, 3.2)  # its door
    return OccupancyGrid(data, RES)


@pytest.fixture(scope="module")
def drive() -> DriveResult:
    return drive_route(l_corridor(), ROUTE, speed_mps=SPEED, rng=np.random.default_rng(0))


def known_agreement(observed: OccupancyGrid, truth: OccupancyGrid) -> float:
    rows, cols = np.nonzero(observed.data != UNKNOWN)
    truth_codes = truth.values_at(observed.cell_to_world(rows, cols), outside=UNKNOWN)
    return float(np.mean(truth_codes == observed.data[rows, cols]))


def test_known_cells_agree_with_the_ground_truth(drive: DriveResult) -> None:
    agreement = known_agreement(drive.observed, l_corridor())
    assert np.count_nonzero(drive.observed.data != UNKNOWN) > 4000
    assert agreement >= 0.95, f"known-cell agreement {agreement:.4f}"


def test_nothing_known_beyond_the_sensor_range(drive: DriveResult) -> None:
    cams = np.array([camera_pose(p, DepthCameraConfig()).xy for p in drive.poses])
    rows, cols = np.nonzero(drive.observed.data != UNKNOWN)
    xy = drive.observed.cell_to_world(rows, cols)
    nearest = np.min(np.hypot(xy[:, None, 0] - cams[None, :, 0], xy[:, None, 1] - cams[None, :, 1]), axis=1)
    assert nearest.max() <= MapperConfig().range_max_m + RANGE_TOLERANCE_M


def test_first_publication_does_not_see_the_far_end() -> None:
    # The corridor's end wall is 10.5 m ahead at the start; the first map must stop at 3 m.
    res = drive_route(l_corridor(), ROUTE[:2], speed_mps=SPEED, rng=np.random.default_rng(1),
                      keep_snapshots=True)
    first = res.snapshots[0]
    assert first.stamp_s == pytest.approx(1 / MapperConfig().rate_hz, abs=1 / 15)  # the first publication
    rows, cols = np.nonzero(first.grid.data != UNKNOWN)
    xs = first.grid.cell_to_world(rows, cols)[:, 0]
    assert xs.max() <= first.pose_world.x + 0.2 + 3.0 + RANGE_TOLERANCE_M
    assert res.snapshots[-1].grid is res.observed


def test_the_corridor_along_the_route_is_mapped_free(drive: DriveResult) -> None:
    truth = l_corridor()
    rows, cols = np.nonzero(truth.data == FREE)
    xy = truth.cell_to_world(rows, cols)
    along = (np.abs(xy[:, 1] - 2.0) < 0.5) & (xy[:, 0] > 2.5) & (xy[:, 0] < 11.5)
    observed = drive.observed.values_at(xy[along], outside=UNKNOWN)
    assert np.mean(observed == FREE) > 0.95


def test_poses_follow_the_route_at_the_camera_rate(drive: DriveResult) -> None:
    rate = DepthCameraConfig().rate_hz
    length = route_length(ROUTE)
    assert len(drive.poses) == math.floor(length / SPEED * rate) + 1
    np.testing.assert_allclose(np.diff(drive.stamps_s), 1 / rate)
    first, last = drive.poses[0], drive.poses[-1]
    assert (first.x, first.y, first.yaw) == pytest.approx((1.5, 2.0, 0.0))
    assert math.hypot(last.x - 12.0, last.y - 10.5) <= SPEED / rate + 1e-9
    steps = [math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(drive.poses, drive.poses[1:], strict=False)]
    straight = [s for s, p in zip(steps, drive.poses, strict=False) if abs(p.x - 12.0) > 0.5]
    np.testing.assert_allclose(straight, SPEED / rate, rtol=1e-6)


def test_heading_turns_smoothly_at_the_corner() -> None:
    poses = [pose_along(ROUTE, s) for s in np.arange(9.5, 11.5, 0.05)]
    yaws = np.unwrap([p.yaw for p in poses])
    assert yaws[0] == pytest.approx(0.0) and yaws[-1] == pytest.approx(math.pi / 2)
    assert np.all(np.diff(yaws) >= 0) and np.max(np.diff(yaws)) < 0.2


def test_bad_routes_are_rejected() -> None:
    with pytest.raises(ConfigError, match="route"):
        drive_route(l_corridor(), np.array([[1.0, 2.0]]), rng=np.random.default_rng(0))
    with pytest.raises(ConfigError, match="speed"):
        drive_route(l_corridor(), ROUTE, speed_mps=0.0, rng=np.random.default_rng(0))
