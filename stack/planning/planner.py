"""One planning cycle: clearance -> warm-started RRT -> prune -> G2CBS -> v(s), t(s) -> horizon
point (Sec. IV-B-2, first stage of the receding-horizon controller; runs every T = 0.2 s).

Pure: no globals of our own, threads or I/O; randomness from the caller's generator, time only
as an argument (``PlanningProblem.t_s``). OMPL's RNG is process-global and re-seeded per query
(see ``stack.planning.rrt``). Expected failures come back as a ``PlanStatus``.

The clearance field covers the planning map cropped to the robot-goal box plus
``ClearanceConfig.window_margin_m``, so its cost does not grow with the explored map; beyond the
field, space counts as unknown (free when ``unknown_is_free``). RRT samples that box plus
``RRTConfig.bounds_margin_m``.

Deviations (README): whenever last cycle's path is no longer clear to the goal, the centred grid
route (``guide.py``) is RRT's warm start, so RRT returns it and searches only where the grid has
no route; the prune keeps the route's clearance up to ``ClearanceConfig.prefer_m``; with budget
latency RRT has no wall-clock cap (``PlannerConfig.iteration_capped``).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from stack.core import DistanceField, OccupancyGrid, Path, Pose2D
from stack.core.config import ClearanceConfig, GovernorConfig, RRTConfig, SmoothingConfig, StackConfig
from stack.planning.clearance import ClearanceChecker, build_clearance, crop_grid
from stack.planning.g2cbs import SmoothedPath, smooth
from stack.planning.goal import admissible_goal
from stack.planning.governor import govern
from stack.planning.guide import guide_path
from stack.planning.horizon import HorizonPoint, closest_s, horizon_point
from stack.planning.prune import prune
from stack.planning.rrt import RRTResult, RRTStatus, admit_start, solve_rrt, warm_chain
from stack.planning.velocity import clearance_capped, parameterise


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """The planning stage's parameters (all from ``StackConfig``)."""

    clearance: ClearanceConfig = field(default_factory=ClearanceConfig)
    rrt: RRTConfig = field(default_factory=RRTConfig)
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)
    horizon_s: float = 2.0  # H of the direct transcription [s] (TranscriptionConfig.horizon_s)
    # The DT's speed-dependent clearance (TranscriptionConfig.clearance_per_speed_s, obstacle_radius_m):
    # with per_speed > 0, v(s) is capped so that the DT can keep it (velocity.clearance_capped)
    dt_radius_m: float = 0.35
    clearance_per_speed_s: float = 0.0
    governor: GovernorConfig = field(default_factory=GovernorConfig)
    # Budget latency (LoopConfig.latency = "budget") assumes every stage fits its budget, so RRT
    # stops on RRTConfig.max_iterations alone: the run no longer depends on this machine's speed
    # or load (the 0.05 s wall-clock cap made "deterministic" cells differ between runs).
    iteration_capped: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.horizon_s) and self.horizon_s > 0):
            raise ValueError(f"PlannerConfig.horizon_s must be > 0, got {self.horizon_s}")

    @classmethod
    def from_stack(cls, config: StackConfig) -> PlannerConfig:
        dt = config.transcription
        return cls(config.clearance, config.rrt, config.smoothing, dt.horizon_s, dt.obstacle_radius_m,
                   dt.clearance_per_speed_s, config.governor, iteration_capped=config.loop.latency == "budget")


@dataclass(frozen=True, slots=True)
class PlanningProblem:
    """What one cycle plans on."""

    grid: OccupancyGrid  # planning map: observed map merged with the prediction
    pose: Pose2D  # robot pose, world frame [m, rad]
    speed_mps: float  # robot forward speed [m/s] (carried for the control stage)
    goal_xy: NDArray[np.float64]  # (2,) goal, world frame [m]
    v_max: float  # the trial's maximum speed for the v(s) profile [m/s]
    t_s: float = 0.0  # loop time the cycle starts at [s]


class PlanStatus(enum.Enum):
    OK = "ok"  # a smoothed, time-parameterised path to the goal
    APPROXIMATE = "approximate"  # the path ends short of the goal (accept_approximate only)
    FAILED = "failed"  # RRT found no path within its caps
    START_INVALID = "start_invalid"  # the robot is inside (or touching) an obstacle
    GOAL_INVALID = "goal_invalid"  # the goal is closer than obstacle_radius_m to an obstacle


_FROM_RRT = {RRTStatus.SOLVED: PlanStatus.OK, RRTStatus.APPROXIMATE: PlanStatus.APPROXIMATE,
             RRTStatus.FAILED: PlanStatus.FAILED, RRTStatus.START_INVALID: PlanStatus.START_INVALID,
             RRTStatus.GOAL_INVALID: PlanStatus.GOAL_INVALID}


@dataclass(frozen=True, slots=True)
class PlanTimings:
    """Wall-clock compute time of each step of the cycle [s]."""

    clearance_s: float
    rrt_s: float
    prune_s: float = 0.0
    smooth_s: float = 0.0
    velocity_s: float = 0.0
    horizon_s: float = 0.0

    @property
    def total_s(self) -> float:
        return (self.clearance_s + self.rrt_s + self.prune_s + self.smooth_s + self.velocity_s
                + self.horizon_s)


@dataclass(frozen=True, slots=True)
class PlanResult:
    """Everything one cycle produced; ``path`` and ``horizon`` are None unless the status is OK
    or APPROXIMATE."""

    status: PlanStatus
    goal_xy: NDArray[np.float64]  # (2,) goal planned to [m]
    field: DistanceField  # clearance field of the (cropped) planning map
    rrt: RRTResult  # raw path (next cycle's warm start), iterations, warm/reused flags
    timings: PlanTimings
    t_s: float  # loop time of the problem [s]
    pruned: NDArray[np.float64] | None = None  # (K, 2) pruned polyline [m]
    smoothed: SmoothedPath | None = None  # the G2CBS curve and its diagnostics
    path: Path | None = None  # dense path with kappa, v(s), t(s)
    horizon: HorizonPoint | None = None  # target H seconds ahead along ``path``
    # the governor (GovernorConfig; None when off): free distance from the car along the path [m]
    # (inf: free as far as it looks) and the speed cap at the car, the DT's speed bound [m/s]
    free_m: float | None = None
    v_cap_mps: float | None = None

    @property
    def ok(self) -> bool:
        return self.path is not None


def plan(problem: PlanningProblem, config: PlannerConfig, rng: np.random.Generator,
         previous: PlanResult | None = None) -> PlanResult:
    """Run one planning cycle; ``previous`` is last cycle's result (its raw path warm-starts RRT)."""
    goal = np.asarray(problem.goal_xy, dtype=np.float64).reshape(2)
    start = problem.pose.xy
    t0 = time.perf_counter()
    margin = config.clearance.window_margin_m
    grid = crop_grid(problem.grid, np.minimum(start, goal) - margin, np.maximum(start, goal) + margin)
    dist = build_clearance(grid, config.clearance)
    checker = ClearanceChecker(dist, config.rrt.obstacle_radius_m, config.clearance.unknown_is_free)
    goal = admissible_goal(checker, goal, config.rrt.goal_shift_m)  # a speckle by the goal (goal.py)
    t_clear = time.perf_counter() - t0

    corners = grid.origin.transform(np.array([[0.0, 0.0], [grid.extent_m[0], 0.0],
                                              [0.0, grid.extent_m[1]], list(grid.extent_m)]))
    lo = np.minimum(corners.min(axis=0), np.minimum(start, goal)) - config.rrt.bounds_margin_m
    hi = np.maximum(corners.max(axis=0), np.maximum(start, goal)) + config.rrt.bounds_margin_m
    prev_path = None
    if (previous is not None and previous.rrt.path is not None
            and math.hypot(*(previous.goal_xy - goal)) <= config.rrt.goal_tolerance_m):
        prev_path = previous.rrt.path
    lead = _lead_in(problem, goal, checker, config)
    rrt_start = start if lead is None else lead
    route, guide_s = None, 0.0
    if (config.rrt.guide_cell_m > 0 and config.rrt.guide_seeds
            and not _reusable(prev_path, rrt_start, goal, checker, config)):
        t_g = time.perf_counter()
        route = guide_path(admit_start(checker, rrt_start) or checker, rrt_start, goal, config.rrt.guide_cell_m,
                           prefer_m=config.clearance.prefer_m, weight=config.rrt.guide_clearance_weight)
        guide_s = time.perf_counter() - t_g
        prev_path = route if route is not None else prev_path
    raw = solve_rrt(checker, rrt_start, goal, config.rrt, rng, bounds=(lo, hi), previous_path=prev_path,
                    time_capped=not config.iteration_capped)
    if route is not None:
        raw = dataclasses.replace(raw, guided=True, time_s=raw.time_s + guide_s)
    elif raw.status is RRTStatus.FAILED and config.rrt.guide_cell_m > 0 and guide_s == 0.0:
        raw = _guided(raw, checker, rrt_start, goal, config)
    if lead is not None and raw.path is not None:
        raw = dataclasses.replace(raw, path=np.vstack([start, raw.path]))
    status = _FROM_RRT[raw.status]
    if raw.path is None:
        return PlanResult(status, goal, dist, raw, PlanTimings(t_clear, raw.time_s), problem.t_s)
    checker = admit_start(checker, start) or checker  # the relaxed start zone, as RRT used

    if len(raw.path) < 2:  # the robot is on the goal: a standing path, the goal as horizon point
        v = np.full(2, config.smoothing.v_min)
        path = Path(np.vstack([start, start]), np.zeros(2), np.zeros(2), v, np.zeros(2))
        target = horizon_point(path, start, config.horizon_s)
        return PlanResult(status, goal, dist, raw, PlanTimings(t_clear, raw.time_s), problem.t_s,
                          raw.path, None, path, target)
    t1 = time.perf_counter()
    # The lead-in vertex is kept: pruning would shortcut it away (it exists for the heading).
    prefer = config.clearance.prefer_m
    pruned = (prune(raw.path, checker, prefer) if lead is None
              else np.vstack([start, prune(raw.path[1:], checker, prefer)]))
    t2 = time.perf_counter()
    smoothed = smooth(pruned, config.smoothing, checker)
    t3 = time.perf_counter()
    v_max = max(problem.v_max, config.smoothing.v_min * (1.0 + 1e-6))
    path = parameterise(smoothed.xy, smoothed.s, smoothed.kappa, v_max, config.smoothing.v_min)
    if config.clearance_per_speed_s > 0:
        path = clearance_capped(path, checker.clearance_many(path.xy), config.dt_radius_m,
                                config.clearance_per_speed_s, config.smoothing.v_min)
    free_m = v_cap = None
    if config.governor.mode == "stop_in_free":
        governed = govern(path, problem.grid, closest_s(path, start), v_max, config.smoothing.v_min, config.governor)
        path, free_m, v_cap = governed.path, governed.free_m, governed.v_cap_mps
    t4 = time.perf_counter()
    target = horizon_point(path, start, config.horizon_s)
    t5 = time.perf_counter()
    timings = PlanTimings(t_clear, raw.time_s, t2 - t1, t3 - t2, t4 - t3, t5 - t4)
    return PlanResult(status, goal, dist, raw, timings, problem.t_s, pruned, smoothed, path, target, free_m, v_cap)


def _reusable(previous: NDArray[np.float64] | None, start: NDArray[np.float64], goal: NDArray[np.float64],
              checker: ClearanceChecker, config: PlannerConfig) -> bool:
    """Whether last cycle's raw path, re-anchored at ``start``, is still clear to the goal (RRT
    would return it as it is; see rrt.warm_chain)."""
    if previous is None or len(previous) < 2 or not config.rrt.warm_start:
        return False
    chain, complete = warm_chain(previous, start, admit_start(checker, start) or checker)
    return complete and math.hypot(*(chain[-1] - goal)) <= config.rrt.goal_tolerance_m


def _guided(raw: RRTResult, checker: ClearanceChecker, start: NDArray[np.float64], goal: NDArray[np.float64],
            config: PlannerConfig) -> RRTResult:
    """RRT's failed result, or the grid guide's path in its place (stack/planning/guide.py)."""
    t0 = time.perf_counter()
    path = guide_path(admit_start(checker, start) or checker, start, goal, config.rrt.guide_cell_m,
                      prefer_m=config.clearance.prefer_m, weight=config.rrt.guide_clearance_weight)
    spent = raw.time_s + time.perf_counter() - t0
    if path is None:
        return dataclasses.replace(raw, time_s=spent)
    return dataclasses.replace(raw, status=RRTStatus.SOLVED, path=path, time_s=spent, guided=True)


def _lead_in(problem: PlanningProblem, goal: NDArray[np.float64], checker: ClearanceChecker,
             config: PlannerConfig) -> NDArray[np.float64] | None:
    """A point ahead along the car's heading to start RRT from, or None (disabled, blocked, or
    the goal is nearer).

    Deviation from the paper, whose RRT starts at the robot: a holonomic RRT path may leave the
    robot at any angle, and a car at rest facing along a corridor cannot reach a horizon point
    2 s along a path that leaves sideways (the DT is then infeasible). Starting the tree from a
    lead-in point makes the path leave the way the car points.
    """
    c = config.rrt
    length = max(c.lead_in_min_m, problem.speed_mps * c.lead_in_time_s)
    start = problem.pose.xy
    if length <= 0 or math.hypot(*(goal - start)) <= 2 * length:
        return None
    lead = start + length * np.array([math.cos(problem.pose.yaw), math.sin(problem.pose.yaw)])
    return lead if checker.segment_valid(start, lead) else None
