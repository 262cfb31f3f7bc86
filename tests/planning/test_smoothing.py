"""Pruning and G2CBS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stack.core import OCCUPIED, OccupancyGrid
from stack.core.config import ClearanceConfig, SmoothingConfig
from stack.planning.clearance import ClearanceChecker, build_clearance
from stack.planning.g2cbs import C4, bezier, bezier_curvature, corner_distance, corner_spirals, smooth
from stack.planning.prune import prune
from stack.planning.velocity import arc_length

CONFIG = SmoothingConfig()


def test_prune_shortcuts_and_keeps_clearance(l_checker: ClearanceChecker) -> None:
    raw = np.array([[1.5, 2.0], [2.5, 2.4], [3.5, 1.7], [5.0, 2.2], [7.0, 1.8], [9.5, 2.0],
                    [10.0, 4.0], [9.6, 6.0], [10.0, 8.5]])
    pruned = prune(raw, l_checker)
    assert np.array_equal(pruned[0], raw[0]) and np.array_equal(pruned[-1], raw[-1])
    assert 2 < len(pruned) < len(raw)
    assert arc_length(pruned)[-1] <= arc_length(raw)[-1]
    assert all(l_checker.segment_valid(a, b) for a, b in zip(pruned[:-1], pruned[1:], strict=True))


def _least(checker: ClearanceChecker, poly: np.ndarray) -> float:
    return min(checker.segment_clearance(a, b) for a, b in zip(poly[:-1], poly[1:], strict=True))


def _dense(corners: list[list[float]], step_m: float = 0.25) -> np.ndarray:
    out = [np.asarray(corners[0], dtype=float)]
    for p, q in zip(corners[:-1], corners[1:], strict=True):
        n = int(np.ceil(np.hypot(q[0] - p[0], q[1] - p[1]) / step_m))
        out.extend(np.asarray(p) + (np.asarray(q) - np.asarray(p)) * k / n for k in range(1, n + 1))
    return np.asarray(out)


def test_clearance_aware_prune_keeps_the_room_the_raw_path_had() -> None:
    data = np.zeros((100, 120), dtype=np.int8)  # 12 x 10 m room
    data[:2, :] = data[-2:, :] = OCCUPIED
    data[:, :2] = data[:, -2:] = OCCUPIED
    data[:50, 50:60] = OCCUPIED  # a wall from the bottom up to y = 5 m at x = 5..6 m
    checker = ClearanceChecker(build_clearance(OccupancyGrid(data, 0.1), ClearanceConfig()), 0.4)
    raw = _dense([[2.0, 2.0], [2.0, 7.0], [9.0, 7.0], [9.0, 2.0]])  # 2 m above the wall's end
    plain = prune(raw, checker)  # the paper's: shortcuts graze the wall's end at the 0.4 m radius
    aware = prune(raw, checker, 0.6)
    assert _least(checker, plain) < 0.5
    assert _least(checker, aware) >= 0.6 - 1e-6
    assert len(aware) < len(raw) and arc_length(aware)[-1] <= arc_length(raw)[-1]
    # where the raw path itself came closer than prefer_m, shortcuts keep what it had
    low = _dense([[2.0, 2.0], [2.0, 5.7], [9.0, 5.7], [9.0, 2.0]])
    assert _least(checker, prune(low, checker, 1.0)) >= _least(checker, low) - 1e-6 > 0.6


@pytest.mark.parametrize("turn_deg", [20.0, 60.0, 90.0, 135.0])
def test_corner_pair_is_g2_and_peaks_at_the_bound(turn_deg: float) -> None:
    phi = math.radians(turn_deg)
    w1, w2 = np.array([-30.0, 0.0]), np.array([0.0, 0.0])
    w3 = 30.0 * np.array([math.cos(phi), math.sin(phi)])
    d = corner_distance(phi / 2, CONFIG.max_curvature)
    b, e = corner_spirals(w1, w2, w3, d)
    one, zero = np.array([1.0]), np.array([0.0])
    pb, db1, db2 = bezier(b, one)
    pe, de1, de2 = bezier(e, zero)
    np.testing.assert_allclose(pb, pe, atol=1e-12)  # G0 at the joint
    assert math.isclose(math.atan2(db1[0, 1], db1[0, 0]), math.atan2(de1[0, 1], de1[0, 0]), abs_tol=1e-9)
    k_b, k_e = bezier_curvature(db1, db2)[0], bezier_curvature(de1, de2)[0]
    assert math.isclose(k_b, k_e, rel_tol=1e-9)  # G2 at the joint
    assert math.isclose(abs(k_b), CONFIG.max_curvature, rel_tol=1e-3)  # the paper's c4 formula
    _, d1, d2 = bezier(b, zero)
    assert abs(bezier_curvature(d1, d2)[0]) < 1e-12  # leaves the line with zero curvature
    assert math.atan2(d1[0, 1], d1[0, 0]) == pytest.approx(0.0, abs=1e-12)
    t = np.linspace(0.0, 1.0, 2001)
    k = np.abs(bezier_curvature(*bezier(b, t)[1:]))
    assert np.all(np.diff(k) >= -1e-5 * CONFIG.max_curvature)  # a spiral: monotone curvature
    assert k.max() <= CONFIG.max_curvature * (1 + 1e-4)
    assert math.isclose(C4 * math.sin(phi / 2) / (d * math.cos(phi / 2) ** 2), CONFIG.max_curvature)


def test_smoothed_polyline_is_continuous_and_within_the_curvature_bound() -> None:
    poly = np.array([[0.0, 0.0], [6.0, 0.0], [9.0, 5.0], [15.0, 5.0], [15.0, 12.0], [8.0, 14.0]])
    config = SmoothingConfig(sample_step_m=0.01)
    sm = smooth(poly, config)
    assert sm.curvature_bound_met and sm.clear and sm.sharp_corners == 0
    assert np.abs(sm.kappa).max() <= config.max_curvature * (1 + 1e-3)
    assert np.allclose(sm.xy[0], poly[0]) and np.allclose(sm.xy[-1], poly[-1])
    # Continuity, numerically, on 1 cm samples (every joint lies between two of them): position
    # moves at most one step, heading at most kappa_max x step, curvature at most 0.1 /m per
    # step (a spiral's steepest stretch, near its start, rises by 0.075 per cm here; a G2 break
    # at a joint would jump by up to kappa_max = 0.9 /m). The joints themselves are checked
    # analytically in test_corner_pair_is_g2_and_peaks_at_the_bound.
    step = np.hypot(*np.diff(sm.xy, axis=0).T)
    assert len(sm.joints_s) == 4 * 3 and step.max() <= 0.01 * 1.01  # arc-length table: < 1 %
    assert np.abs(np.diff(np.unwrap(sm.heading))).max() <= config.max_curvature * 0.01 * 1.01
    assert np.abs(np.diff(sm.kappa)).max() <= 0.1


def test_close_corners_share_the_leg_and_report_the_bound() -> None:
    poly = np.array([[0.0, 0.0], [5.0, 0.0], [5.5, 1.0], [10.0, 1.0]])  # 1.1 m leg, two turns
    sm = smooth(poly, CONFIG)
    assert sm.corner_d.sum() <= np.hypot(0.5, 1.0) + 1e-9
    assert not sm.curvature_bound_met
    assert np.abs(sm.kappa).max() > CONFIG.max_curvature


def test_smoothed_curve_keeps_clear_of_the_inner_corner(l_checker: ClearanceChecker) -> None:
    poly = np.array([[1.5, 2.0], [9.5, 2.5], [9.5, 8.5]])  # 0.78 m from the inner corner (9, 3)
    assert all(l_checker.segment_valid(a, b) for a, b in zip(poly[:-1], poly[1:], strict=True))
    unchecked = smooth(poly, CONFIG)
    assert not l_checker.valid_many(unchecked.xy).all()  # plain G2CBS cuts into the corner
    sm = smooth(poly, CONFIG, l_checker)
    assert sm.clear and l_checker.valid_many(sm.xy).all()
    assert sm.sharp_corners == 0 and sm.curvature_bound_met
    assert not np.allclose(sm.vertices[1], poly[1])  # the corner vertex was pushed out
