"""Recovery manoeuvre: arc geometry, the footprint sweep that admits or refuses an arc, a K-turn."""

import math

import numpy as np
import pytest
from kinematic_follow import follow

from stack.control.recovery import Recovery, arc, footprint_points
from stack.core import FREE, OCCUPIED, DistanceField, OccupancyGrid, Pose2D, State, wrap_angle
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


def _drive(rec: Recovery, state: State, t: float) -> tuple[State, list[float]]:
    """The end state and the commanded speeds of the manoeuvre, followed with ideal kinematics."""
    states = follow(rec, state, t, VC.wheelbase_m)
    return states[-1], [s.v for s in states[1:]]


def test_arc_backs_along_the_heading_and_turns_the_way_the_wheels_say() -> None:
    start = State(1.0, 2.0, 0.0, 0.5, 0.0)
    straight = arc(start, 0.0, 0.8, VC.wheelbase_m)
    assert straight[-1, :2] == pytest.approx([1.0 - 0.8 * math.cos(0.5), 2.0 - 0.8 * math.sin(0.5)])
    left = arc(State(0.0, 0.0, 0.0, 0.0, 0.0), 0.3, 0.8, VC.wheelbase_m)
    # backing with the wheels turned left: heading turns clockwise, the rear swings left
    assert left[-1, 2] == pytest.approx(-0.8 * math.tan(0.3) / VC.wheelbase_m)
    assert left[-1, 0] < 0 and left[-1, 1] > 0
    assert np.hypot(*np.diff(left[:, :2], axis=0).T).sum() == pytest.approx(0.8, rel=1e-3)
    ahead = arc(State(0.0, 0.0, 0.0, 0.0, 0.0), 0.3, 0.8, VC.wheelbase_m, reverse=False)
    assert ahead[-1, 2] > 0 and ahead[-1, 0] > 0 and ahead[-1, 1] > 0


def test_footprint_points_span_the_car() -> None:
    pts = footprint_points(VC, np.array([0.0]), np.array([0.0]), np.array([0.0]))[0]
    assert pts[:, 0].min() == pytest.approx(-VC.rear_overhang_m)
    assert pts[:, 0].max() == pytest.approx(VC.length_m - VC.rear_overhang_m)
    assert pts[:, 1].min() == pytest.approx(-VC.width_m / 2) and pts[:, 1].max() == pytest.approx(VC.width_m / 2)


def test_choose_picks_an_arc_that_stays_clear_and_refuses_when_boxed_in() -> None:
    rec = Recovery(RecoveryConfig(), VC)
    data = _hall()
    c = int((0.55 + 4.0) / 0.05)
    data[40:120, c:c + 4] = OCCUPIED  # a wall 0.11 m ahead of the front bumper
    field = _field(data)
    facing = State(0.0, 0.0, 0.0, 0.0, 0.0)
    chosen = rec.choose(field, facing, reverse=True)
    assert chosen is not None and chosen.reverse and chosen.length_m == pytest.approx(0.8)
    poses = arc(facing, chosen.delta, chosen.length_m, VC.wheelbase_m)
    pts = footprint_points(VC, poses[:, 0], poses[:, 1], poses[:, 2])
    assert field.at(pts.reshape(-1, 2)).min() >= RecoveryConfig().margin_m - 1e-3
    boxed = data.copy()
    r = int((-0.15 + 4.0) / 0.05)
    boxed[40:120, r - 4:r] = OCCUPIED  # and a wall 0.04 m behind the rear bumper
    assert rec.choose(_field(boxed), facing, reverse=True) is None
    assert not rec.start(_field(boxed), facing, 0.0) and not rec.active


def test_one_reverse_arc_turns_the_wheels_first_and_ends_after_its_length() -> None:
    cfg = RecoveryConfig()
    rec = Recovery(cfg, VC)
    start = State(0.0, 0.0, 0.0, 0.0, 0.0)
    assert rec.start(_field(_hall()), start, 0.0, towards_xy=(3.0, 0.5)) and rec.active
    end, speeds = _drive(rec, start, 0.0)
    assert not rec.active
    assert min(speeds) == pytest.approx(-cfg.speed_mps) and max(speeds) <= 0.0  # backwards only
    assert math.hypot(end.x, end.y) == pytest.approx(cfg.distance_m, abs=0.05)


def test_k_turn_in_a_narrow_dead_end_faces_the_way_out() -> None:
    cfg = RecoveryConfig()
    data = _hall()
    data[:, :] = OCCUPIED
    data[62:98, 2:100] = FREE  # a 1.8 m wide corridor, x in [-3.9, 1.0], y in [-0.9, 0.9]
    field = _field(data)
    start = State(0.3, 0.0, 0.0, 0.0, 0.0)  # front bumper 0.26 m short of the end wall
    rec = Recovery(cfg, VC)
    assert rec.start(field, start, 0.0, towards_xy=(-3.0, 0.0))
    end, speeds = _drive(rec, start, 0.0)
    assert min(speeds) < 0.0 < max(speeds)  # both directions: a K-turn
    assert abs(wrap_angle(math.pi - end.theta)) <= cfg.heading_tolerance_rad + 1e-6
    assert field.at(footprint_points(VC, np.array([end.x]), np.array([end.y]),
                                     np.array([end.theta]))[0]).min() > 0.0


def test_a_blocked_move_ends_at_its_deadline() -> None:
    cfg = RecoveryConfig()
    rec = Recovery(cfg, VC)
    state = State(0.0, 0.0, 0.0, 0.0, 0.0)
    assert rec.start(_field(_hall()), state, 0.0)
    assert rec.command(state, 1.0) is not None  # not moving, still trying
    assert rec.command(state, 2.0 * cfg.distance_m / cfg.speed_mps + 1.5) is None
