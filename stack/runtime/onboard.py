"""The autonomy loop on the real car: its platform (CarPlatform) and wall-clock time (WallClock).

CarPlatform is the car behind the loop's platform seam (stack/runtime/loop.py): pose and maps
from the external mapper (a MapSource: MapperBridge, a replay), wheel speed and steering from
the vehicle (VescVehicle), commands through the CommandMux (autonomy source) with the Watchdog
kicked every tick (stack/vehicle/safety.py: it brakes through the mux when the loop stalls or
the VESC link fails, and mirrors ``Controls.estop`` into the e-stop latch). A pose older than
``pose_timeout_s`` makes autonomy brake; none for ``mapper_lost_s`` (or no first map) ends the
trial as error. No ground truth: metrics use the estimate, the clearance is measured on the
observed map, and a trial that ends normally (goal reached by odometry, or ended by the
operator) has outcome None, for the operator to judge. The car is braked whenever it ends.

WallClock: loop time is time.monotonic() since the start; the loop sleeps to its next 50 Hz
tick (never bursting to catch up). Prediction and planning run on one background thread, each
result used as soon as it is ready (real latency is real; a job not yet started is replaced by a
newer one of its stage). Telemetry and the observer run on a second thread, so that encoding a
large grid never delays a tick. What a background job raises ends the trial as error.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any, Generic, cast

import numpy as np

from stack.core import OCCUPIED, DriveCommand, OccupancyGrid, OdometryReading, State
from stack.core.config import SafetyConfig, StackConfig
from stack.core.interfaces import MapSource
from stack.runtime.hardware_spec import HardwareTrialResult
from stack.runtime.latency import LatencyRecorder
from stack.runtime.loop import Controls, Ending, Sighting, T
from stack.runtime.outcome import FailureReason, Outcome, TrialMetrics
from stack.vehicle.interface import Vehicle
from stack.vehicle.safety import CommandMux, LinkMonitor, Source, Watchdog

log = logging.getLogger(__name__)

CLEARANCE_EVERY = 10  # ticks between clearance measurements on the observed map


class CarPlatform:
    """Mapper, VESC, mux and watchdog of one hardware trial (the loop's Platform)."""

    def __init__(self, vehicle: Vehicle, source: MapSource, config: StackConfig, safety: SafetyConfig,
                 controls: Controls, v_max: float) -> None:
        self.vehicle, self.source, self.cfg, self.safety = vehicle, source, config, safety
        self.mux = CommandMux(vehicle, v_max, config.vehicle.v_reverse_max)
        link = cast(LinkMonitor, vehicle) if hasattr(vehicle, "link_fault") else None
        self.watchdog = Watchdog(self.mux, safety, link=link, estop_flag=lambda: bool(controls.estop))
        self._started = time.monotonic()
        self._map_seq: int | None = None  # the latest map sensed
        self._ticks = 0

    def start(self) -> None:
        self._started = time.monotonic()
        self.watchdog.start()

    def close(self) -> None:
        self.mux.submit(Source.AUTONOMY, DriveCommand(0.0, self.mux.output.steering_rad, brake=True))
        self.watchdog.disarm()
        self.watchdog.stop()
        self.mux.engage(Source.SAFETY, "trial ended")

    def _odometry(self) -> OdometryReading | None:
        """The mapper's latest pose, unless older than ``pose_timeout_s`` (stamps are arrival times)."""
        odo = self.source.odometry()
        if odo is None or time.monotonic() - odo.stamp_s > self.safety.pose_timeout_s:
            return None
        return odo

    def sense(self, t: float) -> Sighting | None:
        stamped = self.source.latest_map()
        if stamped is None or stamped.seq == self._map_seq:
            return None
        odo = self._odometry()
        if odo is None:  # no pose to centre the prediction on: the next tick tries again
            return None
        self._map_seq = stamped.seq
        return Sighting(stamped.grid, odo.pose_world, stamped.stamp_s, t)

    def next_event_s(self) -> float:
        return math.inf

    def state(self, t: float) -> State | None:
        return self._estimate()

    def truth(self) -> State | None:
        return self._estimate()  # no ground truth on the car

    def _estimate(self) -> State | None:
        """The mapper's pose with the car's wheel speed and steering angle; None while the pose is stale."""
        odo = self._odometry()
        if odo is None:
            return None
        car = self.vehicle.state()
        p = odo.pose_world
        return State(p.x, p.y, car.v, p.yaw, car.delta)

    def clearance_m(self, truth: State, observed: OccupancyGrid | None) -> float | None:
        self._ticks += 1
        if observed is None or self._ticks % CLEARANCE_EVERY:
            return None
        return observed_clearance(observed, truth, self.cfg)

    def held(self) -> bool:
        return self.mux.estopped or self.mux.engaged(Source.SAFETY)

    def send(self, command: DriveCommand, v_max: float) -> DriveCommand:
        if v_max != self.mux.v_max:
            self.mux.v_max = v_max
        sent = self.mux.submit(Source.AUTONOMY, command)
        self.watchdog.kick()
        return sent

    def check(self, t: float) -> Ending | None:
        if self.watchdog.tripped:
            return Ending(Outcome.ERROR, f"watchdog: {self.watchdog.reason}", reason=FailureReason.WATCHDOG)
        now, lost = time.monotonic(), self.safety.mapper_lost_s
        odo = self.source.odometry()
        if now - (odo.stamp_s if odo is not None else self._started) > lost:
            return Ending(Outcome.ERROR, f"no pose from the mapper for {lost:g} s", reason=FailureReason.MAPPER_LOST)
        if self._map_seq is None and now - self._started > lost:
            return Ending(Outcome.ERROR, f"no map from the mapper for {lost:g} s", reason=FailureReason.MAPPER_LOST)
        return None

    def judge(self, goal_reached: bool, t: float) -> Ending:
        """No ground truth on the car: the operator judges success or collision (outcome None)."""
        if goal_reached:
            return Ending(None, "goal reached by odometry", time_to_goal_s=t)
        return Ending(None, "ended by the operator")

    def result(self, ending: Ending, metrics: TrialMetrics, model: str, log_path: str | None) -> HardwareTrialResult:
        return HardwareTrialResult(ending.outcome, ending.time_to_goal_s is not None, metrics, model, log_path,
                                   ending.message, ending.reason)


def observed_clearance(grid: OccupancyGrid, state: State, cfg: StackConfig, window_m: float = 3.0) -> float:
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


class _Worker:
    """A background thread running jobs in order; a job submitted under a key replaces one still
    waiting under that key. The first exception a job raises is kept in ``error``."""

    def __init__(self, name: str) -> None:
        self._cv = threading.Condition()
        self._jobs: deque[tuple[str | None, Callable[[], None]]] = deque()
        self._closed = False
        self.error: Exception | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def submit(self, job: Callable[[], None], key: str | None = None) -> None:
        with self._cv:
            if key is not None:
                self._jobs = deque(j for j in self._jobs if j[0] != key)
            self._jobs.append((key, job))
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._jobs and not self._closed:
                    self._cv.wait()
                if not self._jobs:
                    return
                _, job = self._jobs.popleft()
            try:
                job()
            except Exception as exc:
                log.exception("%s: a job raised", self._thread.name)
                if self.error is None:
                    self.error = exc

    def close(self, *, drain: bool, timeout_s: float) -> None:
        """Stop after the jobs waiting (``drain``) or after the running one."""
        with self._cv:
            if not drain:
                self._jobs.clear()
            self._closed = True
            self._cv.notify()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout_s)


class ThreadStage(Generic[T]):
    """A stage run on the planner thread; each output is usable as soon as it is ready."""

    def __init__(self, name: str, worker: _Worker, latency: LatencyRecorder) -> None:
        self.name, self.worker, self.latency = name, worker, latency
        self._finished: deque[tuple[T, Callable[[T], None] | None]] = deque()  # appended by the worker

    def submit(self, t: float, work: Callable[[], T | None], done: Callable[[T], None] | None = None) -> None:
        def job() -> None:
            out = work()
            if out is not None:
                self._finished.append((out, done))

        self.worker.submit(job, key=self.name)

    def ready(self, t: float) -> list[T]:
        out = []
        while self._finished:
            result, done = self._finished.popleft()
            self.latency.record(self.name, result.compute_s)
            if done is not None:
                done(result)
            out.append(result)
        return out

    def next_s(self) -> float:
        return math.inf


class WallClock:
    """Wall-clock time with a planner thread and a writer thread (the loop's Clock)."""

    pace = 1.0

    def __init__(self) -> None:
        self._t0 = time.monotonic()
        self._planner = _Worker("planner")
        self._writer = _Worker("recorder")

    def start(self) -> None:
        self._t0 = time.monotonic()
        self._planner.start()
        self._writer.start()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def stage(self, name: str, budget_s: float, latency: LatencyRecorder) -> ThreadStage[Any]:
        return ThreadStage(name, self._planner, latency)

    def post(self, work: Callable[[], None]) -> None:
        self._writer.submit(work)

    def advance(self, t_next: float) -> None:
        """Sleep until loop time ``t_next``; raises what a background job raised."""
        for worker in (self._planner, self._writer):
            if worker.error is not None:
                error, worker.error = worker.error, None
                raise error
        delay = self._t0 + t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)

    def close(self) -> None:
        self._planner.close(drain=False, timeout_s=5.0)
        self._writer.close(drain=True, timeout_s=10.0)
