"""Reverse recovery: the arc geometry, the footprint sweep that admits or refuses an arc."""

import math

import numpy as np
import pytest

from stack.control.recovery import ReverseRecovery, footprint_points, reverse_arc
from stack.core import FREE, OCCUPIED, DistanceField, OccupancyGrid, Pose2D, State
from stack.core.config import ClearanceConfig, RecoveryConfig, VehicleConfig
from stack.planning.clearance import build_clearance

VC = VehicleConfig()


def _field(data: np.ndarray) -> DistanceField:
    return build_clearance(OccupancyGrid(data, 0.05, Pose2D(-4.0, -4.0, 0.0)), ClearanceConfig())


def _hall() -> np.ndarray:
    data = np.full((160, 160), FREE, np.int8)  # 8 x 8 m from (-4, -4)
    data[:2, :] = data[-2:, :] = OCCUPIED
    data[:, :2] = data[:, -2:] = OCCUPIED
    return data


def test_reverse_arc_backs_along_the_heading_and_turns_the_way_the_wheels_say() -> None:
    start = State(1.0, 2.0, 0.0, 0.5, 0.0)
    straight = reverse_arc(start, 0.0, 0.8, VC.wheelbase_m)
    assert straight[-1, :2] == pytest.approx([1.0 - 0.8 * math.cos(0.5), 2.0 - 0.8 * math.sin(0.5)])
    assert np.hypot(*np.diff(straight[:, :2], axis=0).T).sum() == pytest.approx(0.8)
    left = reverse_arc(State(0.0, 0.0, 0.0, 0.0, 0.0), 0.3, 0.8, VC.wheelbase_m)
    # backing with the wheels turned left: heading turns clockwise, the rear swings left
    assert left[-1, 2] == pytest.approx(-0.8 * math.tan(0.3) / VC.wheelbase_m)
    assert left[-1, 0] < 0 and left[-1, 1] > 0
    assert np.hypot(*np.diff(left[:, :2], axis=0).T).sum() == pytest.approx(0.8, rel=1e-3)


def test_footprint_points_span_the_car() -> None:
    pts = footprint_points(VC, np.array([0.0]), np.array([0.0]), np.array([0.0]))[0]
    assert pts[:, 0].min() == pytest.approx(-VC.rear_overhang_m)
    assert pts[:, 0].max() == pytest.approx(VC.length_m - VC.rear_overhang_m)
    assert pts[:, 1].min() == pytest.approx(-VC.width_m / 2) and pts[:, 1].max() == pytest.approx(VC.width_m / 2)


def test_choose_picks_an_arc_that_stays_clear_and_refuses_when_boxed_in() -> None:
    rec = ReverseRecovery(RecoveryConfig(), VC)
    data = _hall()
    c = int((0.55 + 4.0) / 0.05)
    data[40:120, c:c + 4] = OCCUPIED  # a wall 0.11 m ahead of the front bumper
    field = _field(data)
    facing = State(0.0, 0.0, 0.0, 0.0, 0.0)
    delta = rec.choose(field, facing)
    assert delta is not None
    poses = reverse_arc(facing, delta, 0.8, VC.wheelbase_m)
    pts = footprint_points(VC, poses[:, 0], poses[:, 1], poses[:, 2])
    assert field.at(pts.reshape(-1, 2)).min() >= RecoveryConfig().margin_m - 1e-3
    boxed = data.copy()
    r = int((-0.4 + 4.0) / 0.05)
    boxed[40:120, r - 4:r] = OCCUPIED  # and a wall 0.09 m behind the rear bumper
    assert rec.choose(_field(boxed), facing) is None
    assert not rec.start(_field(boxed), facing, 0.0) and not rec.active


def test_command_turns_the_wheels_first_then_reverses_and_ends_after_the_distance() -> None:
    cfg = RecoveryConfig()
    rec = ReverseRecovery(cfg, VC)
    field = _field(_hall())
    state = State(0.0, 0.0, 0.0, 0.0, 0.0)
    assert rec.start(field, state, 0.0) and rec.active
    delta = rec.choose(field, state)
    first = rec.command(state, 0.0)
    if delta != 0.0:
        assert first is not None and first.speed_mps == 0.0 and first.steering_rad == delta
    moving = rec.command(State(0.0, 0.0, 0.0, 0.0, delta), 0.1)
    assert moving is not None and -cfg.speed_mps <= moving.speed_mps < 0.0
    back = reverse_arc(state, delta, cfg.distance_m, VC.wheelbase_m)
    for k, (x, y, th) in enumerate(back[1:], start=1):
        cmd = rec.command(State(x, y, -cfg.speed_mps, th, delta), 0.1 + 0.05 * k)
    assert cmd is None and not rec.active


def test_a_blocked_manoeuvre_ends_at_its_deadline() -> None:
    cfg = RecoveryConfig()
    rec = ReverseRecovery(cfg, VC)
    state = State(0.0, 0.0, 0.0, 0.0, 0.0)
    assert rec.start(_field(_hall()), state, 0.0)
    assert rec.command(state, 1.0) is not None  # not moving, still trying
    assert rec.command(state, 2.0 * cfg.distance_m / cfg.speed_mps + 1.5) is None
