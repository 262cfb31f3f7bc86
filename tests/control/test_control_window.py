"""The DT's clearance window: samples of the field, coverage, rotated fields, off-field cells."""

from __future__ import annotations

import numpy as np
from control_fields import disc_field

from stack.control import extract_window
from stack.core import DistanceField, Pose2D


def sample_points(win) -> np.ndarray:
    axis = np.arange(win.cells) * win.spacing_m
    gx, gy = np.meshgrid(win.origin_xy[0] + axis, win.origin_xy[1] + axis)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def test_window_samples_are_field_values_and_cover_the_points():
    field = disc_field((2.5, 0.1))
    pts = np.array([[0.0, 0.0], [6.0, 1.0]])
    win = extract_window(field, pts, cells=64, margin_m=1.0)
    assert win.values_m.shape == (64, 64)
    assert np.all(win.origin_xy <= pts.min(axis=0) - 1.0 + win.spacing_m)
    assert np.all(win.upper_xy >= pts.max(axis=0) + 1.0 - win.spacing_m)
    # 8 m span over 63 gaps of 0.05 m cells -> stride 3
    assert abs(win.spacing_m - 0.15) < 1e-12
    np.testing.assert_allclose(win.as_parameter(), field.at(sample_points(win)), atol=1e-6)


def test_rotated_field_is_resampled_and_off_field_cells_read_zero():
    base = disc_field((2.5, 0.1))
    rotated = DistanceField(base.distance_m, base.resolution, Pose2D(-8.0, -6.0, 1e-3))
    win = extract_window(rotated, np.array([[0.0, 0.0], [5.0, 0.0]]), cells=32, margin_m=1.0)
    np.testing.assert_allclose(win.as_parameter(), rotated.at(sample_points(win)))
    edge = extract_window(base, np.array([[-8.0, -6.0]]), cells=16, margin_m=0.5)
    assert edge.values_m[0, 0] == 0.0 and edge.values_m[-1, -1] > 0.0


def test_the_path_offset_is_signed_left_positive_clipped_and_straight_past_the_ends():
    from stack.control.window import path_offset_values

    win = extract_window(disc_field(None), np.array([[0.0, 0.0], [4.0, 0.0]]), cells=64, margin_m=1.0)
    path = np.stack([np.linspace(0.0, 4.0, 9), np.zeros(9)], axis=1)  # along +x on y = 0
    e = path_offset_values(path, win, cap_m=0.5)
    pts = sample_points(win)
    h = win.spacing_m
    beside = np.abs(pts[:, 1]) < 0.45
    # Beside the path and past both of its ends (the ends are extended along their tangents):
    # the signed lateral offset, left (+y) positive, to within h / 8 of the resampling.
    np.testing.assert_allclose(e[beside], pts[beside, 1], atol=h / 8 + 1e-9)
    assert np.all(e[pts[:, 1] > 0.55] == 0.5) and np.all(e[pts[:, 1] < -0.55] == -0.5)  # clipped
    assert path_offset_values(path[:1], win, cap_m=0.5).max() == 0.0  # no path: no pull anywhere


def _numpy_offsets(gx: np.ndarray, gy: np.ndarray, a: np.ndarray, ab: np.ndarray, cap: float) -> np.ndarray:
    """The offset as one numpy expression over all (sample, segment) pairs: the reference the
    compiled kernel must equal bit for bit, so that trials with the path term repeat exactly."""
    qx, qy = gx[:, None] - a[:, 0], gy[:, None] - a[:, 1]
    t = np.clip((qx * ab[:, 0] + qy * ab[:, 1]) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    ex, ey = qx - t * ab[:, 0], qy - t * ab[:, 1]
    nearest = np.argmin(ex * ex + ey * ey, axis=1)
    rows = np.arange(len(nearest))
    e = np.hypot(ex[rows, nearest], ey[rows, nearest])
    side = np.sign(ab[nearest, 0] * qy[rows, nearest] - ab[nearest, 1] * qx[rows, nearest])
    return np.clip(side * e, -cap, cap)


def test_the_compiled_offset_kernel_equals_the_numpy_expression_bit_for_bit():
    from stack.control.offset_kernel import signed_offsets

    rng = np.random.default_rng(3)
    for case in range(60):
        n = int(rng.integers(2, 120))
        heading = np.cumsum(rng.normal(0.0, 0.2, n))
        pts = np.cumsum(np.stack([np.cos(heading), np.sin(heading)], axis=1) * 0.15, axis=0)
        a, ab = pts[:-1], np.diff(pts, axis=0)  # resampled evenly: no segment has zero length
        gx, gy = rng.uniform(-6, 6, 500), rng.uniform(-6, 6, 500)
        want = _numpy_offsets(gx, gy, a, ab, 0.5)
        got = signed_offsets(gx, gy, np.ascontiguousarray(a), np.ascontiguousarray(ab), 0.5)
        assert np.array_equal(got, want), case
