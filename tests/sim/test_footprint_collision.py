"""Footprint collision and clearance against a known grid."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from stack.core import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, Pose2D
from stack.core.config import VehicleConfig
from stack.sim.collision import CollisionChecker, Footprint

RES = 0.05
FP = Footprint.from_config(VehicleConfig())  # 0.55 x 0.30, rear overhang 0.11


def _walled_grid() -> OccupancyGrid:
    """10 m x 5 m free, with a wall filling x >= 6.0 m (columns 120..)."""
    data = np.full((100, 200), FREE, dtype=np.int8)
    data[:, 120:] = OCCUPIED
    return OccupancyGrid(data, RES, Pose2D(0.0, 0.0, 0.0))


CHECK = CollisionChecker(_walled_grid(), FP)


def test_footprint_touching_wall_collides_and_clear_one_does_not() -> None:
    front = FP.length_m - FP.rear_overhang_m  # 0.44 m ahead of the rear axle
    touching = Pose2D(6.0 - front + 0.02, 2.5, 0.0)  # front bumper 2 cm into the wall
    clear = Pose2D(6.0 - front - 0.02, 2.5, 0.0)  # 2 cm short of it
    assert CHECK.collides(touching)
    assert not CHECK.collides(clear)
    assert CHECK.clearance_m(touching) == 0.0


def test_clearance_to_a_wall_along_grid_lines() -> None:
    front = FP.length_m - FP.rear_overhang_m
    for gap in (0.03, 0.1, 0.37, 1.0, 2.0):
        pose = Pose2D(6.0 - front - gap, 2.5, 0.0)
        assert CHECK.clearance_m(pose) == pytest.approx(gap, abs=1e-6)
    # side-on: the car's left side 0.5 m below the top edge of the grid (off-grid = obstacle)
    pose = Pose2D(3.0, 5.0 - 0.5 - FP.width_m / 2, 0.0)
    assert CHECK.clearance_m(pose) == pytest.approx(0.5, abs=1e-6)


def test_clearance_of_a_rotated_footprint_to_a_corner() -> None:
    # a single occupied cell [5.0, 5.05] x [2.5, 2.55]; the car heading diagonally at its
    # corner (5.0, 2.5), 0.707 m ahead of the rear axle: about 0.27 m from the front bumper
    data = np.full((100, 200), FREE, dtype=np.int8)
    data[50, 100] = OCCUPIED
    check = CollisionChecker(OccupancyGrid(data, RES), FP)
    yaw = math.radians(45.0)
    pose = Pose2D(4.5, 2.0, yaw)
    corners = FP.corners(pose)
    cell = np.array([[5.0, 2.5], [5.05, 2.5], [5.0, 2.55], [5.05, 2.55]])
    # exact distance from the rectangle to the square: both convex, the nearest features are
    # a corner of one and an edge or corner of the other; sample the outline densely
    edge_pts = np.concatenate([np.linspace(corners[i], corners[(i + 1) % 4], 2000) for i in range(4)])
    sq_pts = np.concatenate([np.linspace(cell[i], cell[j], 200)
                             for i, j in ((0, 1), (1, 3), (3, 2), (2, 0))])
    exact = np.min(np.linalg.norm(edge_pts[:, None] - sq_pts[None], axis=2))
    assert check.clearance_m(pose) == pytest.approx(exact, abs=0.25 * RES)


def test_off_grid_is_collision() -> None:
    assert CHECK.collides(Pose2D(-0.05, 2.5, 0.0))  # rear bumper off the grid's left edge
    assert CHECK.collides(Pose2D(50.0, 50.0, 1.0))
    assert CHECK.clearance_m(Pose2D(-3.0, 2.5, 0.0)) == 0.0


def test_small_obstacle_under_the_middle_of_the_car_collides() -> None:
    data = np.full((100, 200), FREE, dtype=np.int8)
    data[50, 64] = OCCUPIED  # cell [3.2, 3.25] x [2.5, 2.55]
    check = CollisionChecker(OccupancyGrid(data, RES), FP)
    assert check.collides(Pose2D(3.0, 2.52, 0.0))  # the cell sits under the car's middle
    assert not check.collides(Pose2D(3.0, 2.52 + 0.30, 0.0))  # beside it


def test_unknown_cells_count_only_when_asked() -> None:
    data = np.full((100, 200), FREE, dtype=np.int8)
    data[:, 120:] = UNKNOWN
    grid = OccupancyGrid(data, RES)
    pose = Pose2D(6.0, 2.5, 0.0)
    assert not CollisionChecker(grid, FP).collides(pose)
    assert CollisionChecker(grid, FP, unknown_is_obstacle=True).collides(pose)


def test_rotated_grid_origin() -> None:
    # a grid rotated by 90 deg about (10, 0): its +x axis is the world +y axis
    data = np.full((40, 200), FREE, dtype=np.int8)
    data[:, 120:] = OCCUPIED  # grid x >= 6 m -> world y >= 6 m
    check = CollisionChecker(OccupancyGrid(data, RES, Pose2D(10.0, 0.0, math.pi / 2)), FP)
    front = FP.length_m - FP.rear_overhang_m
    pose = Pose2D(9.0, 6.0 - front - 0.3, math.pi / 2)  # driving up towards the wall
    assert check.clearance_m(pose) == pytest.approx(0.3, abs=1e-6)
    assert check.collides(Pose2D(9.0, 6.0 - front + 0.05, math.pi / 2))


def test_corners_counter_clockwise_from_rear_right() -> None:
    c = FP.corners(Pose2D(1.0, 2.0, 0.0))
    np.testing.assert_allclose(c, [[0.89, 1.85], [1.44, 1.85], [1.44, 2.15], [0.89, 2.15]])


_CLUTTER = np.where(np.random.default_rng(5).random((60, 80)) < 0.02, OCCUPIED, FREE).astype(np.int8)
CLUTTER = CollisionChecker(OccupancyGrid(_CLUTTER, RES), FP)


@settings(max_examples=300, deadline=None)
@given(st.floats(-0.5, 4.5), st.floats(-0.5, 3.5), st.floats(-math.pi, math.pi))
def test_fast_path_agrees_with_the_full_lattice(x: float, y: float, yaw: float) -> None:
    pose = Pose2D(x, y, yaw)
    pts = pose.transform(FP.lattice(0.5 * RES))
    grid = OccupancyGrid(_CLUTTER, RES)
    # a lattice point exactly on a cell edge (e.g. x = 2.0, y = 1.5, yaw = 0) belongs to either
    # cell up to rounding, and the two paths round differently: the property is for the others
    g = grid.world_to_grid(pts)
    assume(bool((np.abs(g - np.round(g)) > 1e-6).all()))
    full = bool((grid.values_at(pts, outside=OCCUPIED) == OCCUPIED).any())
    assert CLUTTER.collides(pose) == full
    if CLUTTER.clearance_m(pose) > 0.5 * RES:
        assert not full


def _numpy_collides_and_clearance(check: CollisionChecker, pose: Pose2D) -> tuple[bool, float]:
    """The lattice test and the outline clearance as NumPy array operations (the form before the
    kernels of stack/sim/footprint_kernel.py), the fast path included."""
    def grid_coords(body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        wx = (pose.x - f.ox) + c * body[:, 0] - s * body[:, 1]
        wy = (pose.y - f.oy) + s * body[:, 0] + c * body[:, 1]
        return ((f.gc * wx + f.gs * wy) * f.inv_res + 1.0, (-f.gs * wx + f.gc * wy) * f.inv_res + 1.0)

    off = check.footprint.centre_offset_m
    f = check.kernel
    hmax, wmax = f.dist_m.shape[0] - 1, f.dist_m.shape[1] - 1
    hit = False
    if check.distance_at(pose.x + off * math.cos(pose.yaw), pose.y + off * math.sin(pose.yaw)) <= f.fast_radius_m:
        gx, gy = grid_coords(f.lattice)
        cols = np.clip(np.floor(gx).astype(np.intp), 0, wmax)
        rows = np.clip(np.floor(gy).astype(np.intp), 0, hmax)
        hit = bool((f.dist_m[rows, cols] == 0.0).any())
    if hit:
        return True, 0.0
    gx, gy = grid_coords(f.outline)
    gx -= 0.5
    gy -= 0.5
    x0 = np.clip(np.floor(gx).astype(np.intp), 0, wmax - 1)
    y0 = np.clip(np.floor(gy).astype(np.intp), 0, hmax - 1)
    fx = np.clip(gx - x0, 0.0, 1.0)
    fy = np.clip(gy - y0, 0.0, 1.0)
    d = f.dist_m
    top = d[y0, x0] * (1.0 - fx) + d[y0, x0 + 1] * fx
    bottom = d[y0 + 1, x0] * (1.0 - fx) + d[y0 + 1, x0 + 1] * fx
    return False, max(0.0, float((top * (1.0 - fy) + bottom * fy).min()) - check._half_cell)


@pytest.mark.parametrize("world", ["office:10004", "building_31", "stata_basement"])
def test_the_compiled_footprint_checks_give_the_numpy_forms_values_to_the_bit(world: str) -> None:
    from stack.world.spec import load_world

    grid = load_world(world).grid
    check = CollisionChecker(grid, FP)
    rng = np.random.default_rng(11)
    lo = grid.cell_to_world(np.array([0]), np.array([0]))[0]
    hi = grid.cell_to_world(np.array([grid.height - 1]), np.array([grid.width - 1]))[0]
    hits = near = 0
    for _ in range(3000):
        x, y = rng.uniform(np.minimum(lo, hi) - 0.5, np.maximum(lo, hi) + 0.5)
        pose = Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        collides, clearance = _numpy_collides_and_clearance(check, pose)
        assert check.collides(pose) == collides
        assert check.clearance_m(pose) == clearance
        hits += collides
        near += 0.0 < clearance < 0.3
    assert hits > 100 and near > 100  # both branches were compared, not only open space
