"""The searched manoeuvre (Hybrid A* over arcs): a turn-around at a dead end that the car's
turning radius rules out forward, driven by Recovery to a pose on the path and aligned with it,
its swept footprint clear of the walls all the way; boxed in, it finds nothing."""

import math

import numpy as np
from kinematic_follow import follow

from stack.control.manoeuvre import plan_manoeuvre
from stack.control.recovery import Arc, Recovery, footprint_points
from stack.core import FREE, OCCUPIED, DistanceField, OccupancyGrid, Pose2D, State, wrap_angle
from stack.core.config import ClearanceConfig, RecoveryConfig, VehicleConfig
from stack.planning.clearance import build_clearance

VC = VehicleConfig()
RC = RecoveryConfig()


def _dead_end(width_m: float) -> DistanceField:
    """A corridor along x from 0 to 8 m, ``width_m`` wide, closed at x = 8 (0.05 m cells)."""
    data = np.full((int(width_m / 0.05) + 4, 170), OCCUPIED, np.int8)
    data[2:-2, :162] = FREE
    return build_clearance(OccupancyGrid(data, 0.05, Pose2D(-0.1, -0.1, 0.0)), ClearanceConfig())


def _drive(rec: Recovery, state: State, field: DistanceField) -> tuple[State, float]:
    """Follow the manoeuvre with ideal kinematics; the end state and the least footprint
    clearance on the way."""
    states = follow(rec, state, 0.0, VC.wheelbase_m, steps=20000)
    least = min(float(field.at(footprint_points(VC, np.array([s.x]), np.array([s.y]),
                                                np.array([s.theta])).reshape(-1, 2)).min())
                for s in states[1:])
    return states[-1], least


def test_turns_around_in_a_dead_end_and_ends_on_the_path() -> None:
    field = _dead_end(2.2)
    start = State(6.6, 1.0, 0.0, 0.0, 0.0)  # facing the closed end, 1.3 m before it
    path = np.stack([np.linspace(7.0, 1.0, 121), np.full(121, 1.0)], axis=1)  # back the way it came
    moves = plan_manoeuvre(field, start, path, RC, VC, goal_clearance_m=0.35)
    assert moves is not None
    assert any(m.reverse for m in moves) and any(not m.reverse for m in moves)  # a K-turn
    rec = Recovery(RC, VC)
    assert rec.start(field, start, 0.0, None, moves)
    end, least = _drive(rec, start, field)
    assert least >= min(RC.margin_m, 0.4) - 0.03  # open-loop arcs, ideal kinematics
    centre = np.array([end.x + VC.centre_offset_m * math.cos(end.theta),
                       end.y + VC.centre_offset_m * math.sin(end.theta)])
    assert abs(centre[1] - 1.0) <= RC.align_offset_m + 0.05
    assert abs(wrap_angle(end.theta - math.pi)) <= RC.align_heading_rad + 0.05


def test_boxed_in_finds_nothing() -> None:
    data = np.full((60, 60), OCCUPIED, np.int8)
    data[22:38, 18:42] = FREE  # 1.2 x 0.8 m box: the car fits, no move keeps the margin
    field = build_clearance(OccupancyGrid(data, 0.05, Pose2D(0.0, 0.0, 0.0)), ClearanceConfig())
    start = State(1.5 - VC.centre_offset_m, 1.5, 0.0, 0.0, 0.0)
    path = np.array([[1.5, 1.5], [-3.0, 1.5]])
    assert plan_manoeuvre(field, start, path, RC, VC, goal_clearance_m=0.35) is None


def test_an_arc_that_the_latest_map_closes_is_not_driven_on() -> None:
    open_field = _dead_end(2.2)
    start = State(4.0, 1.1, 0.0, 0.0, 0.0)
    rec = Recovery(RC, VC)
    rec.watch(open_field)
    assert rec.start(open_field, start, 0.0, None, [Arc(0.0, 1.0, True)])  # 1 m straight back
    assert rec.command(start, 0.0) is not None and rec.active
    data = np.full((48, 170), OCCUPIED, np.int8)
    data[2:-2, :162] = FREE
    data[:, 68:72] = OCCUPIED  # a wall seen 0.4 m behind the bumper, across the corridor
    rec.watch(build_clearance(OccupancyGrid(data, 0.05, Pose2D(-0.1, -0.1, 0.0)), ClearanceConfig()))
    assert rec.command(start, 0.02) is None and not rec.active and rec.aborted == 1
