"""The autonomy loop: one loop for the simulated car and the real one (DESIGN.md, 'Pipeline').

Stages and rates as in the paper (Katyal et al., Sec. IV-B-3; maps arrive at ~3 Hz there, at the
mapper's rate here: MapperConfig.rate_hz, 15 Hz in simulation) and are predicted on (MapPredictor,
at most at PredictionConfig.rate_hz) into the planning map; every control interval (0.2 s) the
ControlCycle replans from the latest state on the latest planning map; the tracker follows the
active TVLQR gains at 50 Hz. A stage's output is used only from the moment the real system would
have it: hiding that latency would hide the paper's effect (at 4 m/s the car moves 0.8 m per
interval). The replan / track / controls / planner-failure / goal / timeout logic is written once,
here; what differs between the simulator and the car comes in through two seams:

- the **clock** (timebase and executor): ``SimClock`` (stack/runtime/simulated.py) steps the
  physics to the next event and runs prediction and planning synchronously, using each result
  from t + its latency (LatencyRecorder: measured compute time x ``compute_scale``, or fixed
  budgets, ``LoopConfig.latency``); ``WallClock`` (stack/runtime/onboard.py) sleeps to the next
  50 Hz tick and runs prediction and planning on a background thread, using each result as soon
  as it is ready (real latency is real), and writes telemetry off the 50 Hz thread.
- the **platform**: where maps and poses come from (simulated sensing: depth camera, gradient
  filter, OccupancyMapper, odometry; or the external mapper's MapSource), the vehicle (SimVehicle;
  VescVehicle behind the CommandMux and the Watchdog), safety (brake while ``Controls.estop``; the
  mux's e-stop latch and safety source), and the outcome checks that need the ground truth
  (collision and clearance in simulation; on the car the operator judges success or collision,
  so a trial that ends normally has outcome None).

Telemetry, metrics and LiveStatus publishing are one TrialRecorder's (stack/runtime/recorder.py).
"""

from __future__ import annotations

import functools
import logging
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Generic, Protocol, TypeVar

import numpy as np

from stack.core import OCCUPIED, UNKNOWN, DriveCommand, OccupancyGrid, Pose2D, State
from stack.core.config import StackConfig
from stack.core.interfaces import MapPredictor
from stack.planning.planner import PlanStatus
from stack.prediction.postprocess import merge
from stack.runtime.control_cycle import ControlCycle, CycleResult
from stack.runtime.latency import LatencyRecorder
from stack.runtime.outcome import INTERRUPTED_MESSAGE, FailureReason, Outcome, TrialMetrics
from stack.runtime.recorder import BRAKE, LiveStatus, MapUpdate, TrialRecorder

__all__ = ["AutonomyLoop", "Clock", "Controls", "Ending", "LiveStatus", "MapUpdate", "Platform", "Sighting",
           "Stage"]

log = logging.getLogger(__name__)

EPS_S = 1e-9  # an event due within this of now is due now
STUCK_WINDOW_S = 10.0  # a timeout is "stuck" when the car moved less than STUCK_DISTANCE_M in this
STUCK_DISTANCE_M = 1.0


class Controls:
    """Commands other threads give a running loop (plain attribute writes, atomic under the GIL).

    ``estop``: the car brakes and stays braked while it is set (latched by whoever sets it); in
    simulation the tracking tick (50 Hz) reads it, on the car the watchdog mirrors it into the
    mux's e-stop latch (SafetyConfig.watchdog_period_s). ``abort`` ends the trial as aborted.
    ``end`` ends it normally: on the car the operator then judges its outcome (None); a simulated
    trial ends as aborted. Both are read at every replan and tracking tick. ``v_max`` and
    ``goal_xy`` are taken at the next replan and cleared; ``goal_yaw`` (None: no heading) goes with
    ``goal_xy``. The planner plans to the goal's position, as the paper's (Sec. IV): the heading is
    the operator's intent, logged and drawn (an rviz-style 2D goal pose), not planned for.

    ``brake_now`` is set by a platform that can brake from any thread at once, between ticks
    (SimPlatform.brake_now: the simulated car, whose next physics step then brakes); the server's
    worker calls it when the e-stop engages, so the brake does not wait for the replan in progress.
    """

    def __init__(self) -> None:
        self.abort = False
        self.interrupt = False
        self.estop = False
        self.end = False
        self.v_max: float | None = None
        self.goal_xy: tuple[float, float] | None = None
        self.goal_yaw: float | None = None
        self.brake_now: Callable[[], tuple[float, float]] | None = None


@dataclass(frozen=True, slots=True)
class Ending:
    """How the loop ended. ``outcome`` None: for the operator to judge (the real car)."""

    outcome: Outcome | None
    message: str = ""
    time_to_goal_s: float | None = None  # set when the goal was reached
    reason: FailureReason | None = None  # why it did not succeed (None: success, or for the operator)


@dataclass(frozen=True, slots=True)
class Sighting:
    """A new observed map from the platform's sensing, to be predicted on."""

    grid: OccupancyGrid  # the observed map, in the frame poses are given in
    pose_world: Pose2D  # the car's estimated pose when it arrived (the prediction's window centre)
    stamp_s: float  # when it was made: the publish time, or the external mapper's header stamp [s]
    available_s: float  # loop time from which it exists for the loop (after the mapping latency) [s]


class _Timed(Protocol):
    @property
    def compute_s(self) -> float: ...


T = TypeVar("T", bound=_Timed)


class Stage(Protocol[T]):
    """Where a stage's work runs and when its output becomes usable (the clock's executor)."""

    def submit(self, t: float, work: Callable[[], T | None], done: Callable[[T], None] | None = None) -> None:
        """Run ``work`` for loop time ``t``; ``done`` gets its output on the loop's thread once it exists."""
        ...

    def ready(self, t: float) -> list[T]:
        """The outputs usable from loop time ``t`` on, oldest first (each is returned once)."""
        ...

    def next_s(self) -> float:
        """When the next output becomes usable (inf: unknown or none pending)."""
        ...


class Clock(Protocol):
    """The timebase and executor of the loop (SimClock, WallClock)."""

    pace: float  # simulated seconds per wall second (0: as fast as the CPU allows)

    def start(self) -> None: ...

    def now(self) -> float:
        """Loop time since start [s]."""
        ...

    def stage(self, name: str, budget_s: float, latency: LatencyRecorder) -> Stage[Any]:
        """An executor for stage ``name`` (its latency budget and where its compute times go)."""
        ...

    def post(self, work: Callable[[], None]) -> None:
        """Run output work (telemetry, observer) in order, off the control path where there is one."""
        ...

    def advance(self, t_next: float) -> None:
        """Let time pass until loop time ``t_next`` (at least one physics step in simulation)."""
        ...

    def close(self) -> None: ...


class _Summarised(Protocol):
    def summary(self) -> dict[str, object]: ...


R = TypeVar("R", bound=_Summarised, covariant=True)


class Platform(Protocol[R]):
    """Sensing, vehicle, safety and the truth checks of one kind of car (SimPlatform, CarPlatform)."""

    def start(self) -> None: ...

    def close(self) -> None:
        """The trial ended: leave the car braked."""
        ...

    def sense(self, t: float) -> Sighting | None:
        """Sensing due at loop time ``t``; a new observed map, if one came."""
        ...

    def next_event_s(self) -> float:
        """Loop time of the next sensing event (inf: sensing runs by itself)."""
        ...

    def state(self, t: float) -> State | None:
        """The controller's view of the car at ``t`` (estimated pose, wheel speed, steering); None while stale."""
        ...

    def truth(self) -> State | None:
        """What metrics and the goal check measure: the simulator's ground truth; on the car the estimate."""
        ...

    def clearance_m(self, truth: State, observed: OccupancyGrid | None) -> float | None:
        """The car's clearance to obstacles now, if measured this tick [m]."""
        ...

    def held(self) -> bool:
        """Whether safety holds the car braked (e-stop, watchdog)."""
        ...

    def send(self, command: DriveCommand, v_max: float) -> DriveCommand:
        """Command the car (capped at ``v_max``); returns what the car was sent."""
        ...

    def check(self, t: float) -> Ending | None:
        """An ending the platform sees (collision; watchdog trip, lost mapper), or None."""
        ...

    def judge(self, goal_reached: bool, t: float) -> Ending:
        """The ending of a trial that ended normally: at the goal, or ended by the operator."""
        ...

    def result(self, ending: Ending, metrics: TrialMetrics, model: str, log_path: str | None) -> R:
        """The trial's result as its entry point reports it (TrialResult, HardwareTrialResult)."""
        ...


class AutonomyLoop(Generic[R]):
    """One trial: maps -> prediction -> planning -> tracking -> vehicle, until an ending."""

    def __init__(self, platform: Platform[R], clock: Clock, recorder: TrialRecorder, *, predictor: MapPredictor,
                 config: StackConfig, planner_rng: np.random.Generator, v_max: float,
                 goal_xy: tuple[float, float], timeout_s: float, controls: Controls) -> None:
        self.platform, self.clock, self.recorder = platform, clock, recorder
        self.predictor, self.cfg, self.controls = predictor, config, controls
        self.goal_yaw: float | None = None  # an operator's goal heading (Controls.goal_yaw)
        self.v_max, self.goal_xy, self.timeout_s = v_max, goal_xy, timeout_s
        self.cycle = ControlCycle(config, planner_rng)
        loop = config.loop
        self.maps: Stage[MapUpdate] = clock.stage("predict", loop.predict_budget_s, recorder.latency)
        self.plans: Stage[CycleResult] = clock.stage("plan_cycle", loop.plan_budget_s, recorder.latency)
        self.observed: OccupancyGrid | None = None  # the latest map the planner has
        self.planning: OccupancyGrid | None = None  # ... and its planning map (after prediction)
        self.active: CycleResult | None = None  # the plan being tracked
        self.command = BRAKE  # the latest command sent to the car
        self._no_plan_since: float | None = 0.0  # no usable plan since then (None: there is one)
        self._last_plan: CycleResult | None = None  # the latest cycle whose output the loop used
        self._trace: list[tuple[float, float, float]] = []  # (t, x, y) once a second: stuck or slow
        self._estop_logged = False  # the e-stop state the log last recorded (an event at each change)
        self._plan_failing = False  # the latest plan failed (an event when plans start failing)
        self._window: OccupancyGrid | None = None  # the latest predicted window ...
        self._window_stamp = -math.inf  # ... and the stamp of the map it was predicted on

    def run(self) -> R:
        """Run until an ending; errors of a stage end the trial as error (traceback in the message)."""
        wall0 = time.perf_counter()
        self.clock.start()
        try:
            try:
                self.platform.start()
                ending = self._run()
            except Exception:
                ending = Ending(Outcome.ERROR, traceback.format_exc(), reason=FailureReason.STAGE_ERROR)
                log.error("trial error:\n%s", ending.message)
            finally:
                self.platform.close()
            metrics = self.recorder.metrics(duration_s=self.clock.now(), wall_s=time.perf_counter() - wall0,
                                            recoveries=self.cycle.recoveries, time_to_goal_s=ending.time_to_goal_s)
            result = self.platform.result(ending, metrics, self.predictor.name, self.recorder.log_path)
            self.recorder.event(self.clock.now(), "outcome", outcome=None if ending.outcome is None
                                else ending.outcome.value, reason=None if ending.reason is None
                                else ending.reason.value, message=ending.message[:300])
            self.recorder.result(self.clock.now(), result.summary())
        finally:
            self.clock.close()
        return result

    def _run(self) -> Ending:
        loop = self.cfg.loop
        track_dt, plan_dt = 1.0 / self.cfg.tvlqr.rate_hz, loop.control_interval_s
        wall_deadline = (time.perf_counter() + 60.0
                         + loop.wall_timeout_factor * self.timeout_s / min(self.clock.pace or 1.0, 1.0))
        t_plan = t_track = 0.0
        while True:
            t = self.clock.now()
            # ----- sensing, mapping and prediction (at the mapper's rate)
            sighting = self.platform.sense(t)
            if sighting is not None:
                self.maps.submit(sighting.available_s, functools.partial(self._predict, sighting))
            for update in self.maps.ready(t):
                self.observed, self.planning = update.observed, update.planning
                self.recorder.map(t, update)
            # ----- replanning (5 Hz)
            if t >= t_plan - EPS_S:
                t_plan = max(t_plan + plan_dt, t)  # late (the car): no burst of catch-up ticks
                self._apply_controls(t)
                if (ending := self._requested(t)) is not None:
                    return ending
                self._replan(t)
                self._publish(t)
            for plan in self.plans.ready(t):
                self._last_plan = plan
                self._log_plan_state(t, plan)
                if plan.gains is not None:  # a new plan, or the braking fallback of a failed one
                    self.active = plan
                if plan.ok:
                    self._no_plan_since = None
                elif self._no_plan_since is None:
                    self._no_plan_since = t
            # ----- tracking (50 Hz)
            if t >= t_track - EPS_S:
                t_track = max(t_track + track_dt, t)
                if (ending := self._requested(t)) is not None:
                    return ending
                self._track(t)
            # ----- outcome checks
            if (ending := self._check(t, wall_deadline)) is not None:
                return ending
            self.clock.advance(min(self.platform.next_event_s(), t_plan, t_track, self.maps.next_s(),
                                   self.plans.next_s()))

    # ------------------------------------------------------------------ the stages

    def _predict(self, sighting: Sighting) -> MapUpdate:
        """The planning map of a new map: predicted on at most at PredictionConfig.rate_hz; a map in
        between is merged with the latest predicted window (the predictors' own merge rule). A map
        from 90 % of the period on is predicted on: a real mapper's stamps jitter, and a 3 Hz map
        0.33 s after the last must not wait for the next."""
        t0 = time.perf_counter()
        if (self._window is not None
                and sighting.stamp_s - self._window_stamp < 0.9 / self.cfg.prediction.rate_hz):
            planning = merge(sighting.grid, self._window)
        else:
            prediction = self.predictor.predict(sighting.grid, sighting.pose_world)
            planning = prediction.planning_map
            if prediction.predicted_window is not None:
                self._window, self._window_stamp = prediction.predicted_window, sighting.stamp_s
        return MapUpdate(sighting.grid, planning, sighting.stamp_s, time.perf_counter() - t0)

    def _replan(self, t: float) -> None:
        """Plan on the latest planning map (none yet: no plan) from the state when the planner starts."""
        observed, planning, goal_xy, v_max = self.observed, self.planning, self.goal_xy, self.v_max
        if planning is None:
            return

        def work() -> CycleResult | None:
            t0 = self.clock.now()
            state = self.platform.state(t0)
            return None if state is None else self.cycle.run(planning, state, goal_xy, v_max, t0)

        self.plans.submit(t, work, lambda result: self.recorder.cycle(result, observed, planning))

    def _track(self, t: float) -> None:
        """One 50 Hz tick: the command along the active gains (a brake without them), sent; metrics."""
        state = self.platform.state(t)
        truth = self.platform.truth()
        if self.controls.estop != self._estop_logged:  # the operator's timeline: every engage and clear
            self._estop_logged = self.controls.estop
            self.recorder.event(t, "estop" if self._estop_logged else "estop_clear",
                                speed_mps=None if truth is None else round(truth.v, 3))
        if self.platform.held() or state is None or self.active is None:
            self.cycle.tracker.reset()
            command = DriveCommand(0.0, self.command.steering_rad, brake=True)
        else:
            recoveries = self.cycle.recoveries
            command = self.cycle.track(self.active, state, t, self.v_max)
            if self.cycle.recoveries != recoveries:
                self.recorder.event(t, "recovery", attempt=self.cycle.recoveries, x=state.x, y=state.y)
            if self.cycle.recovery.active and self._no_plan_since is not None:
                self._no_plan_since = t  # the planner gets its full time after a manoeuvre
            if truth is not None:
                self.recorder.tracking(t, truth, self.active)
        self.command = self.platform.send(command, self.v_max)
        if truth is not None:
            self.recorder.sample(t, truth, self.command, self.platform.clearance_m(truth, self.observed))

    # ------------------------------------------------------------------ controls and endings

    def _log_plan_state(self, t: float, plan: CycleResult) -> None:
        """An event when plans start failing (what failed) and when one succeeds again; not one per
        failed replan, so that a long outage is one marker on the timeline."""
        if plan.ok == (not self._plan_failing):
            return
        self._plan_failing = not plan.ok
        if plan.ok:
            self.recorder.event(t, "plan_ok")
        else:
            self.recorder.event(t, "plan_failure", status=plan.plan.status.value,
                                dt_status=plan.transcription.status.value if plan.transcription else None)

    def _apply_controls(self, t: float) -> None:
        c = self.controls
        if c.v_max is not None:
            self.v_max, c.v_max = float(c.v_max), None
            self.recorder.event(t, "v_max", v_max=self.v_max)
        if c.goal_xy is not None:
            self.goal_xy, c.goal_xy = (float(c.goal_xy[0]), float(c.goal_xy[1])), None
            self.goal_yaw, c.goal_yaw = c.goal_yaw, None
            if self.goal_yaw is None:
                self.recorder.event(t, "goal", goal=list(self.goal_xy))
            else:
                self.recorder.event(t, "goal", goal=list(self.goal_xy), yaw=self.goal_yaw)

    def _requested(self, t: float) -> Ending | None:
        if self.controls.interrupt:
            return Ending(Outcome.INTERRUPTED, INTERRUPTED_MESSAGE, reason=FailureReason.INTERRUPTED)
        if self.controls.abort:
            return Ending(Outcome.ABORTED, "aborted by request", reason=FailureReason.ABORTED)
        if self.controls.end:
            return self.platform.judge(False, t)
        return None

    def _check(self, t: float, wall_deadline: float) -> Ending | None:
        loop = self.cfg.loop
        if (ending := self.platform.check(t)) is not None:
            if ending.outcome is Outcome.COLLISION:
                return replace(ending, reason=self._collision_reason())
            return ending
        truth = self.platform.truth()
        if truth is not None and (not self._trace or t - self._trace[-1][0] >= 1.0):
            self._trace.append((t, truth.x, truth.y))
        if truth is not None and math.hypot(truth.x - self.goal_xy[0],
                                            truth.y - self.goal_xy[1]) <= loop.goal_tolerance_m:
            return self.platform.judge(True, t)
        if t >= self.timeout_s:
            return Ending(Outcome.TIMEOUT, f"goal not reached within {self.timeout_s:g} s",
                          reason=self._timeout_reason(t))
        if (self._no_plan_since is not None and t - self._no_plan_since >= loop.planner_failure_s
                and abs(truth.v if truth is not None else 0.0) < 0.1):
            return Ending(Outcome.PLANNER_FAILURE, f"no feasible plan for {loop.planner_failure_s:g} s",
                          reason=self._planner_failure_reason())
        if time.perf_counter() > wall_deadline:
            return Ending(Outcome.ERROR, "wall-clock deadline exceeded: a stage hangs",
                          reason=FailureReason.WALL_DEADLINE)
        return None

    # ------------------------------------------------------------------ failure reasons

    def _planner_failure_reason(self) -> FailureReason:
        """A blocked goal (no manoeuvre could help), else the last manoeuvre spent, else what the
        latest cycle failed at (RRT or the DT)."""
        last = self._last_plan
        if last is not None and last.plan.status is PlanStatus.GOAL_INVALID:
            return FailureReason.GOAL_BLOCKED
        if self.cfg.recovery.enabled and self.cycle.recoveries_in_row >= self.cfg.recovery.max_attempts:
            return FailureReason.RECOVERY_EXHAUSTED
        if last is None or last.plan.status is PlanStatus.FAILED:
            return FailureReason.NO_PATH
        if last.plan.status is PlanStatus.START_INVALID:
            return FailureReason.START_BLOCKED
        return FailureReason.DT_INFEASIBLE

    def _timeout_reason(self, t: float) -> FailureReason:
        """Stuck: under 1 m moved in the last 10 s (from the once-a-second trace)."""
        recent = [(x, y) for (ts, x, y) in self._trace if ts >= t - STUCK_WINDOW_S]
        if len(recent) >= 2:
            moved = max(math.hypot(x - recent[0][0], y - recent[0][1]) for x, y in recent)
            if moved < STUCK_DISTANCE_M:
                return FailureReason.STUCK_TIMEOUT
        return FailureReason.SLOW_TIMEOUT

    def _collision_reason(self) -> FailureReason:
        """Known wall: the map the car planned on held an occupied cell under or next to its
        footprint (within one obstacle radius of the centre) when it hit; otherwise it was unknown."""
        truth, observed = self.platform.truth(), self.observed
        if truth is None or observed is None:
            return FailureReason.COLLISION_UNKNOWN_WALL
        v = self.cfg.vehicle
        cx = truth.x + v.centre_offset_m * math.cos(truth.theta)
        cy = truth.y + v.centre_offset_m * math.sin(truth.theta)
        r = math.hypot(0.5 * v.length_m, 0.5 * v.width_m) + observed.resolution
        k = np.arange(-r, r + 1e-9, 0.5 * observed.resolution)
        gx, gy = np.meshgrid(cx + k, cy + k)
        inside = (gx - cx) ** 2 + (gy - cy) ** 2 <= r * r
        pts = np.stack([gx[inside], gy[inside]], axis=1)
        hit = observed.values_at(pts, outside=UNKNOWN) == OCCUPIED
        return FailureReason.COLLISION_KNOWN_WALL if bool(hit.any()) else FailureReason.COLLISION_UNKNOWN_WALL

    def _publish(self, t: float) -> None:
        truth = self.platform.truth()
        if truth is not None:
            self.recorder.status(t, truth, v_max=self.v_max, goal_xy=self.goal_xy, goal_yaw=self.goal_yaw,
                                 observed=self.observed,
                                 planning=self.planning, command=self.command)
