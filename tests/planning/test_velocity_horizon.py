"""Curvature, v(s), t(s) (eq. 2-3) and the horizon point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stack.planning.horizon import horizon_point
from stack.planning.velocity import (
    arc_length,
    clearance_capped,
    curvature,
    parameterise,
    speed_profile,
    time_along,
)


@pytest.mark.parametrize("radius", [0.5, 2.0, 10.0])
def test_curvature_of_a_sampled_circle_is_one_over_r(radius: float) -> None:
    a = np.linspace(0.0, 1.5 * math.pi, 2000)
    ccw = radius * np.stack([np.cos(a), np.sin(a)], axis=1)
    np.testing.assert_allclose(curvature(ccw), 1.0 / radius, rtol=1e-4)
    np.testing.assert_allclose(curvature(ccw[::-1]), -1.0 / radius, rtol=1e-4)  # clockwise: negative


def test_speed_profile_formula_and_clamping() -> None:
    kappa = np.array([0.0, 0.4, -0.4, 1.0, 5.0, -5.0])
    v = speed_profile(kappa, 3.0, 0.5)
    np.testing.assert_allclose(v, [3.0, 3.0 - 0.4 * 1.25, 3.0 - 0.4 * 1.25, 1.75, 0.5, 0.5])
    with pytest.raises(ValueError):
        speed_profile(kappa, 0.5, 3.0)


def test_time_of_a_constant_speed_path_is_s_over_v() -> None:
    s = np.linspace(0.0, 12.0, 241)
    np.testing.assert_allclose(time_along(s, np.full_like(s, 3.0)), s / 3.0)
    xy = np.stack([s, np.zeros_like(s)], axis=1)
    path = parameterise(xy, arc_length(xy), np.zeros_like(s), 3.0, 0.5)
    np.testing.assert_allclose(path.t, s / 3.0)
    np.testing.assert_allclose(path.v, 3.0)


def _straight(length: float = 12.0, v: float = 3.0):
    s = np.linspace(0.0, length, int(length / 0.05) + 1)
    xy = np.stack([s, np.full_like(s, 1.0)], axis=1)
    return parameterise(xy, s, np.zeros_like(s), v, 0.5)


def test_horizon_point_is_two_seconds_ahead_of_the_closest_point() -> None:
    path = _straight()
    hp = horizon_point(path, np.array([2.0, 1.3]), 2.0)  # closest point: x = 2 m, t = 2/3 s
    assert not hp.at_goal
    assert hp.t_s == pytest.approx(2.0 / 3.0 + 2.0)
    np.testing.assert_allclose(hp.xy, [8.0, 1.0], atol=1e-9)
    assert hp.heading_rad == pytest.approx(0.0) and hp.v_mps == pytest.approx(3.0)
    assert hp.kappa == 0.0 and hp.steering_angle(0.33) == 0.0


def test_horizon_point_is_the_goal_when_the_goal_is_closer() -> None:
    path = _straight()
    hp = horizon_point(path, np.array([7.0, 1.0]), 2.0)  # 5 m left: 1.67 s < 2 s
    assert hp.at_goal
    np.testing.assert_allclose(hp.xy, path.xy[-1])
    assert hp.s_m == pytest.approx(12.0)


def test_horizon_steering_angle_follows_the_curvature() -> None:
    a = np.linspace(0.0, math.pi, 400)
    xy = 2.0 * np.stack([np.cos(a), np.sin(a)], axis=1)
    s = arc_length(xy)
    path = parameterise(xy, s, np.full_like(s, 0.5), 3.0, 0.5)
    hp = horizon_point(path, xy[0], 0.5)
    assert hp.v_mps == pytest.approx(3.0 - 0.5 * 1.25)
    assert hp.steering_angle(0.33) == pytest.approx(math.atan(0.33 * 0.5))
    assert hp.heading_rad == pytest.approx(float(np.interp(hp.t_s, path.t, a)) + math.pi / 2, abs=0.02)


def test_clearance_capped_slows_the_path_where_it_is_narrow_only() -> None:
    xy = np.column_stack([np.linspace(0.0, 4.0, 9), np.zeros(9)])
    s = xy[:, 0].copy()
    path = parameterise(xy, s, np.zeros(9), 4.0, 0.5)
    clear = np.array([1.0, 1.0, 1.0, 0.45, 0.40, 0.36, 1.0, 1.0, 1.0])
    capped = clearance_capped(path, clear, 0.35, 0.05, 0.5)
    np.testing.assert_allclose(capped.v[[0, 1, 2, 6, 7, 8]], 4.0)
    np.testing.assert_allclose(capped.v[[3, 4, 5]], [2.0, 1.0, 0.5])  # (d - r) / c, at least v_min
    assert capped.t[-1] > path.t[-1]
