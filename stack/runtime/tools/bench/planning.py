"""Planning bench cases and the warm-start study (Sec. IV-B-2: "This initialization results in
faster RRT computation and increased path consistency between iterations").

The scene: a 30 x 20 m map (0.05 m cells) that is solid except for an L corridor 2.5 m wide
(east along y = 2..4.5 m, then north along x = 24.5..27 m); the robot starts at its west end,
the goal is at its north end. The planning map knows only what lay within 3 m of a position the
robot has visited (a disc, no occlusion); the rest is unknown, which the planner treats as free.
A *drive* replans every T = 0.2 s while the robot advances 0.2 s along its latest time-
parameterised path, revealing the map as it goes.

Cases (each call takes the next cycle of a recorded drive, so the percentiles cover a trial):
``clearance_field`` (the distance transform; ``clearance`` is the sim bench's), ``rrt_cold``
(no previous path), ``rrt_warm`` (seeded with the previous cycle's raw path), ``smooth``
(prune + G2CBS + v(s), t(s)).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from stack.core import OCCUPIED, UNKNOWN, OccupancyGrid, Pose2D
from stack.planning.clearance import ClearanceChecker, build_clearance
from stack.planning.g2cbs import smooth
from stack.planning.planner import PlannerConfig, PlanningProblem, PlanResult, plan
from stack.planning.prune import prune
from stack.planning.rrt import solve_rrt
from stack.planning.velocity import arc_length, parameterise

RESOLUTION_M = 0.05
START_XY = np.array([2.5, 3.25])
GOAL_XY = np.array([25.75, 17.0])
REVEAL_RADIUS_M = 3.0
CONTROL_INTERVAL_S = 0.2
V_MAX = 4.0  # the paper's hardware trials ran at 4 m/s


def corridor_truth() -> OccupancyGrid:
    """Ground truth: a 30 x 20 m solid block with a 2.5 m wide L corridor carved out."""
    data = np.full((int(20 / RESOLUTION_M), int(30 / RESOLUTION_M)), OCCUPIED, dtype=np.int8)

    def carve(x0: float, y0: float, x1: float, y1: float) -> None:
        data[round(y0 / RESOLUTION_M):round(y1 / RESOLUTION_M),
             round(x0 / RESOLUTION_M):round(x1 / RESOLUTION_M)] = 0

    carve(1.0, 2.0, 27.0, 4.5)
    carve(24.5, 2.0, 27.0, 18.0)
    return OccupancyGrid(data, RESOLUTION_M)


def reveal(truth: OccupancyGrid, seen: NDArray[np.bool_], xy: NDArray[np.float64]) -> OccupancyGrid:
    """Mark the disc of REVEAL_RADIUS_M around ``xy`` as seen (in place) and return the map
    with the unseen cells unknown."""
    rows, cols = np.ogrid[: truth.height, : truth.width]
    cx, cy = (cols + 0.5) * truth.resolution, (rows + 0.5) * truth.resolution
    seen |= (cx - xy[0]) ** 2 + (cy - xy[1]) ** 2 <= REVEAL_RADIUS_M**2
    return truth.with_data(np.where(seen, truth.data, np.int8(UNKNOWN)))


@dataclass(frozen=True, slots=True)
class Cycle:
    """One replanning cycle of a drive."""

    problem: PlanningProblem
    previous: PlanResult | None
    result: PlanResult


def drive(warm: bool, cycles: int = 60, seed: int = 0,
          config: PlannerConfig | None = None) -> list[Cycle]:
    """Replan every 0.2 s while moving 0.2 s along the latest path, until the goal or ``cycles``."""
    config = config or PlannerConfig()
    if not warm:
        config = replace(config, rrt=replace(config.rrt, warm_start=False))
    rng = np.random.default_rng(seed)
    truth = corridor_truth()
    seen = np.zeros(truth.data.shape, dtype=bool)
    xy, yaw = START_XY.copy(), 0.0
    previous: PlanResult | None = None
    out: list[Cycle] = []
    for k in range(cycles):
        grid = reveal(truth, seen, xy)
        problem = PlanningProblem(grid, Pose2D(float(xy[0]), float(xy[1]), yaw), 1.0, GOAL_XY, V_MAX,
                                  k * CONTROL_INTERVAL_S)
        result = plan(problem, config, rng, previous)
        out.append(Cycle(problem, previous, result))
        if result.path is None:
            break
        path = result.path
        t_now = np.interp(_closest_index_s(path.xy, xy, path.s), path.s, path.t)
        t_next = t_now + CONTROL_INTERVAL_S
        if t_next >= path.t[-1]:
            break
        xy = np.array([np.interp(t_next, path.t, path.xy[:, 0]), np.interp(t_next, path.t, path.xy[:, 1])])
        yaw = float(np.interp(t_next, path.t, np.unwrap(path.heading)))
        previous = result
    return out


def _closest_index_s(path_xy: NDArray[np.float64], xy: NDArray[np.float64],
                     s: NDArray[np.float64]) -> float:
    return float(s[int(np.argmin(np.hypot(*(path_xy - xy).T)))])


def path_deviation(old: NDArray[np.float64], new: NDArray[np.float64], robot_xy: NDArray[np.float64],
                   step_m: float = 0.25) -> tuple[float, float]:
    """Mean and max distance [m] between two consecutive paths, both resampled by arc length
    from the robot's projection onto ``old`` (``new`` starts at the robot) over their common
    length."""
    s_old = arc_length(old)
    i = int(np.argmin(np.hypot(*(old - robot_xy).T)))
    s_from = s_old[i:] - s_old[i]
    s_new = arc_length(new)
    common = min(s_from[-1], s_new[-1])
    if common <= step_m:
        return 0.0, 0.0
    q = np.arange(0.0, common, step_m)
    a = np.stack([np.interp(q, s_from, old[i:, 0]), np.interp(q, s_from, old[i:, 1])], axis=1)
    b = np.stack([np.interp(q, s_new, new[:, 0]), np.interp(q, s_new, new[:, 1])], axis=1)
    d = np.hypot(*(a - b).T)
    return float(d.mean()), float(d.max())


def warm_start_study(cycles: int = 60,
                     seeds: tuple[int, ...] = (0, 1, 2, 3, 4)) -> dict[str, dict[str, float]]:
    """Cold vs warm drives: RRT time, iterations and path consistency between cycles.

    Per mode: p50/p95/max RRT time [ms], mean iterations, share of reused paths, and the mean and
    max distance [m] between consecutive cycles' smoothed paths (``path_deviation``), pooled over
    the cycles of every seed.
    """
    out: dict[str, dict[str, float]] = {}
    for mode, warm in (("cold", False), ("warm", True)):
        times, iters, reused, dev_mean, dev_max, reached = [], [], [], [], [], 0
        for seed in seeds:
            run = drive(warm, cycles, seed)
            reached += int(run[-1].result.ok and math.hypot(*(run[-1].problem.pose.xy - GOAL_XY)) < 2.0)
            for c in run:
                times.append(c.result.rrt.time_s * 1e3)
                iters.append(c.result.rrt.iterations)
                reused.append(c.result.rrt.reused)
                if c.previous is not None and c.previous.path is not None and c.result.path is not None:
                    m, x = path_deviation(c.previous.path.xy, c.result.path.xy, c.problem.pose.xy)
                    dev_mean.append(m)
                    dev_max.append(x)
        p50, p95 = np.percentile(times, [50, 95])
        out[mode] = {
            "cycles": float(len(times)), "rrt_p50_ms": float(p50), "rrt_p95_ms": float(p95),
            "rrt_max_ms": float(np.max(times)), "iterations_mean": float(np.mean(iters)),
            "reused_share": float(np.mean(reused)), "deviation_mean_m": float(np.mean(dev_mean)),
            "deviation_p95_m": float(np.percentile(dev_max, 95)), "deviation_max_m": float(np.max(dev_max)),
            "reached_goal": float(reached),
        }
    return out


# --------------------------------------------------------------------------- bench cases


def _recorded(warm: bool) -> list[Cycle]:
    return [c for c in drive(warm, cycles=60, seed=0) if c.result.ok]


def _case_clearance() -> Callable[[], object]:
    grids = itertools.cycle([c.problem.grid for c in _recorded(True)])
    config = PlannerConfig().clearance
    return lambda: build_clearance(next(grids), config)


def _rrt_case(warm: bool) -> Callable[[], object]:
    config = PlannerConfig()
    rng = np.random.default_rng(1)
    items = []
    for c in _recorded(warm):
        checker = ClearanceChecker(c.result.field, config.rrt.obstacle_radius_m)
        prev = c.previous.rrt.path if (warm and c.previous is not None) else None
        lo = np.array([-config.rrt.bounds_margin_m] * 2)
        hi = np.array([30.0, 20.0]) + config.rrt.bounds_margin_m
        items.append((checker, c.problem.pose.xy, prev, lo, hi))
    it = itertools.cycle(items)

    def run() -> object:
        checker, start, prev, lo, hi = next(it)
        return solve_rrt(checker, start, GOAL_XY, config.rrt, rng, bounds=(lo, hi), previous_path=prev)

    return run


def _case_smooth() -> Callable[[], object]:
    config = PlannerConfig()
    items = []
    for c in _recorded(True):
        raw = c.result.rrt.path
        if raw is None:  # _recorded keeps successful plans only, which have a raw path
            raise RuntimeError("bench: a successful plan without a raw RRT path")
        items.append((ClearanceChecker(c.result.field, config.rrt.obstacle_radius_m), raw))
    it = itertools.cycle(items)

    def run() -> object:
        checker, raw = next(it)
        sm = smooth(prune(raw, checker), config.smoothing, checker)
        return parameterise(sm.xy, sm.s, sm.kappa, V_MAX, config.smoothing.v_min)

    return run


CASES: dict[str, Callable[[], Callable[[], object]]] = {
    "clearance_field": _case_clearance,
    "rrt_cold": lambda: _rrt_case(False),
    "rrt_warm": lambda: _rrt_case(True),
    "smooth": _case_smooth,
}
