"""The hardware trial: the autonomy loop on the real car, in wall-clock time.

Threads (the loop's state is owned by the tracking thread; the others hand over values):

- tracking (the caller's thread, 50 Hz): pose from the MapSource, wheel speed and steering from
  the vehicle, ControlCycle.track along the active gains -> CommandMux (autonomy) -> vehicle;
  kicks the watchdog; applies Controls (abort, end, v_max, goal); checks the outcome.
- planning (5 Hz, ``LoopConfig.control_interval_s``): on each new map the prediction step
  (make_predictor's MapPredictor) builds the planning map; ControlCycle.run plans from the
  latest state; a result with gains becomes the active plan at once (real latency is real here).
- the watchdog (SafetyConfig.watchdog_period_s): brakes through the mux when the tracking
  thread stalls or the VESC link fails, and mirrors Controls.estop into the e-stop latch.

Outcomes: ``aborted`` (Controls.abort), ``error`` (watchdog trip, lost mapper, a stage raised),
``timeout`` and ``planner_failure`` as in simulation are set automatically. Otherwise the trial
ends when the mapper's odometry puts the car within the goal tolerance or the operator ends it
(HardwareControls.end); its outcome is then None: success or collision is the operator's call,
recorded by the server. The car is braked whenever the trial ends.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numpy as np

from stack.core import OCCUPIED, ConfigError, DriveCommand, OccupancyGrid, State
from stack.core.config import SafetyConfig, StackConfig
from stack.core.interfaces import MapPredictor, MapSource, StampedMap
from stack.runtime.control_cycle import ControlCycle, CycleResult
from stack.runtime.loop import Controls, LiveStatus
from stack.runtime.outcome import Outcome, TrialMetrics
from stack.runtime.telemetry import TelemetryWriter, encode_grid
from stack.vehicle.interface import Vehicle
from stack.vehicle.safety import CommandMux, LinkMonitor, Source, Watchdog

log = logging.getLogger(__name__)


class HardwareControls(Controls):
    """Controls plus ``end``: the operator ends the trial normally (and then judges its outcome)."""

    def __init__(self) -> None:
        super().__init__()
        self.end = False


@dataclass(frozen=True, slots=True)
class HardwareTrialSpec:
    """One trial on the car: a goal in the mapper's fixed frame and the trial's settings."""

    goal_xy: tuple[float, float]  # [m], in BridgeConfig.frame_id
    v_max: float = 3.0  # [m/s]
    prediction: str = "none"  # "none", "zero-shot" or a model id (no ground truth on the car)
    seed: int = 0  # planner randomness
    timeout_s: float = 60.0  # wall clock
    name: str = ""

    def __post_init__(self) -> None:
        if len(self.goal_xy) != 2 or not all(math.isfinite(g) for g in self.goal_xy):
            raise ConfigError(f"goal_xy must be two finite numbers, got {self.goal_xy!r}")
        if not 0 < self.v_max <= 20:
            raise ConfigError(f"v_max must be in (0, 20] m/s, got {self.v_max}")
        if not self.timeout_s > 0:
            raise ConfigError(f"timeout_s must be > 0, got {self.timeout_s}")
        if self.prediction in ("oracle", "known-map"):
            raise ConfigError(f"prediction {self.prediction!r} needs the ground truth, which the car lacks")


@dataclass(frozen=True, slots=True)
class HardwareTrialResult:
    """How a hardware trial ended. ``outcome`` None: for the operator to judge (success, collision)."""

    outcome: Outcome | None
    goal_reached: bool  # the mapper's odometry put the car within the goal tolerance
    metrics: TrialMetrics  # min_clearance_m is measured on the observed map, not a ground truth
    model: str
    log_path: str | None
    message: str = ""

    def summary(self) -> dict[str, object]:
        m = self.metrics
        return {"outcome": self.outcome.value if self.outcome is not None else None,
                "goal_reached": self.goal_reached, "time_to_goal_s": m.time_to_goal_s,
                "path_length_m": round(m.path_length_m, 3), "max_speed_mps": round(m.max_speed_mps, 3),
                "mean_speed_mps": round(m.mean_speed_mps, 3), "min_clearance_m": round(m.min_clearance_m, 3),
                "duration_s": round(m.duration_s, 3), "replans": m.replans, "plan_failures": m.plan_failures,
                "mean_tracking_error_m": round(m.mean_tracking_error_m, 3),
                "max_tracking_error_m": round(m.max_tracking_error_m, 3),
                "model": self.model, "log_path": self.log_path, "message": self.message}


class HardwareLoop:
    """One trial on the car; ``run()`` blocks until it ends and leaves the car braked."""

    def __init__(self, spec: HardwareTrialSpec, *, vehicle: Vehicle, map_source: MapSource,
                 predictor: MapPredictor, config: StackConfig, safety: SafetyConfig,
                 telemetry: TelemetryWriter | None = None, controls: Controls | None = None,
                 observer: Callable[[LiveStatus], None] | None = None) -> None:
        self.spec, self.cfg, self.safety = spec, config, safety
        self.vehicle, self.source, self.predictor = vehicle, map_source, predictor
        self.telemetry, self.observer = telemetry, observer
        self.controls = controls or HardwareControls()
        self.v_max, self.goal_xy = spec.v_max, spec.goal_xy
        self.mux = CommandMux(vehicle, spec.v_max, config.vehicle.v_reverse_max)
        link = cast(LinkMonitor, vehicle) if hasattr(vehicle, "link_fault") else None
        self.watchdog = Watchdog(self.mux, safety, link=link, estop_flag=lambda: bool(self.controls.estop))
        self.cycle = ControlCycle(config, np.random.default_rng(spec.seed))
        self._lock = threading.Lock()
        self._active: CycleResult | None = None
        self._latest: CycleResult | None = None
        self._planning: OccupancyGrid | None = None
        self._observed: StampedMap | None = None
        self._plan_ok_at: float | None = None
        self._planner_error: str | None = None
        self._stop = threading.Event()
        self._t0 = 0.0
        self._replans = self._plan_failures = 0
        self._dist = self._speed_sum = self._max_speed = 0.0
        self._samples = 0
        self._min_clear = math.inf
        self._last_xy: tuple[float, float] | None = None
        self._time_to_goal: float | None = None
        self._pose_rows: list[list[float]] = []
        self._track_err_sum = self._track_err_max = 0.0
        self._track_err_n = 0

    # ------------------------------------------------------------------ the loop

    def run(self) -> HardwareTrialResult:
        self._t0 = time.monotonic()
        goal_reached, outcome, message = False, None, ""
        self.watchdog.start()
        planner = threading.Thread(target=self._plan_loop, name="planner", daemon=True)
        planner.start()
        try:
            outcome, message, goal_reached = self._track_loop()
        except Exception:
            outcome, message = Outcome.ERROR, traceback.format_exc()
            log.error("hardware trial error:\n%s", message)
        finally:
            self._stop.set()
            self.mux.submit(Source.AUTONOMY, DriveCommand(0.0, self.mux.output.steering_rad, brake=True))
            self.watchdog.disarm()
            planner.join(timeout=5.0)
            self.watchdog.stop()
            self.mux.engage(Source.SAFETY, "trial ended")
        result = HardwareTrialResult(outcome, goal_reached, self._metrics(), self.predictor.name,
                                     str(self.telemetry.path) if self.telemetry else None, message)
        if self.telemetry is not None:
            self._flush_poses()
            self.telemetry.write("result", self._now(), **result.summary())
            self.telemetry.flush()
        return result

    def _now(self) -> float:
        return time.monotonic() - self._t0

    def _track_loop(self) -> tuple[Outcome | None, str, bool]:
        period = 1.0 / self.cfg.tvlqr.rate_hz
        loop, safety, c = self.cfg.loop, self.safety, self.controls
        next_tick = time.monotonic()
        last_pose_at = time.monotonic()
        manoeuvre_at = 0.0  # loop time of the latest tick spent in a recovery manoeuvre
        while True:
            t = self._now()
            if c.abort:
                return Outcome.ABORTED, "aborted by request", False
            if getattr(c, "end", False):
                return None, "ended by the operator", False
            if self.watchdog.tripped:
                return Outcome.ERROR, f"watchdog: {self.watchdog.reason}", False
            if self._planner_error is not None:
                return Outcome.ERROR, self._planner_error, False
            self._apply_controls()
            odo = self.source.odometry()
            now = time.monotonic()
            fresh = odo is not None and now - odo.stamp_s <= safety.pose_timeout_s
            if fresh:
                last_pose_at = now
            elif now - last_pose_at > safety.mapper_lost_s:
                return Outcome.ERROR, f"no pose from the mapper for {safety.mapper_lost_s:g} s", False
            state = self._state(odo) if fresh and odo is not None else None
            with self._lock:
                active = self._active
            held = self.mux.estopped or self.mux.engaged(Source.SAFETY)
            if state is None or active is None or held:
                self.cycle.tracker.reset()
                cmd = DriveCommand(0.0, self.mux.output.steering_rad, brake=True)
            else:
                cmd = self.cycle.track(active, state, t, self.v_max)
            sent = self.mux.submit(Source.AUTONOMY, cmd)
            self.watchdog.kick()
            if state is not None:
                self._sample(t, state, sent)
                self._sample_tracking(t, state, active)
                if math.hypot(state.x - self.goal_xy[0], state.y - self.goal_xy[1]) <= loop.goal_tolerance_m:
                    self._time_to_goal = t
                    return None, "goal reached by odometry", True
            if t >= self.spec.timeout_s:
                return Outcome.TIMEOUT, f"goal not reached within {self.spec.timeout_s:g} s", False
            if self.cycle.recovery.active:
                manoeuvre_at = t  # the planner gets its full time after a manoeuvre, as in simulation
            ok_at = max(self._plan_ok_at if self._plan_ok_at is not None else 0.0, manoeuvre_at)
            if t - ok_at >= loop.planner_failure_s and (state is None or abs(state.v) < 0.1) and self._replans:
                return Outcome.PLANNER_FAILURE, f"no feasible plan for {loop.planner_failure_s:g} s", False
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_tick = time.monotonic()  # late: do not try to catch up with a burst

    def _plan_loop(self) -> None:
        dt = self.cfg.loop.control_interval_s
        next_t = time.monotonic()
        last_seq = -1
        try:
            while not self._stop.is_set():
                odo, stamped = self.source.odometry(), self.source.latest_map()
                fresh = odo is not None and time.monotonic() - odo.stamp_s <= self.safety.pose_timeout_s
                if fresh and stamped is not None and odo is not None:
                    if stamped.seq != last_seq:
                        t0 = time.perf_counter()
                        prediction = self.predictor.predict(stamped.grid, odo.pose_world)
                        self._planning, self._observed, last_seq = prediction.planning_map, stamped, stamped.seq
                        self._log_map(stamped, prediction.planning_map, time.perf_counter() - t0)
                    t = self._now()
                    result = self.cycle.run(self._planning, self._state(odo), self.goal_xy, self.v_max, t)
                    self._record_cycle(result)
                    self._publish(t, odo)
                next_t += dt
                self._stop.wait(max(next_t - time.monotonic(), 0.0))
        except Exception:
            self._planner_error = "planning raised:\n" + traceback.format_exc()
            log.error("%s", self._planner_error)

    # ------------------------------------------------------------------ helpers

    def _state(self, odo) -> State:
        car = self.vehicle.state()  # wheel speed and the steering angle from the car
        p = odo.pose_world
        return State(p.x, p.y, car.v, p.yaw, car.delta)

    def _apply_controls(self) -> None:
        c = self.controls
        if c.v_max is not None:
            self.v_max, c.v_max = float(c.v_max), None
            self.mux.v_max = self.v_max
            self._event("v_max", v_max=self.v_max)
        if c.goal_xy is not None:
            self.goal_xy, c.goal_xy = (float(c.goal_xy[0]), float(c.goal_xy[1])), None
            self._event("goal", goal=list(self.goal_xy))

    def _record_cycle(self, result: CycleResult) -> None:
        with self._lock:
            if result.gains is not None:
                self._active = result
            self._latest = result
        self._replans += 1
        if result.ok:
            self._plan_ok_at = result.t0_s
        else:
            self._plan_failures += 1
        if self.telemetry is not None:
            self.telemetry.write("plan", result.t0_s, **result.log_fields())

    def _log_map(self, stamped: StampedMap, planning: OccupancyGrid, predict_s: float) -> None:
        if self.telemetry is None:
            return
        t = self._now()
        self.telemetry.write("map", t, grid=encode_grid(stamped.grid), stamp=stamped.stamp_s,
                             predict_ms=round(predict_s * 1e3, 3))
        if planning is not stamped.grid:
            self.telemetry.write("prediction", t, grid=encode_grid(planning))

    def _event(self, what: str, **fields: object) -> None:
        if self.telemetry is not None:
            self.telemetry.write("event", self._now(), what=what, **fields)

    def _publish(self, t: float, odo) -> None:
        if self.observer is None:
            return
        p = odo.pose_world
        with self._lock:
            latest = self._latest
        self.observer(LiveStatus(
            t_s=t, pose=p, speed_mps=self.vehicle.state().v, v_max=self.v_max, goal_xy=self.goal_xy,
            distance_to_goal_m=math.hypot(p.x - self.goal_xy[0], p.y - self.goal_xy[1]),
            observed_map=self._observed.grid if self._observed is not None else None,
            planning_map=self._planning, cycle=latest,
            stage_ms={k: 1e3 * v for k, v in (latest.stage_s.items() if latest is not None else ())}))

    def _sample(self, t: float, state: State, sent: DriveCommand) -> None:
        if self._last_xy is not None:
            self._dist += math.hypot(state.x - self._last_xy[0], state.y - self._last_xy[1])
        self._last_xy = (state.x, state.y)
        self._samples += 1
        self._speed_sum += state.v
        self._max_speed = max(self._max_speed, state.v)
        if self._samples % 10 == 0 and self._observed is not None:
            self._min_clear = min(self._min_clear, _clearance(self._observed.grid, state, self.cfg))
        if self.telemetry is not None:
            self._pose_rows.append([round(t, 3), round(state.x, 3), round(state.y, 3), round(state.theta, 4),
                                    round(state.v, 3), round(state.delta, 4), round(sent.speed_mps, 3),
                                    round(sent.steering_rad, 4), int(sent.brake)])
            if len(self._pose_rows) >= 10:
                self._flush_poses()

    def _sample_tracking(self, t: float, state: State, active: CycleResult | None) -> None:
        """Position error of the mapper's pose to the active reference at time t."""
        gains = active.gains if active is not None else None
        if active is None or gains is None or not active.ok or t > gains.times[-1]:
            return
        j = max(int(np.searchsorted(gains.times, t, side="right")) - 1, 0)
        err = math.hypot(state.x - gains.x_ref[j, 0], state.y - gains.x_ref[j, 1])
        self._track_err_sum += err
        self._track_err_n += 1
        self._track_err_max = max(self._track_err_max, err)

    def _flush_poses(self) -> None:
        if self.telemetry is not None and self._pose_rows:
            self.telemetry.write("poses", self._pose_rows[0][0], rows=self._pose_rows)
            self.telemetry.flush()
            self._pose_rows = []

    def _metrics(self) -> TrialMetrics:
        duration = self._now()
        return TrialMetrics(
            time_to_goal_s=self._time_to_goal, duration_s=duration, path_length_m=self._dist,
            max_speed_mps=self._max_speed, mean_speed_mps=self._speed_sum / max(self._samples, 1),
            min_clearance_m=self._min_clear if math.isfinite(self._min_clear) else 0.0,
            replans=self._replans, plan_failures=self._plan_failures, unknown_share=0.0, predicted_share=0.0,
            wall_time_s=duration, mean_tracking_error_m=self._track_err_sum / max(self._track_err_n, 1),
            max_tracking_error_m=self._track_err_max, recoveries=self.cycle.recoveries)


def _clearance(grid: OccupancyGrid, state: State, cfg: StackConfig, window_m: float = 3.0) -> float:
    """Distance from the car's centre to the nearest occupied cell of the observed map within
    ``window_m``, less half the car's width [m] (window_m when nothing is that close)."""
    h = window_m
    corners = np.array([[state.x - h, state.y - h], [state.x + h, state.y + h]])
    rows_c, cols_c = grid.world_to_cell(corners)  # the mapper's grids are axis-aligned
    r0, r1 = max(int(rows_c.min()), 0), min(int(rows_c.max()) + 1, grid.height)
    c0, c1 = max(int(cols_c.min()), 0), min(int(cols_c.max()) + 1, grid.width)
    rows, cols = np.nonzero(grid.data[r0:r1, c0:c1] == OCCUPIED)
    if len(rows) == 0:
        return window_m
    xy = grid.cell_to_world(rows + r0, cols + c0)
    d = float(np.min(np.hypot(xy[:, 0] - state.x, xy[:, 1] - state.y)))
    return max(min(d, window_m) - 0.5 * cfg.vehicle.width_m, 0.0)

