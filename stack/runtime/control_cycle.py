"""One replanning cycle (5 Hz) and the 50 Hz tracking step, composed from planning and control.

cycle:  planning map -> plan() (clearance, warm RRT, prune, G2CBS, v(s), t(s), horizon point)
        -> direct transcription to the horizon point (warm-started) -> TVLQR gains.
A failed plan or solve still yields gains: the braking fallback along the last feasible
trajectory (control/fallback.py), so the tracker always has something safe to follow.
``TranscriptionConfig.hold_on_failure`` (off by default) keeps the last feasible trajectory itself
instead, under conditions (``CycleResult.held``, ``_holds``): the full brake after one failed solve
in a 3 m/s corner spun the car into a wall (generated worlds), but holding lost more real-building
routes at 4 m/s than it gained (docs/deviations.md).

Warm start: the paper seeds RRT with the previous raw path. A raw path on which both DT solves
failed is not kept as the seed. Measured (l_turn/office/s_bend, 3 m/s, no prediction): the
stalled trials replanned the identical reused path, a hairpin behind the lead-in point that the
car (turning radius 1.1 m) cannot follow, every cycle for 5 s until planner_failure; a fresh
RRT from the same state found a followable path in 2 of 3 seeds.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from stack.control.fallback import brake_along, offset_m
from stack.control.manoeuvre import plan_manoeuvre
from stack.control.mapped import mapped_until
from stack.control.recovery import Recovery, free_under_footprint
from stack.control.tracker import Tracker
from stack.control.transcription import DirectTranscription, TranscriptionProblem, TranscriptionResult
from stack.control.tvlqr import tvlqr
from stack.core import DistanceField, DriveCommand, Gains, OccupancyGrid, Path, Pose2D, State, Trajectory
from stack.core.config import ClearanceConfig, StackConfig
from stack.planning.clearance import build_clearance, crop_grid
from stack.planning.horizon import HorizonPoint, closest_s, horizon_point
from stack.planning.planner import PlannerConfig, PlanningProblem, PlanResult, plan


@dataclass(frozen=True, slots=True)
class CycleResult:
    """What one replanning cycle produced and what it cost."""

    t0_s: float  # loop time the cycle started at [s]
    plan: PlanResult
    transcription: TranscriptionResult | None  # None when no horizon point (plan failed)
    trajectory: Trajectory | None  # the DT solution, or the braking fallback
    gains: Gains | None  # TVLQR gains along ``trajectory``
    compute_s: float  # wall time of the whole cycle [s]
    stage_s: dict[str, float] = field(default_factory=dict)  # per-stage wall time [s]
    dt_solves: int = 0  # DT solver calls this cycle (the first, and the nearer retry if it failed)
    dt_failures: int = 0  # of those, the ones that did not succeed
    held: bool = False  # a failed cycle: the car keeps following the last feasible trajectory (track)
    from_rest: bool = False  # planned from standstill (|v| < RecoveryConfig.stopped_speed_mps)

    @property
    def ok(self) -> bool:
        """A real plan (not a fallback) to follow."""
        return self.plan.ok and self.transcription is not None and self.transcription.ok

    def log_fields(self) -> dict[str, object]:
        """The telemetry record of this cycle: RRT path, smoothed path, DT trajectory, statuses."""
        p = self.plan
        smoothed = p.path.xy[:: max(1, len(p.path.xy) // 200)] if p.path is not None else None
        governor: dict[str, object] = {} if p.v_cap_mps is None else {
            "governor_v_cap": round(p.v_cap_mps, 3),
            "governor_free_m": round(p.free_m, 3) if p.free_m is not None and math.isfinite(p.free_m) else None}
        return {
            **governor,
            "status": p.status.value,
            "dt_status": self.transcription.status.value if self.transcription else None,
            "rrt": p.rrt.path, "rrt_iterations": p.rrt.iterations, "warm": p.rrt.warm_started,
            "reused": p.rrt.reused, "guided": p.rrt.guided, "smoothed": smoothed,
            "trajectory": self.trajectory.states if self.trajectory is not None else None,
            "dt": self.trajectory.dt if self.trajectory is not None else None,
            "horizon": p.horizon.xy if p.horizon is not None else None,
            "compute_ms": round(self.compute_s * 1e3, 3),
        }


class ControlCycle:
    """The receding-horizon controller's state across cycles (warm starts, the tracker)."""

    def __init__(self, config: StackConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        self.planner_config = PlannerConfig.from_stack(config)
        self.solver = solver_for(config)
        self.tracker = Tracker(config.vehicle.v_ceiling, config.vehicle, config.tvlqr, config.tracker)
        self._previous_plan: PlanResult | None = None
        self._previous_dt: TranscriptionResult | None = None
        self._previous_traj: Trajectory | None = None
        self._previous_gains: Gains | None = None  # TVLQR along _previous_traj
        self._failed_in_row = 0  # failed cycles since the last good one
        self.recovery = Recovery(config.recovery, config.vehicle)
        self.recoveries = 0  # backing-up manoeuvres started
        self.recoveries_in_row = 0  # ... since the car last drove RecoveryConfig.reset_after_m on plans
        self._driven_m = 0.0  # driven on plans since the last manoeuvre [m]
        self._last_xy: tuple[float, float] | None = None
        self._stuck_since: float | None = None
        self._rest_trigger: float | None = None  # t0_s of the failed cycle from rest that started a manoeuvre
        self._field: DistanceField | None = None  # clearance of the latest planning map
        self._towards: tuple[float, float] | None = None  # the latest plan's horizon point
        self._route: np.ndarray | None = None  # (N, 2) the latest plan's dense path [m]
        self._map: OccupancyGrid | None = None  # the latest planning map (recovery's own field)

    def run(self, planning_map: OccupancyGrid, state: State, goal_xy: tuple[float, float], v_max: float,
            t: float) -> CycleResult:
        """Plan from ``state`` at loop time ``t`` on ``planning_map``."""
        cfg = self.config
        veh = cfg.vehicle
        t0 = time.perf_counter()
        problem = PlanningProblem(planning_map, Pose2D(state.x, state.y, state.theta), state.v,
                                  np.asarray(goal_xy, dtype=np.float64), v_max, t)
        result = plan(problem, self.planner_config, self.rng, self._previous_plan)
        self._field = result.field
        self._map = planning_map
        self.recovery.watch(result.field)
        if result.horizon is not None:
            self._towards = (float(result.horizon.xy[0]), float(result.horizon.xy[1]))
        self._route = result.path.xy if result.path is not None else None
        t1 = time.perf_counter()
        if result.rrt.path is not None:
            self._previous_plan = result
        dt_result: TranscriptionResult | None = None
        solves = failures = 0
        if self.recovery.active:
            # A manoeuvre drives (track() follows its arcs, not a trajectory): no DT, whose answer
            # would go unused, and which from a reversing or askew car fails nearly every time
            # (real buildings, known map at 3 m/s: up to 75 of 267 failed solves on successful
            # drives came between a manoeuvre's start and the next successful cycle).
            trajectory = brake_along(state, self._previous_traj, veh, knots=cfg.transcription.knots, t0=t)
            self._previous_dt = None
        elif result.ok and result.horizon is not None and result.path is not None:
            v_cap = float(np.clip(v_max, veh.v_min, veh.v_ceiling))
            if result.v_cap_mps is not None:  # the governor: every knot at most its cap at the car
                v_cap = float(np.clip(result.v_cap_mps, veh.v_min, v_cap))
            dt_result = self.solver.solve(self._problem(result.horizon, state, result, v_cap, t),
                                          self._previous_dt)
            solves, failures = 1, int(not dt_result.ok)
            if not dt_result.ok:  # one retry towards a nearer horizon point (H / 2), cold
                near = horizon_point(result.path, state_xy(state), 0.5 * cfg.transcription.horizon_s)
                # From the straight line, not the path the first solve started from: near the goal
                # both horizon points are the goal, and the same guess would fail the same way.
                retry = self.solver.solve(dataclasses.replace(
                    self._problem(near, state, result, v_cap, t), reference=None, reference_s=None,
                    free_arrival=cfg.transcription.retry_free_arrival), None)
                solves, failures = 2, 1 + int(not retry.ok)
                dt_result = retry if retry.ok else dt_result
            trajectory = dt_result.trajectory
            self._previous_dt = dt_result if dt_result.ok else None
            if not dt_result.ok:
                # A path the car could not follow is no warm start: collision-free to the goal, it
                # would be reused unchanged (rrt.py) and fail the same way every cycle.
                self._previous_plan = None
        else:
            trajectory = brake_along(state, self._previous_traj, veh, knots=cfg.transcription.knots, t0=t)
            self._previous_dt = None
        ok = dt_result is not None and dt_result.ok
        self._failed_in_row = 0 if ok else self._failed_in_row + 1
        held = not ok and self._holds(state, t)
        t2 = time.perf_counter()
        if held:
            assert self._previous_traj is not None and self._previous_gains is not None
            trajectory, gains = self._previous_traj, self._previous_gains
        else:
            gains = tvlqr(trajectory, cfg.tvlqr, veh)
        t3 = time.perf_counter()
        if ok:
            self._previous_traj, self._previous_gains = trajectory, gains
        stage = {"clearance": result.timings.clearance_s, "rrt": result.timings.rrt_s,
                 "smooth": result.timings.prune_s + result.timings.smooth_s + result.timings.velocity_s,
                 "plan": t1 - t0, "dt_solve": t2 - t1, "tvlqr": t3 - t2}
        return CycleResult(t, result, dt_result, trajectory, gains, t3 - t0, stage, solves, failures, held,
                           from_rest=abs(state.v) < cfg.recovery.stopped_speed_mps)

    def _holds(self, state: State, t: float) -> bool:
        """Whether a failed cycle may keep the last feasible trajectory: at most ``hold_cycles``
        failed cycles in a row (a solve that fails once amid good ones; failures that persist mean
        the situation changed, and the sooner brake is the safer), the car within
        ``hold_offset_m`` of it, more than ``hold_reserve_s`` of it left, and what is left clear
        at the footprint centre (the DT's radius, or the car's own clearance if that is less;
        sampled four times per knot interval) on the latest map **with unknown space as an
        obstacle**: the car goes on only through space it has seen free. (With unknown as free,
        as planning counts it, holding at 4 m/s without prediction drove into walls not yet seen:
        5 more collisions in 32 generated worlds.)"""
        cfg = self.config.transcription
        prev = self._previous_traj
        if (not cfg.hold_on_failure or self._failed_in_row > cfg.hold_cycles or prev is None
                or self._previous_gains is None or self._field is None):
            return False
        times = prev.times
        if times[-1] - t < cfg.hold_reserve_s or offset_m(prev, np.array([state.x, state.y])) > cfg.hold_offset_m:
            return False
        k0 = max(int(np.searchsorted(times, t)) - 1, 0)
        s_k = np.arange(k0, len(times) - 1 + 1e-9, 0.25)
        xy = np.stack([np.interp(s_k, np.arange(len(times)), prev.states[:, i]) for i in (0, 1)], axis=1)
        th = np.interp(s_k, np.arange(len(times)), np.unwrap(prev.states[:, 3]))
        centre_off = self.config.vehicle.centre_offset_m
        centre = xy + centre_off * np.stack([np.cos(th), np.sin(th)], axis=1)
        here = np.array([[state.x + centre_off * np.cos(state.theta), state.y + centre_off * np.sin(state.theta)]])
        pts = np.vstack([here, centre])
        margin = cfg.obstacle_radius_m + 0.5  # every wall within the radius of a point lies in the crop
        field = self._seen_field(pts.min(axis=0) - margin, pts.max(axis=0) + margin)
        need = min(cfg.obstacle_radius_m, float(field.at(here)[0]))
        return bool(field.at(centre).min() >= need - 1e-6)

    def _problem(self, h: HorizonPoint, state: State, result: PlanResult, v_max: float,
                 t: float) -> TranscriptionProblem:
        """The DT problem towards horizon point ``h``. The target speed stays half the speed
        tolerance below v_max, so that the final-speed box is not pinned against the v bound."""
        veh = self.config.vehicle
        v_tol = self.config.transcription.final_tolerance[2]
        v_goal = float(np.clip(h.v_mps, veh.v_min, max(veh.v_min, v_max - 0.5 * v_tol)))
        delta = float(np.clip(h.steering_angle(veh.wheelbase_m), veh.delta_min, veh.delta_max))
        goal = State(float(h.xy[0]), float(h.xy[1]), v_goal, float(h.heading_rad), delta)
        path = result.path
        along = (closest_s(path, state_xy(state)), h.s_m) if path is not None else None
        seen = self._mapped_to(path, along[0], h.s_m) if path is not None and along is not None else None
        return TranscriptionProblem(state, goal, result.field, v_max, t, path, along, at_goal=h.at_goal,
                                    reference_seen_s=seen)

    def _mapped_to(self, path: Path, s_from: float, s_to: float) -> float | None:
        """The arc length up to which ``path`` runs through mapped space: no unknown cell within
        TranscriptionConfig.path_cap_m in sight on the planning map (control/mapped.py); None when
        all of it does, or when the DT does not follow the path. Beyond it the DT does not hold
        the car to the path: the optimistic path through unknown space is only a guess, and held to
        it through blind turns without prediction at 3 m/s the car hit walls (development
        buildings: 7 collisions with every knot held, 2 with mapped space only; docs/results.md)."""
        cfg = self.config.transcription
        if cfg.path_weight <= 0 or not cfg.path_mapped_only or self._map is None:
            return None
        return mapped_until(self._map, path, s_from, s_to, cfg.path_cap_m)

    def track(self, active: CycleResult, state: State, t: float, v_max: float) -> DriveCommand:
        """The 50 Hz command along the active cycle's gains, capped at ``v_max``.

        Along a braking fallback (the cycle failed) the car brakes to a stop, steering as the
        tracker would along the fallback: the fallback itself only slows to v_min, and creeping
        on along a path no solve could make feasible ends in the wall it was heading for. Once it
        has stood still with failing cycles for ``RecoveryConfig.after_s`` it backs up, or
        turns in several moves towards the latest horizon point, on arcs that keep clear on the
        latest planning map (control/recovery.py); when the latest plan has a path, the whole
        manoeuvre onto it is searched first (control/manoeuvre.py). The planner takes over when
        that ends.
        """
        rec = self.config.recovery
        if self.recovery.active:
            command = self.recovery.command(state, t)
            if command is not None:
                return command
            self._stuck_since = None
            self._driven_m, self._last_xy = 0.0, None
            self.tracker.reset()
            return DriveCommand(0.0, state.delta, brake=True)
        self._count_driven(state)
        self.tracker.v_max = v_max
        command = self.tracker.command(active.gains, state, t)
        if active.ok:
            self._stuck_since = None
            return command
        traj = active.trajectory
        if active.held and traj is not None and t <= traj.times[-1] - self.config.transcription.hold_reserve_s:
            self._stuck_since = None  # still on the last feasible trajectory (_holds)
            return command
        self.tracker.reset()
        if abs(state.v) >= rec.stopped_speed_mps:
            self._stuck_since = None
        elif self._stuck_since is None:
            self._stuck_since = t
        elif (rec.enabled and self.recoveries_in_row < rec.max_attempts and self._field is not None
              and (t - self._stuck_since >= rec.after_s or self._failed_from_rest(active))):
            self._stuck_since = t  # no admissible arc: look again after another after_s
            self._rest_trigger = active.t0_s
            field = self._recovery_field(state)
            planned = None
            if rec.search and self._route is not None:
                planned = plan_manoeuvre(field, state, self._route, rec, self.config.vehicle,
                                         goal_clearance_m=self.config.transcription.obstacle_radius_m)
            if self.recovery.start(field, state, t, self._towards, planned):
                self.recoveries += 1
                self.recoveries_in_row += 1
                move = self.recovery.command(state, t)
                if move is not None:
                    return move
        return DriveCommand(0.0, command.steering_rad, brake=True)

    def _failed_from_rest(self, active: CycleResult) -> bool:
        """The active cycle, planned from standstill, failed, and has not started a manoeuvre yet
        (RecoveryConfig.on_rest_failure, off by default: measured worse, docs/results.md)."""
        return (self.config.recovery.on_rest_failure and active.from_rest
                and active.t0_s != self._rest_trigger)

    def _count_driven(self, state: State) -> None:
        """Distance driven on plans since the last manoeuvre; past ``RecoveryConfig.reset_after_m``
        the manoeuvres before it stop counting towards ``max_attempts``: the car drove out of
        where it was stuck, and the next stop is a new one (a dead end further on)."""
        xy = (state.x, state.y)
        if self._last_xy is not None and abs(state.v) >= self.config.recovery.stopped_speed_mps:  # no jitter at rest
            self._driven_m += math.hypot(xy[0] - self._last_xy[0], xy[1] - self._last_xy[1])
        self._last_xy = xy
        reset = self.config.recovery.reset_after_m
        if reset > 0.0 and self._driven_m >= reset:
            self.recoveries_in_row = 0

    def _recovery_field(self, state: State) -> DistanceField:
        """Clearance for choosing manoeuvres: the latest planning map around the car with unknown
        space as an obstacle. Planning counts unknown as free (the paper's optimism); a slow
        manoeuvre, often in reverse, into space nobody has seen is not worth that risk.

        The car's own footprint, grown by ``RecoveryConfig.margin_m``, counts as free where the
        map does not know it: the car stands there, and the camera never sees the cells under
        it. Without that the car's own clearance read 0, every arc passed the "no closer than
        it already is" test, and the manoeuvre chosen at a trial's start reversed into a wall the
        look-around had mapped; the arc was then refused on the planning map, five times, and the
        car never moved (3 of the 16 failed development routes without prediction, 3 m/s;
        docs/results.md)."""
        r = self.config.recovery.window_m
        return self._seen_field(np.array([state.x - r, state.y - r]), np.array([state.x + r, state.y + r]),
                                standing=state)

    def _seen_field(self, lo: np.ndarray, hi: np.ndarray, standing: State | None = None) -> DistanceField:
        """The latest planning map's clearance between corners lo and hi [m], unknown space an
        obstacle, except the unknown cells under the footprint at ``standing`` (grown by
        ``RecoveryConfig.margin_m``) when given."""
        assert self._field is not None
        if self._map is None:
            return self._field
        grid = crop_grid(self._map, lo, hi)
        if standing is not None:
            grid = free_under_footprint(grid, standing, self.config.vehicle, self.config.recovery.margin_m)
        return build_clearance(grid, ClearanceConfig(unknown_is_free=False))


def state_xy(state: State) -> np.ndarray:
    """(2,) position of a state [m]."""
    return np.array([state.x, state.y])


_SOLVERS: dict[tuple[object, object], DirectTranscription] = {}


def solver_for(config: StackConfig) -> DirectTranscription:
    """The DT solver for this config, built once per process: building it (CasADi code
    generation) costs far more than a solve, and trials in a batch share configs."""
    key = (config.transcription, config.vehicle)
    if key not in _SOLVERS:
        _SOLVERS[key] = DirectTranscription(config.transcription, config.vehicle)
    return _SOLVERS[key]
