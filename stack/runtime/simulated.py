"""The autonomy loop in simulation: simulated sensing and car (SimPlatform), simulated time (SimClock).

SimPlatform is the simulator behind the loop's platform seam (stack/runtime/loop.py): the depth
camera renders the ground truth where the car is, the gradient filter cleans the frame, the
OccupancyMapper integrates it where odometry believes the camera is and publishes the observed map
at ``MapperConfig.rate_hz`` (15 Hz; the paper's RTAB-Map ~3 Hz); SimVehicle is the car
(single-track physics, footprint collision against the ground truth). Outcomes that need the truth
are judged here: collision, success at the goal, footprint clearance. Randomness: the camera draws
from ``seed``, odometry from ``seed + 1``, the planner from ``seed + 2`` (``simulated_loop``).

SimClock is the loop's timebase: events each on their own clock (physics at ``physics_hz`` >=
200 Hz, depth frames at the camera rate, maps at the mapper's rate, replanning every 0.2 s, tracking 50 Hz); the
physics advances to the next event. A stage runs synchronously and its output is used from
t + its latency: the measured compute time x ``compute_scale``, or a fixed budget
(``LoopConfig.latency``; DESIGN.md, 'Pipeline': a simulator that hides latency hides the
paper's effect). ``pace`` 1.0 keeps simulated time at the wall clock (0 runs as fast as it can).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import replace
from typing import Any, Generic

import numpy as np

from stack.core import DriveCommand, OccupancyGrid, OdometryReading, Pose2D, State
from stack.core.config import StackConfig
from stack.core.interfaces import MapPredictor
from stack.perception.depth_filter import filter_depth
from stack.perception.mapper import OccupancyMapper
from stack.runtime.latency import LatencyRecorder
from stack.runtime.loop import EPS_S, AutonomyLoop, Controls, Ending, Sighting, T
from stack.runtime.outcome import FailureReason, Outcome, TrialMetrics, TrialResult
from stack.runtime.recorder import LiveStatus, TrialRecorder
from stack.runtime.telemetry import TelemetryWriter
from stack.sim.depth_camera import DepthCamera, camera_pose
from stack.sim.odometry import Odometry
from stack.sim.sim_vehicle import SimVehicle
from stack.world.world import World


class SimPlatform:
    """Sensing, car and ground truth of one simulated trial (the loop's Platform)."""

    def __init__(self, world: World, config: StackConfig, seed: int, latency: LatencyRecorder,
                 controls: Controls) -> None:
        self.cfg, self.latency, self.controls = config, latency, controls
        self.rng = np.random.default_rng(seed)
        self.vehicle = SimVehicle(world.grid, vehicle=config.vehicle, single_track=config.single_track,
                                  physics_hz=config.loop.physics_hz, pose=world.start)
        self.camera = DepthCamera(world.grid, config.camera)
        self.odometry = Odometry(config.odometry, np.random.default_rng(seed + 1))
        g = world.grid
        corners = g.cell_to_world(np.array([0, g.height - 1]), np.array([0, g.width - 1]))
        x0, y0 = corners.min(axis=0) - config.mapper.margin_m
        x1, y1 = corners.max(axis=0) + config.mapper.margin_m
        self.mapper = OccupancyMapper(config.mapper, bounds_xy=(x0, y0, x1, y1))
        self._t_cam = self._t_map = 0.0
        self._odo: OdometryReading | None = None
        self._send_lock = threading.Lock()  # send() and brake_now() (another thread) never interleave
        controls.brake_now = self.brake_now

    def start(self) -> None:
        """Depth frames all around the start pose before t = 0 (LoopConfig.initial_scan_frames)."""
        n = self.cfg.loop.initial_scan_frames
        p = self.vehicle.pose()
        for k in range(n):
            pose = Pose2D(p.x, p.y, p.yaw + 2.0 * math.pi * k / n)
            frame = self.camera.render(pose, 0.0, self.rng)
            self.mapper.integrate(filter_depth(frame, self.cfg.depth_filter))

    def close(self) -> None:
        """The loop ended: the car brakes (as OnboardPlatform.close does on the real car). The hook
        is dropped: controls and platform would otherwise hold each other, a cycle that keeps the
        whole simulated world alive until a full garbage collection (the worker's memory grew by
        ~0.6 MB a trial in the soak)."""
        self.brake_now()
        if self.controls.brake_now == self.brake_now:
            self.controls.brake_now = None

    def sense(self, t: float) -> Sighting | None:
        cfg = self.cfg
        due = t >= self._t_cam - EPS_S
        if due and cfg.mapper.integrate == "map_rate" and t < self._t_map - EPS_S:
            self._t_cam += 1.0 / cfg.camera.rate_hz  # a frame between map updates: not rendered, not mapped
            due = False
        if due:
            odo = self._odometry(t)
            t0 = time.perf_counter()
            frame = self.camera.render(self.vehicle.pose(), t, self.rng)
            # The mapper places the frame where odometry believes the camera is.
            frame = replace(frame, pose_world=camera_pose(odo.pose_world, cfg.camera))
            t1 = time.perf_counter()
            self.mapper.integrate(filter_depth(frame, cfg.depth_filter))
            self.latency.record("depth_render", t1 - t0)
            self.latency.record("map_integrate", time.perf_counter() - t1)
            self._t_cam += 1.0 / cfg.camera.rate_hz
        if t < self._t_map - EPS_S:
            return None
        self._t_map += 1.0 / cfg.mapper.rate_hz
        pose = self._odometry(t).pose_world
        t0 = time.perf_counter()
        observed = self.mapper.publish(t)
        published = t + self.latency.delay("map_publish", time.perf_counter() - t0, cfg.loop.map_budget_s)
        return Sighting(observed, pose, t, published)

    def next_event_s(self) -> float:
        return min(self._t_cam, self._t_map)

    def _odometry(self, t: float) -> OdometryReading:
        """The odometry reading at loop time t, read once however many stages ask at t."""
        if self._odo is None or self._odo.stamp_s != t:
            self._odo = self.odometry.read(self.vehicle.pose(), self.vehicle.state().v,
                                           self.vehicle.yaw_rate, t)
        return self._odo

    def state(self, t: float) -> State:
        """Odometry pose, wheel speed and the steering angle."""
        odo = self._odometry(t)
        p = odo.pose_world
        return State(p.x, p.y, odo.v, p.yaw, self.vehicle.state().delta)

    def truth(self) -> State:
        return self.vehicle.state()

    def clearance_m(self, truth: State, observed: OccupancyGrid | None) -> float:
        """The footprint's clearance to the ground truth."""
        return self.vehicle.clearance_m()

    def held(self) -> bool:
        return bool(self.controls.estop)

    def send(self, command: DriveCommand, v_max: float) -> DriveCommand:
        """The tick's command; a brake instead when the e-stop engaged after the tick read it (so a
        drive command never overwrites the brake that brake_now() applied meanwhile)."""
        with self._send_lock:
            if not command.brake and self.held():
                command = DriveCommand(0.0, command.steering_rad, brake=True)
            self.vehicle.send(command)
        return command

    def brake_now(self) -> tuple[float, float]:
        """Brake from now on, from any thread (the e-stop, Controls.brake_now): simulated time only
        advances in the physics steps between the loop's stages, so the next step brakes, however
        long the replan in progress takes in wall time. Returns (simulated time [s], speed [m/s])."""
        with self._send_lock:
            self.vehicle.send(DriveCommand(0.0, self.vehicle.command.steering_rad, brake=True))
            return self.vehicle.time_s, self.vehicle.state().v

    def check(self, t: float) -> Ending | None:
        if self.vehicle.collided:
            return Ending(Outcome.COLLISION, f"collision at t={self.vehicle.collision_time_s:.2f} s",
                          reason=FailureReason.COLLISION_UNKNOWN_WALL)  # the loop tells known walls apart
        return None

    def judge(self, goal_reached: bool, t: float) -> Ending:
        """The ground truth judges: at the goal without a collision is a success; ended early, aborted."""
        if goal_reached:
            return Ending(Outcome.SUCCESS, "", time_to_goal_s=t)
        return Ending(Outcome.ABORTED, "ended by the operator", reason=FailureReason.ABORTED)

    def result(self, ending: Ending, metrics: TrialMetrics, model: str, log_path: str | None) -> TrialResult:
        if ending.outcome is None:
            raise RuntimeError("a simulated trial ended without an outcome")  # judge() always gives one
        return TrialResult(ending.outcome, metrics, model, log_path, ending.message, ending.reason)


class DelayedStage(Generic[T]):
    """Runs a stage's work at once; its output is usable from t + its latency (LatencyRecorder.delay)."""

    def __init__(self, name: str, budget_s: float, latency: LatencyRecorder) -> None:
        self.name, self.budget_s, self.latency = name, budget_s, latency
        self._pending: deque[tuple[float, T]] = deque()  # (usable from, output), in submission order

    def submit(self, t: float, work: Callable[[], T | None], done: Callable[[T], None] | None = None) -> None:
        out = work()
        if out is None:
            return
        if done is not None:
            done(out)
        self._pending.append((t + self.latency.delay(self.name, out.compute_s, self.budget_s), out))

    def ready(self, t: float) -> list[T]:
        out = []
        while self._pending and self._pending[0][0] <= t + EPS_S:
            out.append(self._pending.popleft()[1])
        return out

    def next_s(self) -> float:
        return self._pending[0][0] if self._pending else math.inf


class SimClock:
    """Simulated time: the car's physics, stepped from event to event (the loop's Clock)."""

    def __init__(self, vehicle: SimVehicle, physics_hz: float, pace: float = 0.0) -> None:
        self.vehicle, self.pace = vehicle, pace
        self._h = 1.0 / physics_hz
        self._wall0 = time.perf_counter()

    def start(self) -> None:
        self._wall0 = time.perf_counter()

    def now(self) -> float:
        return self.vehicle.time_s

    def stage(self, name: str, budget_s: float, latency: LatencyRecorder) -> DelayedStage[Any]:
        return DelayedStage(name, budget_s, latency)

    def post(self, work: Callable[[], None]) -> None:
        work()

    def advance(self, t_next: float) -> None:
        self.vehicle.step(max(t_next - self.vehicle.time_s, self._h))
        if self.pace > 0:  # real-time mode: simulated time never runs ahead of the wall clock
            ahead = self.vehicle.time_s / self.pace - (time.perf_counter() - self._wall0)
            if ahead > 0:
                time.sleep(ahead)

    def close(self) -> None:
        pass


def simulated_loop(world: World, *, v_max: float, predictor: MapPredictor, config: StackConfig, seed: int,
                   timeout_s: float, telemetry: TelemetryWriter | None = None, controls: Controls | None = None,
                   observer: Callable[[LiveStatus], None] | None = None,
                   pace: float = 0.0) -> AutonomyLoop[TrialResult]:
    """The loop of one simulated trial in ``world``, from its start to its goal; ``run()`` it."""
    controls = controls if controls is not None else Controls()
    latency = LatencyRecorder(config.loop.latency, config.loop.compute_scale)
    platform = SimPlatform(world, config, seed, latency, controls)
    clock = SimClock(platform.vehicle, config.loop.physics_hz, pace)
    recorder = TrialRecorder(telemetry, observer, latency, post=clock.post)
    return AutonomyLoop(platform, clock, recorder, predictor=predictor, config=config,
                        planner_rng=np.random.default_rng(seed + 2), v_max=v_max,
                        goal_xy=(world.goal.x, world.goal.y), timeout_s=timeout_s, controls=controls)
