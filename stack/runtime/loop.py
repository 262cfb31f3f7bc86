"""The autonomy loop in simulated time with real latencies (DESIGN.md, 'Pipeline').

Events, each on its own clock: physics at ``physics_hz`` (>= 200 Hz), depth frames at the camera
rate, map publication at ~3 Hz, replanning every control interval (0.2 s), tracking at 50 Hz.
A stage's output is used only from the moment the real system would have it: a map published
at t (and its prediction) from t + its compute time, a plan started at t from t + its compute
time — measured here (times ``compute_scale``) or fixed budgets (``LoopConfig.latency``).
Hiding this latency would hide the paper's effect: at 4 m/s the car moves 0.8 m per interval.
"""

from __future__ import annotations

import logging
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from stack.core import UNKNOWN, DriveCommand, OccupancyGrid, OdometryReading, Pose2D, State
from stack.core.config import StackConfig
from stack.core.interfaces import MapPredictor
from stack.perception.depth_filter import filter_depth
from stack.perception.mapper import OccupancyMapper
from stack.runtime.control_cycle import ControlCycle, CycleResult
from stack.runtime.latency import LatencyRecorder
from stack.runtime.outcome import Outcome, TrialMetrics, TrialResult
from stack.runtime.telemetry import TelemetryWriter, encode_grid
from stack.sim.depth_camera import DepthCamera, camera_pose
from stack.sim.odometry import Odometry
from stack.sim.sim_vehicle import SimVehicle
from stack.world.world import World

log = logging.getLogger(__name__)

BRAKE = DriveCommand(0.0, 0.0, brake=True)


@dataclass(frozen=True, slots=True)
class LiveStatus:
    """A snapshot for observers (the server's stream, the viser view), sent every replan."""

    t_s: float
    pose: Pose2D
    speed_mps: float
    v_max: float
    goal_xy: tuple[float, float]
    distance_to_goal_m: float
    observed_map: OccupancyGrid | None  # the latest map the planner has (None before the first)
    planning_map: OccupancyGrid | None
    cycle: CycleResult | None  # the latest replan (RRT path, smoothed path, DT trajectory)
    stage_ms: dict[str, float]  # latest compute time per stage
    steer_rad: float = 0.0  # the car's steering angle delta [rad]
    command: DriveCommand = BRAKE  # the latest 50 Hz command sent to the car


class Controls:
    """Commands other threads give a running loop (plain attribute writes, atomic under the GIL).

    ``estop`` is read at every tracking tick (50 Hz): the car brakes and stays braked while it is
    set (latched by whoever sets it). ``abort`` ends the trial. ``v_max`` and ``goal_xy`` are taken
    at the next replan and cleared.
    """

    def __init__(self) -> None:
        self.abort = False
        self.estop = False
        self.v_max: float | None = None
        self.goal_xy: tuple[float, float] | None = None


class AutonomyLoop:
    """One simulated trial: world, sensors, mapping, prediction, planning, control, physics."""

    def __init__(self, world: World, *, v_max: float, predictor: MapPredictor, config: StackConfig,
                 seed: int, timeout_s: float, telemetry: TelemetryWriter | None = None,
                 controls: Controls | None = None,
                 observer: Callable[[LiveStatus], None] | None = None, pace: float = 0.0) -> None:
        """``pace`` 0 runs as fast as the CPU allows; 1.0 in real time (0.5: half speed)."""
        self.world = world
        self.pace = pace
        self.cfg = config
        self.v_max = v_max
        self.goal_xy = (world.goal.x, world.goal.y)
        self.predictor = predictor
        self.timeout_s = timeout_s
        self.rng = np.random.default_rng(seed)
        self.telemetry = telemetry
        self.controls = controls or Controls()
        self.observer = observer
        loop = config.loop
        self.vehicle = SimVehicle(world.grid, vehicle=config.vehicle, single_track=config.single_track,
                                  physics_hz=loop.physics_hz, pose=world.start)
        self.camera = DepthCamera(world.grid, config.camera)
        self.odometry = Odometry(config.odometry, np.random.default_rng(seed + 1))
        g = world.grid
        corners = g.cell_to_world(np.array([0, g.height - 1]), np.array([0, g.width - 1]))
        x0, y0 = corners.min(axis=0) - config.mapper.margin_m
        x1, y1 = corners.max(axis=0) + config.mapper.margin_m
        self.mapper = OccupancyMapper(config.mapper, bounds_xy=(x0, y0, x1, y1))
        self.cycle = ControlCycle(config, np.random.default_rng(seed + 2))
        self.latency = LatencyRecorder(loop.latency, loop.compute_scale)

    # ------------------------------------------------------------------ the loop

    def run(self) -> TrialResult:
        """Run until success, collision, timeout, planner failure, abort or error."""
        wall0 = time.perf_counter()
        try:
            outcome, message = self._run()
        except Exception:  # a stage raised: the trial ends as error, with the traceback logged
            outcome, message = Outcome.ERROR, traceback.format_exc()
            log.error("trial error:\n%s", message)
        metrics = self._metrics(time.perf_counter() - wall0)
        result = TrialResult(outcome, metrics, self.predictor.name,
                             str(self.telemetry.path) if self.telemetry else None, message)
        if self.telemetry is not None:
            self.telemetry.write("result", self.vehicle.time_s, **result.summary())
            self.telemetry.flush()
        return result

    def _run(self) -> tuple[Outcome, str]:
        cfg, loop = self.cfg, self.cfg.loop
        h = 1.0 / loop.physics_hz
        track_dt = 1.0 / cfg.tvlqr.rate_hz
        cam_dt = 1.0 / cfg.camera.rate_hz
        map_dt = 1.0 / cfg.mapper.rate_hz
        plan_dt = loop.control_interval_s
        wall0 = time.perf_counter()
        wall_deadline = wall0 + loop.wall_timeout_factor * self.timeout_s / min(self.pace or 1.0, 1.0) + 60.0
        t_cam = t_map = t_plan = t_track = 0.0
        pending_maps: list[tuple[float, OccupancyGrid, OccupancyGrid]] = []  # (ready_at, obs, plan)
        pending_plans: list[tuple[float, CycleResult]] = []
        self._observed: OccupancyGrid | None = None
        self._planning: OccupancyGrid | None = None
        self._active: CycleResult | None = None
        self._latest: CycleResult | None = None
        self._odo: OdometryReading | None = None
        self._init_metrics()
        self._initial_scan()
        no_plan_since: float | None = 0.0
        command = self._command = BRAKE
        self.vehicle.send(command)
        while True:
            t = self.vehicle.time_s
            # ----- sensing and mapping
            if t >= t_cam - 1e-9:
                odo = self._odometry(t)
                t0 = time.perf_counter()
                frame = self.camera.render(self.vehicle.pose(), t, self.rng)
                # The mapper places the frame where odometry believes the camera is.
                frame = replace(frame, pose_world=camera_pose(odo.pose_world, cfg.camera))
                t1 = time.perf_counter()
                self.mapper.integrate(filter_depth(frame, cfg.depth_filter))
                self.latency.record("depth_render", t1 - t0)
                self.latency.record("map_integrate", time.perf_counter() - t1)
                t_cam += cam_dt
            if t >= t_map - 1e-9:
                odo_pose = self._odometry(t).pose_world
                t0 = time.perf_counter()
                observed = self.mapper.publish(t)
                t1 = time.perf_counter()
                prediction = self.predictor.predict(observed, odo_pose)
                t2 = time.perf_counter()
                ready = t + self.latency.delay("map_publish", t1 - t0, loop.map_budget_s) \
                    + self.latency.delay("predict", t2 - t1, loop.predict_budget_s)
                pending_maps.append((ready, observed, prediction.planning_map))
                t_map += map_dt
            while pending_maps and pending_maps[0][0] <= t + 1e-9:
                _, self._observed, self._planning = pending_maps.pop(0)
                self._log_map(t)
            # ----- replanning (5 Hz)
            if t >= t_plan - 1e-9:
                t_plan += plan_dt
                self._apply_controls()
                if self.controls.abort:
                    return Outcome.ABORTED, "aborted by request"
                if self._planning is not None:
                    state = self._state_estimate(t)
                    result = self.cycle.run(self._planning, state, self.goal_xy, self.v_max, t)
                    self._record_cycle(result)
                    pending_plans.append((t + self.latency.delay("plan_cycle", result.compute_s,
                                                                 loop.plan_budget_s), result))
                self._publish_status(t)
            while pending_plans and pending_plans[0][0] <= t + 1e-9:
                _, ready = pending_plans.pop(0)
                if ready.gains is not None:  # a new plan, or the braking fallback of a failed one
                    self._active = ready
                if ready.ok:
                    no_plan_since = None
                elif no_plan_since is None:
                    no_plan_since = t
            # ----- tracking (50 Hz)
            if t >= t_track - 1e-9:
                t_track += track_dt
                if self.controls.abort:
                    return Outcome.ABORTED, "aborted by request"
                state = self._state_estimate(t)
                if self.controls.estop or self._active is None:
                    command = BRAKE
                else:
                    recoveries = self.cycle.recoveries
                    command = self.cycle.track(self._active, state, t, self.v_max)
                    if self.cycle.recoveries != recoveries:
                        self._event("recovery", attempt=self.cycle.recoveries, x=state.x, y=state.y)
                    if self.cycle.recovery.active and no_plan_since is not None:
                        no_plan_since = t  # the planner gets its full time after a manoeuvre
                    self._sample_tracking(t)
                self.vehicle.send(command)
                self._command = command
                self._sample_metrics(t, command)
            # ----- outcome checks
            if self.vehicle.collided:
                return Outcome.COLLISION, f"collision at t={self.vehicle.collision_time_s:.2f} s"
            pose = self.vehicle.pose()
            if math.hypot(pose.x - self.goal_xy[0], pose.y - self.goal_xy[1]) <= loop.goal_tolerance_m:
                self._time_to_goal = t
                return Outcome.SUCCESS, ""
            if t >= self.timeout_s:
                return Outcome.TIMEOUT, f"goal not reached within {self.timeout_s:g} s"
            if (no_plan_since is not None and t - no_plan_since >= loop.planner_failure_s
                    and abs(self.vehicle.state().v) < 0.1):
                return Outcome.PLANNER_FAILURE, f"no feasible plan for {loop.planner_failure_s:g} s"
            if time.perf_counter() > wall_deadline:
                return Outcome.ERROR, "wall-clock deadline exceeded: a stage hangs"
            # ----- physics up to the next event
            t_next = min(t_cam, t_map, t_plan, t_track,
                         pending_maps[0][0] if pending_maps else math.inf,
                         pending_plans[0][0] if pending_plans else math.inf)
            self.vehicle.step(max(t_next - t, h))
            if self.pace > 0:  # real-time mode: simulated time never runs ahead of the wall clock
                ahead = self.vehicle.time_s / self.pace - (time.perf_counter() - wall0)
                if ahead > 0:
                    time.sleep(ahead)

    # ------------------------------------------------------------------ helpers

    def _initial_scan(self) -> None:
        """Depth frames all around the start pose before t = 0 (LoopConfig.initial_scan_frames)."""
        n = self.cfg.loop.initial_scan_frames
        p = self.vehicle.pose()
        for k in range(n):
            pose = Pose2D(p.x, p.y, p.yaw + 2.0 * math.pi * k / n)
            frame = self.camera.render(pose, 0.0, self.rng)
            self.mapper.integrate(filter_depth(frame, self.cfg.depth_filter))

    def _odometry(self, t: float) -> OdometryReading:
        """The odometry reading at loop time t, read once however many stages ask at t."""
        if self._odo is None or self._odo.stamp_s != t:
            self._odo = self.odometry.read(self.vehicle.pose(), self.vehicle.state().v,
                                           self.vehicle.yaw_rate, t)
        return self._odo

    def _state_estimate(self, t: float) -> State:
        """The controller's view of the car: odometry pose, wheel speed and the steering angle."""
        odo = self._odometry(t)
        p = odo.pose_world
        return State(p.x, p.y, odo.v, p.yaw, self.vehicle.state().delta)

    def _apply_controls(self) -> None:
        c = self.controls
        if c.v_max is not None:
            self.v_max, c.v_max = c.v_max, None
            self._event("v_max", v_max=self.v_max)
        if c.goal_xy is not None:
            self.goal_xy, c.goal_xy = c.goal_xy, None
            self._event("goal", goal=list(self.goal_xy))

    def _event(self, what: str, **fields: object) -> None:
        if self.telemetry is not None:
            self.telemetry.write("event", self.vehicle.time_s, what=what, **fields)

    def _log_map(self, t: float) -> None:
        if self.telemetry is None or self._observed is None:
            return
        self.telemetry.write("map", t, grid=encode_grid(self._observed))
        if self._planning is not None and self._planning is not self._observed:
            self.telemetry.write("prediction", t, grid=encode_grid(self._planning))

    def _record_cycle(self, result: CycleResult) -> None:
        self._latest = result
        self._replans += 1
        if not result.ok:
            self._plan_failures += 1
        for name, sec in result.stage_s.items():
            self.latency.record(name, sec)
        self.latency.record("plan_cycle", result.compute_s)
        if result.trajectory is not None and self._observed is not None:
            knots = result.trajectory.states[:, :2]
            obs = self._observed.values_at(knots, outside=UNKNOWN)
            self._knots_total += len(knots)
            self._knots_unknown += int(np.count_nonzero(obs == UNKNOWN))
            if self._planning is not None and self._planning is not self._observed:
                plan = self._planning.values_at(knots, outside=UNKNOWN)
                self._knots_predicted += int(np.count_nonzero((obs == UNKNOWN) & (plan != UNKNOWN)))
        if self.telemetry is not None:
            self.telemetry.write("plan", result.t0_s, **result.log_fields())
            self.telemetry.flush()

    def _publish_status(self, t: float) -> None:
        if self.observer is None:
            return
        pose = self.vehicle.pose()
        self.observer(LiveStatus(
            t_s=t, pose=pose, speed_mps=self.vehicle.state().v, v_max=self.v_max, goal_xy=self.goal_xy,
            distance_to_goal_m=math.hypot(pose.x - self.goal_xy[0], pose.y - self.goal_xy[1]),
            observed_map=self._observed, planning_map=self._planning, cycle=self._latest,
            stage_ms={k: 1e3 * v for k, v in self.latency.latest().items()},
            steer_rad=self.vehicle.state().delta, command=self._command))

    # ------------------------------------------------------------------ metrics

    def _init_metrics(self) -> None:
        self._replans = self._plan_failures = 0
        self._knots_total = self._knots_unknown = self._knots_predicted = 0
        self._time_to_goal: float | None = None
        self._dist = 0.0
        self._speed_sum = 0.0
        self._samples = 0
        self._max_speed = 0.0
        self._min_clear = math.inf
        self._last_xy: tuple[float, float] | None = None
        self._pose_buf: list[list[float]] = []
        self._track_err_sum = self._track_err_max = 0.0
        self._track_err_n = 0

    def _sample_metrics(self, t: float, command: DriveCommand) -> None:
        pose = self.vehicle.pose()
        v = self.vehicle.state().v
        if self._last_xy is not None:
            self._dist += math.hypot(pose.x - self._last_xy[0], pose.y - self._last_xy[1])
        self._last_xy = (pose.x, pose.y)
        self._speed_sum += v
        self._samples += 1
        self._max_speed = max(self._max_speed, v)
        self._min_clear = min(self._min_clear, self.vehicle.clearance_m())
        if self.telemetry is not None:
            st = self.vehicle.state()
            self._pose_buf.append([round(t, 3), round(pose.x, 3), round(pose.y, 3), round(pose.yaw, 4),
                                   round(v, 3), round(st.delta, 4), round(command.speed_mps, 3),
                                   round(command.steering_rad, 4), int(command.brake)])
            if len(self._pose_buf) >= 10:
                self._flush_poses()

    def _sample_tracking(self, t: float) -> None:
        """Position error of the true rear axle to the active reference at time t."""
        gains = self._active.gains if self._active is not None else None
        if gains is None or not self._active.ok or t > gains.times[-1]:
            return
        j = max(int(np.searchsorted(gains.times, t, side="right")) - 1, 0)
        pose = self.vehicle.pose()
        err = math.hypot(pose.x - gains.x_ref[j, 0], pose.y - gains.x_ref[j, 1])
        self._track_err_sum += err
        self._track_err_n += 1
        self._track_err_max = max(self._track_err_max, err)

    def _flush_poses(self) -> None:
        if self.telemetry is not None and self._pose_buf:
            self.telemetry.write("poses", self._pose_buf[0][0], rows=self._pose_buf)
            self._pose_buf = []

    def _metrics(self, wall_s: float) -> TrialMetrics:
        self._flush_poses()
        return TrialMetrics(
            time_to_goal_s=self._time_to_goal,
            duration_s=self.vehicle.time_s,
            path_length_m=self._dist,
            max_speed_mps=self._max_speed,
            mean_speed_mps=self._speed_sum / max(self._samples, 1),
            min_clearance_m=self._min_clear if math.isfinite(self._min_clear) else 0.0,
            replans=self._replans,
            plan_failures=self._plan_failures,
            unknown_share=self._knots_unknown / max(self._knots_total, 1),
            predicted_share=self._knots_predicted / max(self._knots_total, 1),
            wall_time_s=wall_s,
            mean_tracking_error_m=self._track_err_sum / max(self._track_err_n, 1),
            max_tracking_error_m=self._track_err_max,
            stage_latency=self.latency.summary(),
            recoveries=self.cycle.recoveries,
        )
