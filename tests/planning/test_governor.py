"""The speed governor (stack/planning/governor.py): the car can always stop inside space the
planning map holds free."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stack.core import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, Path, Pose2D
from stack.core.config import GovernorConfig, StackConfig, with_overrides
from stack.planning.governor import free_distance, govern, look_ahead_m, stop_speed
from stack.planning.planner import PlannerConfig, PlanningProblem, plan
from stack.planning.velocity import time_along

CFG = GovernorConfig(mode="stop_in_free")
RES = 0.05


def corridor(free_to_x: float, length_m: float = 30.0) -> OccupancyGrid:
    """A 2 m wide straight corridor along y = 0, seen free up to x = ``free_to_x``, unknown beyond."""
    w, h = int(length_m / RES), int(4.0 / RES)
    data = np.full((h, w), OCCUPIED, dtype=np.int8)
    rows = slice(int(1.0 / RES), int(3.0 / RES))  # y in [-1, 1)
    data[rows, :] = UNKNOWN
    data[rows, : int((free_to_x + 1.0) / RES)] = FREE
    return OccupancyGrid(data, RES, Pose2D(-1.0, -2.0, 0.0))


def straight(v: float = 4.0, length_m: float = 25.0) -> Path:
    s = np.arange(0.0, length_m, 0.05)
    vv = np.full_like(s, v)
    return Path(np.stack([s, np.zeros_like(s)], axis=1), s, np.zeros_like(s), vv, time_along(s, vv))


def test_stop_speed_stops_within_the_distance_after_the_reaction_time() -> None:
    for d in (0.5, 1.0, 3.0, 7.0):
        v = float(stop_speed(d, CFG))
        travelled = v * CFG.reaction_s + v * v / (2 * CFG.decel_mps2)
        assert travelled == pytest.approx(d - CFG.margin_m)
    assert float(stop_speed(CFG.margin_m, CFG)) == 0.0 and float(stop_speed(0.0, CFG)) == 0.0
    assert np.all(np.diff(stop_speed(np.linspace(0, 10, 50), CFG)) >= 0)  # more room, more speed
    # the look-ahead reaches where the cap is v_max: beyond it nothing is capped
    assert float(stop_speed(look_ahead_m(4.0, CFG), CFG)) >= 4.0


def test_free_distance_is_to_the_first_point_near_space_not_seen_free() -> None:
    path = straight()
    d = free_distance(corridor(3.0), path, 0.0, 20.0, CFG)
    assert d == pytest.approx(3.0 - CFG.radius_m, abs=RES)  # a disc of radius_m touches unknown there
    assert free_distance(corridor(40.0), path, 0.0, 20.0, CFG) == math.inf  # seen free all along
    assert free_distance(corridor(3.0), path, 5.0, 20.0, CFG) == pytest.approx(CFG.start_m, abs=RES)  # past it
    # a wall seen across the corridor counts as well as unknown space
    grid = corridor(40.0)
    data = grid.data.copy()
    data[:, int((8.0 + 1.0) / RES)] = OCCUPIED
    d_wall = free_distance(OccupancyGrid(data, RES, grid.origin), path, 0.0, 20.0, CFG)
    assert d_wall == pytest.approx(8.0 - CFG.radius_m, abs=RES)


def test_govern_caps_v_so_the_car_can_stop_before_unknown_space() -> None:
    path = straight(4.0)
    g = govern(path, corridor(3.0), 0.0, 4.0, 0.5, CFG)
    assert g.free_m == pytest.approx(2.85, abs=RES)
    assert g.v_cap_mps == pytest.approx(float(stop_speed(g.free_m, CFG)))
    assert 2.5 < g.v_cap_mps < 3.5  # 3 m of seen corridor: no 4 m/s
    # from every point before the stop, braking at decel after the reaction time ends before it
    ahead = path.s <= g.free_m
    v = g.path.v[ahead]
    reach = path.s[ahead] + v * CFG.reaction_s + v ** 2 / (2 * CFG.decel_mps2)
    assert np.all((reach <= g.free_m - CFG.margin_m + 1e-6) | (v <= 0.5 + 1e-9))
    assert g.path.v.min() == pytest.approx(0.5)  # creeps at v_min, never below
    assert np.all(np.diff(g.path.t) > 0) and g.path.t[-1] > path.t[-1]  # re-timed: slower
    same = govern(path, corridor(40.0), 0.0, 4.0, 0.5, CFG)  # all seen free: nothing changes
    assert same.path is path and same.v_cap_mps == 4.0 and same.free_m == math.inf


def test_the_planner_applies_the_governor_only_when_on() -> None:
    grid = corridor(3.0)
    problem = PlanningProblem(grid, Pose2D(0.0, 0.0, 0.0), 2.0, np.array([20.0, 0.0]), 4.0, t_s=0.0)
    off = plan(problem, PlannerConfig.from_stack(StackConfig()), np.random.default_rng(0))
    on_cfg = PlannerConfig.from_stack(with_overrides(StackConfig(), {"governor": {"mode": "stop_in_free"}}))
    on = plan(problem, on_cfg, np.random.default_rng(0))
    assert off.ok and on.ok and off.free_m is None and off.v_cap_mps is None
    assert on.free_m is not None and 2.0 < on.free_m < 3.0 and on.v_cap_mps is not None
    assert on.v_cap_mps == pytest.approx(float(stop_speed(on.free_m, on_cfg.governor)))
    assert off.horizon.v_mps == pytest.approx(4.0)  # the paper's v(s): curvature alone
    assert on.horizon.v_mps < 1.0 and on.horizon.s_m < off.horizon.s_m  # the DT's goal: slow, before the unknown


def test_a_governor_braking_harder_than_the_dt_can_is_refused() -> None:
    from stack.core import ConfigError

    with pytest.raises(ConfigError, match="governor.decel_mps2"):
        with_overrides(StackConfig(), {"governor": {"decel_mps2": 4.0}})
    with pytest.raises(ConfigError, match="GovernorConfig.mode"):
        GovernorConfig(mode="fast")


def test_without_the_profile_only_the_speed_bound_at_the_car_is_capped() -> None:
    cfg = GovernorConfig(mode="stop_in_free", profile=False)
    path = straight(4.0)
    g = govern(path, corridor(3.0), 0.0, 4.0, 0.5, cfg)
    assert g.path is path  # v(s) and t(s) as the paper's
    assert g.v_cap_mps == pytest.approx(float(stop_speed(g.free_m, cfg))) and g.v_cap_mps < 4.0
