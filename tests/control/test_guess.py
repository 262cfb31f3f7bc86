"""DT initial guesses (control/guess.py): along the smoothed path, and the policy that picks one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from control_fields import centre_xy, disc_field

from stack.control import DirectTranscription, TranscriptionProblem
from stack.control.guess import along_path, straight
from stack.core import Path, State
from stack.core.config import TranscriptionConfig, VehicleConfig
from stack.planning.velocity import curvature, speed_profile, time_along

VEH = VehicleConfig()
CFG = TranscriptionConfig()


def polyline(points: list[tuple[float, float]], v: float = 3.0, step: float = 0.05) -> Path:
    """A densely sampled polyline with curvature 0 and a constant v(s)."""
    pts = np.asarray(points, dtype=np.float64)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s_knots = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(0.0, s_knots[-1] + 1e-9, step)
    xy = np.stack([np.interp(s, s_knots, pts[:, 0]), np.interp(s, s_knots, pts[:, 1])], axis=1)
    return Path(xy, s, np.zeros(len(s)), np.full(len(s), v), s / v)


def test_along_a_straight_path_the_knots_follow_it_at_reachable_speeds() -> None:
    path = polyline([(0.0, 0.0), (10.0, 0.0)])
    start = np.array([0.0, 0.1, 1.0, 0.05, 0.0])  # slow, 0.1 m beside the path
    states, inputs, dt = along_path(path, (0.0, 6.0), start, 3.0, 3.0, CFG, VEH)
    assert states.shape == (CFG.knots, 5) and inputs.shape == (CFG.knots - 1, 2)
    np.testing.assert_allclose(states[0], start)  # knot 0 is the start state
    np.testing.assert_allclose(states[3:, 1], 0.0, atol=1e-12)  # the offset has faded: on the path
    assert states[-1, 0] == pytest.approx(6.0, abs=1e-6)  # the last knot at the horizon point's s
    assert np.all(np.diff(states[:, 0]) > 0)
    # from 1 m/s the speed grows no faster than accel_max allows over the distance covered
    assert np.all(states[:, 2] ** 2 <= 1.0 + 2 * VEH.accel_max * states[:, 0] + 1e-9)
    assert states[-1, 2] == pytest.approx(3.0)  # and reaches v(s) once it can
    ds = np.diff(states[:, 0])
    assert np.all(inputs[:, 0] <= VEH.accel_max) and np.all(inputs[:, 0] >= VEH.accel_min)
    # dt spreads the travel time at those speeds over the N - 1 intervals
    travel = np.sum(2 * ds / (states[1:, 2] + states[:-1, 2]))
    assert dt * (CFG.knots - 1) == pytest.approx(travel, rel=0.05)


def test_the_guess_heading_is_unwrapped_to_the_start_heading() -> None:
    path = polyline([(0.0, 0.0), (10.0, 0.0)])
    start = np.array([0.0, 0.0, 2.0, 2 * math.pi + 0.02, 0.0])  # one turn wound up
    states, _, _ = along_path(path, (0.0, 5.0), start, 3.0, 3.0, CFG, VEH)
    np.testing.assert_allclose(states[3:, 3], 2 * math.pi, atol=1e-9)


def test_the_straight_guess_interpolates_start_to_goal() -> None:
    start = np.array([0.0, 0.0, 2.0, 0.0, 0.0])
    goal = np.array([4.0, 2.0, 2.0, 0.5, 0.1])
    states, inputs, dt = straight(start, goal, 3.0, CFG, VEH)
    np.testing.assert_allclose(states[0], start)
    np.testing.assert_allclose(states[-1], goal)
    assert np.all(inputs == 0.0) and dt == pytest.approx(math.hypot(4.0, 2.0) / 2.0 / (CFG.knots - 1))


def _detour() -> tuple[TranscriptionProblem, Path]:
    """A disc on the straight line to the horizon point, and a smooth path bending around it."""
    x = np.linspace(0.0, 6.0, 241)
    y = np.where((x > 1.0) & (x < 5.0), 0.55 * np.sin(np.pi * (x - 1.0) / 4.0) ** 2, 0.0)
    xy = np.stack([x, y], axis=1)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    kappa = curvature(xy, s)
    v = speed_profile(kappa, 3.0, 0.5)
    path = Path(xy, s, kappa, v, time_along(s, v))
    start, goal = State(0.0, 0.0, 2.0, 0.0, 0.0), State(6.0, 0.0, 2.0, 0.0, 0.0)
    problem = TranscriptionProblem(start, goal, disc_field((3.0, -0.15)), v_max=3.0,
                                   reference=path, reference_s=(0.0, float(path.s[-1])))
    return problem, path


def test_a_problem_with_a_path_starts_from_it_and_keeps_clearance(dt_solver: DirectTranscription) -> None:
    problem, path = _detour()
    w0, warm = dt_solver._guess(problem, None)
    assert not warm
    knots = np.array([w0[8 * k:8 * k + 2] for k in range(CFG.knots)])
    gap = np.min(np.hypot(knots[:, None, 0] - path.xy[None, :, 0], knots[:, None, 1] - path.xy[None, :, 1]), axis=1)
    assert gap.max() < 0.05  # every knot of the guess lies on the path
    res = dt_solver.solve(problem)
    assert res.ok
    d = np.hypot(*(centre_xy(res.trajectory.states[1:]) - np.array([3.0, -0.15])).T) - 0.3
    assert d.min() >= CFG.obstacle_radius_m - 0.02
    plain = dt_solver.solve(TranscriptionProblem(problem.start, problem.goal, problem.field, problem.v_max))
    print(f"iterations from the path {res.iterations}, from the straight line {plain.iterations}")


def test_the_shifted_policy_keeps_the_previous_solution_as_the_warm_start() -> None:
    problem, _ = _detour()
    shifted = DirectTranscription(TranscriptionConfig(initial_guess="shifted"))
    first = shifted.solve(problem)
    assert first.ok
    _, warm = shifted._guess(problem, first)
    assert warm  # the previous answer, with the warm solver
    path_first = DirectTranscription()
    _, warm = path_first._guess(problem, first)
    assert not warm  # the path, with the cold solver


def test_an_unknown_guess_policy_is_refused() -> None:
    from stack.core import ConfigError

    with pytest.raises(ConfigError, match="initial_guess"):
        TranscriptionConfig(initial_guess="random")
