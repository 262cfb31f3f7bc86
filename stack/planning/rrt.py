"""Warm-started RRT over the clearance field with OMPL (Sec. IV-B-2, IV-B-3).

A standard RRT (LaValle 1998; OMPL's ``geometric.RRT``) in the 2-D xy space. A state is valid
when its clearance is at least ``RRTConfig.obstacle_radius_m`` (0.4 m). Motions are checked by a compiled sphere-tracing
validator (``clearance_kernels``) that steps at most half a cell near walls, so a one-cell wall
cannot be stepped over (OMPL's default resolution, 1 % of the space's extent, would). The search stops after
``max_time_s`` (0.05 s) or ``max_iterations`` (20000): OMPL has no iteration condition, so a
counting callable is or'ed with the timed condition; it is evaluated once per iteration.

Warm start (the paper's modification): the previous cycle's raw path, from the point closest
to the robot on, is collision-checked on the new map and truncated at its first collision. The
robot's position and that chain (subdivided to ``range_m``) are all added as start states:
OMPL's RRT roots a tree at each, and the solution begins at whichever seed connects to the goal;
the chain from the robot to that seed is stitched back on, so the path starts at the robot.
When the chain is collision-free all the way to the goal, it is returned as it is
(``RRTResult.reused``): seeded with a complete path, RRT could only add a detour, and reusing it
costs nothing and keeps the path identical between cycles.

Start too close to a wall (e.g. after a near miss): the start is accepted when its clearance is
above one cell, and inside a disc of 2 x obstacle_radius_m around it states need only 90 % of
the start's clearance, so the tree can lead the robot back into fully valid space
(``start_relaxed``). A start at most one cell from an obstacle is ``START_INVALID``.

Reproducibility: OMPL's RNG is process-global. ``ompl.util.RNG.setSeed`` re-seeds the generator
that seeds every RNG created afterwards; in the OMPL 2.x wheel it also works after the first use
(it logs an error that is silenced here). Each solve draws a seed from the caller's
``np.random.Generator`` and sets it before building the planner, so a solve that ends on the
iteration cap or the goal is reproducible; one cut by the time cap is not, which is why budget
latency runs without it (``PlannerConfig.iteration_capped``).
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from stack.core.config import RRTConfig
from stack.planning.clearance import ClearanceChecker

RELAX_ZONE_FACTOR = 2.0  # relaxed zone radius / obstacle radius
RELAX_CLEARANCE_FACTOR = 0.9  # relaxed clearance / start clearance


class RRTStatus(enum.Enum):
    SOLVED = "solved"  # a path reaches the goal region
    APPROXIMATE = "approximate"  # the path ends short of the goal (only if accept_approximate)
    FAILED = "failed"  # no path within the time / iteration cap
    START_INVALID = "start_invalid"  # the robot is (nearly) inside an obstacle
    GOAL_INVALID = "goal_invalid"  # the goal is closer than obstacle_radius_m to an obstacle


@dataclass(frozen=True, slots=True)
class RRTResult:
    """Outcome of one RRT query."""

    status: RRTStatus
    path: NDArray[np.float64] | None  # (N, 2) raw path, robot -> goal, world xy [m]
    iterations: int  # RRT iterations run (0 when reused or rejected)
    time_s: float  # wall-clock compute time of the query [s]
    warm_started: bool  # a previous path seeded the tree (or was reused)
    reused: bool = False  # the previous path was still valid to the goal and returned as is
    seed_states: int = 0  # start states given to OMPL (robot + warm chain)
    start_relaxed: bool = False  # the start was closer than obstacle_radius_m to an obstacle
    guided: bool = False  # RRT failed; the path is the grid guide's (stack/planning/guide.py)

    @property
    def ok(self) -> bool:
        return self.status in (RRTStatus.SOLVED, RRTStatus.APPROXIMATE)


class _SegmentValidator(ob.MotionValidator):
    """OMPL motion validator: one compiled sphere-traced clearance check per motion."""

    def __init__(self, si: ob.SpaceInformation, checker: ClearanceChecker) -> None:
        super().__init__(si)
        self._checker = checker

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:  # noqa: N802 (OMPL's name)
        return self._checker.trace_xy(s1[0], s1[1], s2[0], s2[1])


def warm_chain(previous: NDArray[np.float64], start_xy: NDArray[np.float64],
               checker: ClearanceChecker) -> tuple[NDArray[np.float64], bool]:
    """The previous raw path re-anchored at the robot, truncated at its first collision.

    Returns the (M, 2) chain starting at ``start_xy`` (then the closest point of ``previous``
    and its later vertices) and whether it is collision-free to its end. The chain is just the
    start when the robot cannot see its projection onto the old path.
    """
    prev = np.asarray(previous, dtype=np.float64)
    a, b = prev[:-1], prev[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", start_xy - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab),
                                                                     1e-12), 0.0, 1.0)
    proj = a + t[:, None] * ab
    i = int(np.argmin(np.hypot(*(proj - start_xy).T)))
    tail = prev[i + 1:]
    pts = [start_xy]
    off_start = math.hypot(*(proj[i] - start_xy)) > 1e-9
    if off_start and (len(tail) == 0 or math.hypot(*(proj[i] - tail[0])) > 1e-9):
        pts.append(proj[i])
    chain, complete = checker.truncate(np.vstack([np.asarray(pts), tail]))
    if len(chain) == 0:
        return np.asarray([start_xy]), False
    return chain, complete


def admit_start(checker: ClearanceChecker, start_xy: NDArray[np.float64]) -> ClearanceChecker | None:
    """The checker to plan from ``start_xy`` with: ``checker`` itself when the start is valid,
    a copy with the relaxed start zone when it is closer than the radius (but more than one
    cell) to an obstacle, None when it is at most one cell from an obstacle."""
    c = checker.clearance_at(float(start_xy[0]), float(start_xy[1]))
    if c >= checker.radius_m:
        return checker
    if c <= checker.field.resolution:
        return None
    return checker.relaxed(start_xy, RELAX_ZONE_FACTOR * checker.radius_m, RELAX_CLEARANCE_FACTOR * c)


def _subdivide(chain: NDArray[np.float64], spacing_m: float) -> NDArray[np.float64]:
    """The chain with extra vertices so consecutive ones are at most ``spacing_m`` apart."""
    out = [chain[:1]]
    for p, q in zip(chain[:-1], chain[1:], strict=True):
        n = max(int(math.ceil(math.hypot(*(q - p)) / spacing_m)), 1)
        out.append(p + np.linspace(0.0, 1.0, n + 1)[1:, None] * (q - p))
    return np.vstack(out)


def _ompl_seed(rng: np.random.Generator) -> None:
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(rng.integers(1, 2**31 - 1)))
    finally:
        ou.setLogLevel(level)


def solve_rrt(checker: ClearanceChecker, start_xy: NDArray[np.float64], goal_xy: NDArray[np.float64],
              config: RRTConfig, rng: np.random.Generator, *,
              bounds: tuple[NDArray[np.float64], NDArray[np.float64]],
              previous_path: NDArray[np.float64] | None = None, time_capped: bool = True) -> RRTResult:
    """Plan a raw path from ``start_xy`` to within ``goal_tolerance_m`` of ``goal_xy`` [m].

    ``checker`` carries the obstacle radius; ``bounds`` (lo, hi) is the sampling box in the world
    frame [m]; ``previous_path`` (N, 2) is last cycle's raw path for the warm start.
    ``time_capped=False`` drops the ``max_time_s`` cap (budget latency: reproducible on any machine).
    """
    t0 = time.perf_counter()
    start = np.asarray(start_xy, dtype=np.float64)
    goal = np.asarray(goal_xy, dtype=np.float64)

    def reject(status: RRTStatus, relaxed: bool = False) -> RRTResult:
        return RRTResult(status, None, 0, time.perf_counter() - t0, False, start_relaxed=relaxed)

    if not checker.is_valid(float(goal[0]), float(goal[1])):
        return reject(RRTStatus.GOAL_INVALID)
    admitted = admit_start(checker, start)
    if admitted is None:
        return reject(RRTStatus.START_INVALID, True)
    relaxed = admitted is not checker
    checker = admitted

    if math.hypot(*(goal - start)) <= config.goal_tolerance_m and checker.segment_valid(start, goal):
        return RRTResult(RRTStatus.SOLVED, _dedupe(np.vstack([start, goal])), 0,
                         time.perf_counter() - t0, False, start_relaxed=relaxed)
    chain = start[None, :]
    warm = False
    if previous_path is not None and config.warm_start and len(previous_path) >= 2:
        warm = True
        chain, complete = warm_chain(previous_path, start, checker)
        if complete and math.hypot(*(chain[-1] - goal)) <= config.goal_tolerance_m:
            if math.hypot(*(chain[-1] - goal)) > 1e-9 and checker.segment_valid(chain[-1], goal):
                chain = np.vstack([chain, goal])
            return RRTResult(RRTStatus.SOLVED, chain, 0, time.perf_counter() - t0, True, True,
                             0, relaxed)
    seeds = _subdivide(chain, config.range_m) if len(chain) > 1 else chain

    _ompl_seed(rng)
    space = ob.RealVectorStateSpace(2)
    lo, hi = bounds
    rb = ob.RealVectorBounds(2)
    for k in range(2):  # every seed inside: OMPL skips start states out of bounds
        rb.setLow(k, float(min(lo[k], goal[k], seeds[:, k].min())))
        rb.setHigh(k, float(max(hi[k], goal[k], seeds[:, k].max())))
    space.setBounds(rb)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: checker.is_valid(s[0], s[1]))
    validator = _SegmentValidator(si, checker)
    si.setMotionValidator(validator)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    for p in seeds:
        s = space.allocState()
        s[0], s[1] = float(p[0]), float(p[1])
        pdef.addStartState(s)
    g = space.allocState()
    g[0], g[1] = float(goal[0]), float(goal[1])
    goal_region = ob.GoalState(si)
    goal_region.setState(g)
    goal_region.setThreshold(config.goal_tolerance_m)
    pdef.setGoal(goal_region)
    planner = og.RRT(si)
    planner.setRange(config.range_m)
    planner.setGoalBias(config.goal_bias)
    planner.setProblemDefinition(pdef)
    planner.setup()

    count = [0]

    def iteration_cap() -> bool:
        count[0] += 1
        return count[0] > config.max_iterations

    ptc = ob.PlannerTerminationCondition(iteration_cap)
    if time_capped:
        ptc = ob.plannerOrTerminationCondition(ptc, ob.timedPlannerTerminationCondition(config.max_time_s))
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_WARN)
    try:
        status = planner.solve(ptc)
    finally:
        ou.setLogLevel(level)
    iterations = count[0] if status == ob.PlannerStatus.EXACT_SOLUTION else max(count[0] - 1, 0)
    exact = status == ob.PlannerStatus.EXACT_SOLUTION
    approx = status == ob.PlannerStatus.APPROXIMATE_SOLUTION
    if not (exact or (approx and config.accept_approximate)):
        return RRTResult(RRTStatus.FAILED, None, iterations, time.perf_counter() - t0, warm,
                         seed_states=len(seeds), start_relaxed=relaxed)
    sol = pdef.getSolutionPath()
    path = np.array([[st[0], st[1]] for st in sol.getStates()], dtype=np.float64)
    root = int(np.argmin(np.hypot(*(seeds - path[0]).T)))
    prefix = _stitch_prefix(chain, seeds[root])
    path = _dedupe(np.vstack([prefix, path]))
    if exact and math.hypot(*(path[-1] - goal)) > 1e-9 and checker.segment_valid(path[-1], goal):
        path = np.vstack([path, goal])
    return RRTResult(RRTStatus.SOLVED if exact else RRTStatus.APPROXIMATE, path, iterations,
                     time.perf_counter() - t0, warm, seed_states=len(seeds), start_relaxed=relaxed)


def _stitch_prefix(chain: NDArray[np.float64], root: NDArray[np.float64]) -> NDArray[np.float64]:
    """The (K, 2) vertices of ``chain`` from the robot up to (not including) seed ``root``."""
    if len(chain) == 1 or math.hypot(*(root - chain[0])) < 1e-9:
        return np.empty((0, 2))
    a, b = chain[:-1], chain[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", root - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12),
                0.0, 1.0)
    i = int(np.argmin(np.hypot(*(a + t[:, None] * ab - root).T)))
    return chain[: i + 1]


def _dedupe(path: NDArray[np.float64]) -> NDArray[np.float64]:
    """The path without consecutive repeated vertices."""
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.hypot(*np.diff(path, axis=0).T) > 1e-9
    return path[keep]
