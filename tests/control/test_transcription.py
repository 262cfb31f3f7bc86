"""Direct transcription (Sec. IV-B-2): bounds, defects, final tolerance, clearance, failures."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from control_fields import centre_xy, disc_field, wall_field

from stack.control import DirectTranscription, SolveStatus, TranscriptionProblem
from stack.core import Path, State, Trajectory, wrap_angle
from stack.core.config import TranscriptionConfig, VehicleConfig
from stack.vehicle import bicycle

VEH = VehicleConfig()
CFG = TranscriptionConfig()
TOL = 1e-6


def ahead(theta: float, dist: float = 5.0, v: float = 2.0) -> tuple[State, State]:
    start = State(0.0, 0.0, v, theta, 0.0)
    goal = State(dist * math.cos(theta), dist * math.sin(theta), v, wrap_angle(theta), 0.0)
    return start, goal


def check_bounds(traj: Trajectory, v_max: float) -> None:
    s, u = traj.states, traj.inputs
    assert np.all(u[:, 0] >= VEH.accel_min - TOL) and np.all(u[:, 0] <= VEH.accel_max + TOL)
    assert np.all(u[:, 1] >= VEH.steer_rate_min - TOL) and np.all(u[:, 1] <= VEH.steer_rate_max + TOL)
    assert np.all(s[1:, 2] >= VEH.v_min - TOL) and np.all(s[:, 2] <= v_max + TOL)
    assert np.all(np.abs(s[:, 4]) <= VEH.delta_max + TOL)
    assert CFG.dt_min_s - TOL <= traj.dt <= CFG.dt_max_s + TOL


def check_defects(traj: Trajectory) -> None:
    for k in range(len(traj.inputs)):
        nxt = bicycle.rk4_step(traj.states[k], traj.inputs[k], traj.dt, VEH.wheelbase_m)
        np.testing.assert_allclose(traj.states[k + 1], nxt, atol=1e-6)


def check_final(traj: Trajectory, goal: State) -> None:
    err = traj.states[-1] - goal.as_array()
    err[3] = wrap_angle(err[3])
    assert np.all(np.abs(err) <= np.asarray(CFG.final_tolerance) + TOL)


@pytest.mark.parametrize("theta", [0.0, 0.7, math.pi - 0.02])
def test_empty_map_solution_meets_bounds_defects_and_final_tolerance(dt_solver, theta):
    start, goal = ahead(theta)
    res = dt_solver.solve(TranscriptionProblem(start, goal, disc_field(None), v_max=3.0, t0=1.5))
    assert res.status is SolveStatus.SUCCESS
    traj = res.trajectory
    assert traj.states.shape == (CFG.knots, 5) and traj.t0 == 1.5
    np.testing.assert_allclose(traj.states[0], start.as_array(), atol=1e-8)
    check_bounds(traj, 3.0)
    check_defects(traj)
    check_final(traj, goal)
    # J = sum u'R_c u + dt, reported at the answer
    cost = np.sum(np.asarray(CFG.input_weights) * traj.inputs**2) + traj.dt
    assert res.cost == pytest.approx(cost, rel=1e-6)


def test_goal_heading_across_the_wrap_is_reached(dt_solver):
    # Heading pi - 0.02 at the start; the goal heading is given as -pi + 0.03 (the same direction).
    start = State(0.0, 0.0, 2.0, math.pi - 0.02, 0.0)
    goal = State(-5.0, 0.0, 2.0, -math.pi + 0.03, 0.0)
    res = dt_solver.solve(TranscriptionProblem(start, goal, disc_field(None), v_max=3.0))
    assert res.ok
    check_final(res.trajectory, goal)
    # It drives straight back rather than turning a full circle.
    assert np.ptp(np.unwrap(res.trajectory.states[:, 3])) < 0.5


def test_obstacle_on_the_straight_line_keeps_clearance(dt_solver):
    field = disc_field((2.5, 0.1))
    start, goal = ahead(0.0)
    res = dt_solver.solve(TranscriptionProblem(start, goal, field, v_max=3.0))
    assert res.ok
    traj = res.trajectory
    check_bounds(traj, 3.0)
    check_defects(traj)
    check_final(traj, goal)
    # The constraint holds at the footprint's centre (ahead of the rear axle), where the car's
    # circumradius lies inside the obstacle radius.
    assert np.min(field.at(centre_xy(traj.states[1:]))) >= CFG.obstacle_radius_m
    # Between the knots (dense re-integration, 20 sub-steps per interval) it stays clear too,
    # within 2 cm of the radius: the constraint holds at knots and at interval half steps only.
    dense = []
    for k in range(len(traj.inputs)):
        for s in np.linspace(0.0, traj.dt, 21):
            dense.append(bicycle.rk4_step(traj.states[k], traj.inputs[k], s, VEH.wheelbase_m))
    assert np.min(field.at(centre_xy(np.array(dense)))) >= CFG.obstacle_radius_m - 0.02
    # and it did have to swerve: the straight line passes 0.2 m from the disc's edge.
    assert np.max(np.abs(traj.states[:, 1])) > 0.3


def test_warm_start_gives_the_same_answer_in_fewer_iterations(dt_solver):
    # The paper's bounds: with the lateral acceleration bound active at the optimum, Fatrop's warm
    # start (small barrier) from that optimum runs into the iteration limit. The loop starts every
    # solve cold from the path (initial_guess = "path"), so only the shifted-guess mode warm-starts.
    solver = DirectTranscription(TranscriptionConfig(solver=dt_solver.config.solver, lateral_accel_max=0.0))
    field = disc_field((2.5, 0.1))
    start, goal = ahead(0.0)
    problem = TranscriptionProblem(start, goal, field, v_max=3.0)
    cold = solver.solve(problem)
    warm = solver.solve(problem, warm_start=cold)
    assert cold.ok and warm.ok
    assert warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.trajectory.states, cold.trajectory.states, atol=1e-4)
    assert warm.trajectory.dt == pytest.approx(cold.trajectory.dt, abs=1e-5)


def test_receding_horizon_warm_starts_stay_feasible(dt_solver):
    field = disc_field((2.5, 0.1))
    start, goal = ahead(0.0, dist=4.0)
    prev = dt_solver.solve(TranscriptionProblem(start, goal, field, v_max=3.0))
    assert prev.ok
    for cycle in range(1, 6):
        t0 = 0.2 * cycle
        tr = prev.trajectory
        tau = t0 - tr.t0
        j = int(tau // tr.dt)
        x = bicycle.rk4_step(tr.states[j], tr.inputs[j], tau - j * tr.dt, VEH.wheelbase_m)
        problem = TranscriptionProblem(State.from_array(x), State(x[0] + 4.0, 0.0, 2.0, 0.0, 0.0),
                                       field, v_max=3.0, t0=t0)
        res = dt_solver.solve(problem, warm_start=prev)
        assert res.ok, res.message
        check_defects(res.trajectory)
        assert np.min(field.at(centre_xy(res.trajectory.states[1:]))) >= CFG.obstacle_radius_m
        prev = res


def assert_braking(res, start: State) -> None:
    traj = res.trajectory
    np.testing.assert_allclose(traj.states[0], start.as_array())
    v = traj.states[:, 2]
    assert np.all(np.diff(v) <= 1e-12)
    assert v[-1] == pytest.approx(min(start.v, VEH.v_min))
    assert np.all(traj.inputs[:, 0] >= VEH.accel_min - 1e-12)
    assert traj.inputs[0, 0] == pytest.approx(VEH.accel_min)
    assert math.isnan(res.cost)


def test_goal_inside_a_wall_fails_with_a_braking_fallback(dt_solver):
    start, goal = ahead(0.0, dist=4.0, v=3.0)
    res = dt_solver.solve(TranscriptionProblem(start, goal, wall_field(3.5, 4.5), v_max=3.0))
    assert not res.ok
    if dt_solver.config.solver == "ipopt":  # Fatrop gives only a numeric flag (SOLVER_ERROR)
        assert res.status in (SolveStatus.INFEASIBLE, SolveStatus.ITERATION_LIMIT)
    assert_braking(res, start)


def test_goal_out_of_reach_within_the_dt_bounds_fails_without_raising(dt_solver):
    # 9 intervals of at most 0.5 s at <= 1 m/s cover 4.5 m < 12 m.
    start, goal = ahead(0.0, dist=12.0, v=1.0)
    res = dt_solver.solve(TranscriptionProblem(start, goal, disc_field(None), v_max=1.0))
    assert not res.ok
    assert_braking(res, start)


def test_fallback_brakes_along_the_last_feasible_trajectory(dt_solver):
    start, goal = ahead(0.0, dist=5.0, v=2.0)
    field = disc_field((2.5, 0.1))
    good = dt_solver.solve(TranscriptionProblem(start, goal, field, v_max=3.0))
    assert good.ok
    # Next cycle the goal lies in a wall; the fallback follows the previous swerve.
    state = State.from_array(good.trajectory.states[1])
    bad = dt_solver.solve(TranscriptionProblem(state, State(3.0, 0.1, 2.0, 0.0, 0.0), field, v_max=3.0,
                                               t0=good.trajectory.dt), warm_start=good)
    assert not bad.ok
    assert_braking(bad, state)
    ref = good.trajectory.states[:, :2]
    for p in bad.trajectory.states[:, :2]:
        assert np.min(np.linalg.norm(ref - p, axis=1)) < 0.6  # on the old path, between its knots


def test_nan_field_returns_a_status_not_an_exception(dt_solver):
    field = disc_field(None)
    bad = type(field)(np.full_like(field.distance_m, np.nan), field.resolution, field.origin)
    start, goal = ahead(0.0)
    res = dt_solver.solve(TranscriptionProblem(start, goal, bad, v_max=3.0))
    assert not res.ok
    assert_braking(res, start)


def test_bad_input_raises():
    solver_cfg = TranscriptionConfig
    with pytest.raises(ValueError, match="solver"):
        solver_cfg(solver="snopt")


def test_a_start_beside_a_wall_keeps_its_clearance_first_and_gains_the_radius_later():
    """Stopped 0.17 m (footprint centre) from a wall, the first start_relax_knots knots only
    keep that clearance; without the relaxation no solve succeeds from there."""
    field = wall_field(1.0, 1.2)
    off = 0.5 * VEH.length_m - VEH.rear_overhang_m
    start = State(1.0 - 0.17, -off, 0.0, math.pi / 2, 0.0)
    goal = State(0.4, 3.0, 1.0, math.pi / 2, 0.0)
    strict = DirectTranscription(TranscriptionConfig(start_relax_knots=0))
    assert not strict.solve(TranscriptionProblem(start, goal, field, v_max=2.0)).ok
    relaxed = DirectTranscription(TranscriptionConfig())
    res = relaxed.solve(TranscriptionProblem(start, goal, field, v_max=2.0))
    assert res.ok
    clear = field.at(centre_xy(res.trajectory.states))
    k = TranscriptionConfig().start_relax_knots
    assert clear[1:k + 1].min() >= 0.17 - 0.01 - 1e-3
    assert clear[k + 1:].min() >= CFG.obstacle_radius_m - 1e-3


def test_a_goal_speed_out_of_reach_is_clamped_to_what_the_car_can_reach(dt_solver):
    """Creeping at 0.5 m/s 1.2 m before the goal, the path's v(s) still asks 2.95 m/s there; at
    most sqrt(v0^2 + 2 a_max d) = 2.5 m/s is reachable, and the solve arrives just below that
    instead of failing."""
    start, goal = State(0.0, 0.0, 0.5, 0.0, 0.0), State(1.2, 0.0, 2.95, 0.0, 0.0)
    res = dt_solver.solve(TranscriptionProblem(start, goal, disc_field(None), v_max=3.0))
    assert res.ok
    reach = math.sqrt(0.5**2 + 2 * VEH.accel_max * 1.2)
    assert reach - 2 * CFG.final_tolerance[2] - TOL <= res.trajectory.states[-1, 2] <= reach + TOL


def test_a_speed_dependent_clearance_holds_at_every_knot_where_the_fixed_radius_answer_breaks_it():
    field = disc_field((2.5, 0.6))  # beside the line: the paper's radius lets the car pass it at speed
    start, goal = ahead(0.0, v=3.0)
    per_speed = 0.05
    paper = DirectTranscription(CFG).solve(TranscriptionProblem(start, goal, field, v_max=3.0))
    speedy = DirectTranscription(TranscriptionConfig(clearance_per_speed_s=per_speed)).solve(
        TranscriptionProblem(start, goal, field, v_max=3.0))
    assert paper.ok and speedy.ok
    s = speedy.trajectory.states
    d = field.at(centre_xy(s[1:]))
    assert np.all(d - per_speed * s[1:, 2] >= CFG.obstacle_radius_m - 1e-3)
    p = paper.trajectory.states
    margin = field.at(centre_xy(p[1:])) - per_speed * p[1:, 2] - CFG.obstacle_radius_m
    assert margin.min() < 0  # the paper's answer would break the speed-dependent bound


def test_the_lateral_acceleration_bound_holds_at_every_knot_of_a_turn():
    # A quarter turn at speed: unbounded, the kinematic model turns on full lock at 3 m/s.
    start = State(0.0, 0.0, 3.0, 0.0, 0.0)
    goal = State(2.0, 2.0, 3.0, math.pi / 2, 0.0)
    field = disc_field((10.0, -10.0))  # nothing near
    bound = 5.0
    free = DirectTranscription(TranscriptionConfig(lateral_accel_max=0.0)).solve(
        TranscriptionProblem(start, goal, field, v_max=3.0))
    held = DirectTranscription(TranscriptionConfig(lateral_accel_max=bound)).solve(
        TranscriptionProblem(start, goal, field, v_max=3.0))
    assert free.ok and held.ok

    def lateral(traj: Trajectory) -> np.ndarray:
        s = traj.states[1:]
        return s[:, 2] ** 2 * np.tan(s[:, 4]) / VEH.wheelbase_m

    assert np.abs(lateral(held.trajectory)).max() <= bound + 1e-3
    assert np.abs(lateral(free.trajectory)).max() > bound  # the bound is what made the difference
    assert held.trajectory.duration_s > free.trajectory.duration_s


def _bump_path(height: float) -> Path:
    """A path from (0, 0) to (5, 0) that bulges ``height`` to the left, sampled every ~2.5 cm."""
    x = np.linspace(0.0, 5.0, 201)
    xy = np.stack([x, height * np.sin(math.pi * x / 5.0)], axis=1)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    kappa = height * (math.pi / 5.0) ** 2 * np.sin(math.pi * x / 5.0)  # small-slope curvature
    v = np.full_like(s, 2.0)
    return Path(xy, s, kappa, v, s / 2.0)


def test_a_path_weight_keeps_the_knots_on_the_path_that_the_paper_cost_cuts_across():
    path = _bump_path(0.4)  # in open space the paper's cost drives the chord, 0.4 m off it
    start, goal = State(0.0, 0.0, 2.0, 0.0, 0.0), State(5.0, 0.0, 2.0, 0.0, 0.0)
    problem = TranscriptionProblem(start, goal, disc_field(None), v_max=3.0, reference=path,
                                   reference_s=(0.0, float(path.s[-1])))

    def worst_offset(weight: float) -> float:
        res = DirectTranscription(TranscriptionConfig(path_weight=weight)).solve(problem)
        assert res.ok
        check_defects(res.trajectory)
        xy = res.trajectory.states[:, :2]
        return float(np.max(np.min(np.hypot(xy[:, None, 0] - path.xy[None, :, 0],
                                            xy[:, None, 1] - path.xy[None, :, 1]), axis=1)))

    paper, weighted = worst_offset(0.0), worst_offset(3.0)
    assert paper > 0.25  # the chord
    assert weighted < 0.5 * paper
    # none of the path mapped: no knot is held to it, and the answer is the paper's chord again
    problem = dataclasses.replace(problem, reference_seen_s=0.0)
    assert worst_offset(3.0) == pytest.approx(paper, abs=0.02)


def test_a_goal_reached_at_the_trials_end_may_arrive_at_any_heading_within_90_degrees():
    # 1.5 m straight ahead, the path's tangent there 1.2 rad to the left: no trajectory of this
    # car meets both the position box and that heading, and the trial needs only the position.
    start, goal = State(0.0, 0.0, 1.5, 0.0, 0.0), State(1.5, 0.0, 1.5, 1.2, 0.0)
    problem = TranscriptionProblem(start, goal, disc_field(None), v_max=3.0, at_goal=True)
    boxed = DirectTranscription(TranscriptionConfig(free_goal_arrival=False)).solve(problem)  # the paper's box
    assert not boxed.ok
    free = DirectTranscription(TranscriptionConfig(free_goal_arrival=True)).solve(problem)
    assert free.ok
    last = free.trajectory.states[-1]
    assert abs(last[0] - 1.5) <= CFG.final_tolerance[0] + TOL and abs(last[1]) <= CFG.final_tolerance[1] + TOL
    assert math.cos(last[3] - 1.2) >= -TOL
    # not at the goal, the same problem keeps the box
    mid = DirectTranscription(TranscriptionConfig(free_goal_arrival=True)).solve(
        TranscriptionProblem(start, goal, disc_field(None), v_max=3.0))
    assert not mid.ok


def test_a_free_arrival_problem_keeps_the_position_box_only_wherever_its_goal_lies(dt_solver):
    # the same unreachable tangent as above, away from the trial's goal: free_arrival (the retry of
    # retry_free_arrival) frees speed and heading there too, and nothing else
    start, goal = State(0.0, 0.0, 1.5, 0.0, 0.0), State(1.5, 0.0, 1.5, 1.2, 0.0)
    boxed = dt_solver.solve(TranscriptionProblem(start, goal, disc_field(None), v_max=3.0))
    assert not boxed.ok
    free = dt_solver.solve(TranscriptionProblem(start, goal, disc_field(None), v_max=3.0, free_arrival=True))
    assert free.ok
    last = free.trajectory.states[-1]
    assert abs(last[0] - 1.5) <= CFG.final_tolerance[0] + TOL and abs(last[1]) <= CFG.final_tolerance[1] + TOL
    assert math.cos(last[3] - 1.2) >= -TOL
    # a goal 0.6 m to the side of a car heading along x: the position box still binds
    side = dt_solver.solve(TranscriptionProblem(start, State(0.6, 0.6, 1.5, 0.0, 0.0), disc_field(None),
                                                v_max=3.0, free_arrival=True))
    assert not side.ok


def test_two_footprint_circles_keep_the_radius_at_the_front_of_the_car_where_the_paper_keeps_the_centre(dt_solver):
    # A wall from x = 5.6 m and a goal box x in [4.98, 5.18] for the rear axle: the paper's disc
    # holds up to 5.085 (centre 0.165 m ahead); the front circle (0.3025 m ahead) only up to 4.9475.
    from stack.control.transcription import circle_offsets

    field = wall_field(5.6, 6.0)
    start, goal = ahead(0.0, dist=5.08, v=1.0)
    paper = dt_solver.solve(TranscriptionProblem(start, goal, field, v_max=3.0))
    assert paper.ok
    two = DirectTranscription(dataclasses.replace(dt_solver.config, footprint_circles=2))
    assert not two.solve(TranscriptionProblem(start, goal, field, v_max=3.0)).ok
    short = State(4.8, 0.0, 1.0, 0.0, 0.0)  # the front circle can stop 0.35 m short of the wall
    res = two.solve(TranscriptionProblem(start, short, field, v_max=3.0))
    assert res.ok
    a = circle_offsets(VEH, 2)
    s = res.trajectory.states[1:]
    ends = np.concatenate([s[:, :2] + a[i] * np.stack([np.cos(s[:, 3]), np.sin(s[:, 3])], axis=1) for i in (0, 1)])
    assert field.at(ends).min() >= CFG.obstacle_radius_m - 1e-3
