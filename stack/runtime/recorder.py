"""The trial's bookkeeping: telemetry records, metrics and LiveStatus, for every kind of car.

The autonomy loop (stack/runtime/loop.py) reports what happens; TrialRecorder turns it into
(1) the JSON-lines log (stack/runtime/telemetry.py: ``header``, ``map`` / ``prediction``,
``plan``, ``event``, ``poses``, ``result``; server/replay.py and the console read these), flushed
per batch of pose rows and per plan; (2) TrialMetrics (stack/runtime/outcome.py); (3) LiveStatus
snapshots for an observer (the server's stream, the viser view). Output goes through ``post``:
called at once in simulation, run on a writer thread on the car so that encoding grids never
delays a 50 Hz tick (WallClock.post). Everything else runs on the loop's thread.

What is measured is what the platform gives: the simulator's ground truth (pose, speed,
footprint clearance), or on the car the estimate (the mapper's pose, the VESC's speed) and the
clearance on the observed map. The unknown and predicted shares are taken over the DT knots of
each plan, on the observed map and the planning map that plan was made on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from stack.core import OCCUPIED, UNKNOWN, DriveCommand, OccupancyGrid, Pose2D, State
from stack.runtime.control_cycle import CycleResult
from stack.runtime.latency import LatencyRecorder
from stack.runtime.outcome import TrialMetrics
from stack.runtime.telemetry import LOG_SCHEMA_VERSION, TelemetryWriter

POSE_BATCH = 10  # 50 Hz pose rows per ``poses`` record (and flush)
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
    goal_yaw: float | None = None  # the goal's heading, when the operator gave one [rad]


@dataclass(frozen=True, slots=True)
class MapUpdate:
    """An observed map and the planning map predicted from it, as the loop starts using them."""

    observed: OccupancyGrid
    planning: OccupancyGrid  # ``observed`` itself when nothing was predicted
    stamp_s: float  # when the observed map was made [s] (publish time, or the mapper's header stamp)
    compute_s: float  # the prediction's wall time [s]


def _call(work: Callable[[], None]) -> None:
    work()


class TrialRecorder:
    """Records one trial; ``post`` runs its output (telemetry writes, observer calls) in order."""

    def __init__(self, telemetry: TelemetryWriter | None, observer: Callable[[LiveStatus], None] | None,
                 latency: LatencyRecorder, *, post: Callable[[Callable[[], None]], None] = _call) -> None:
        self.telemetry, self.observer, self.latency = telemetry, observer, latency
        self._post = post
        self.latest: CycleResult | None = None  # the latest replan
        self.replans = self.plan_failures = 0
        self.dt_solves = self.dt_failures = 0
        self._knots = self._knots_unknown = self._knots_predicted = 0
        self._knots_predicted_occupied = 0  # of those, in cells the prediction filled as occupied
        self._dist = self._speed_sum = self._max_speed = 0.0
        self._samples = 0
        self._min_clear = math.inf
        self._last_xy: tuple[float, float] | None = None
        self._poses: list[list[float]] = []
        self._track_err_sum = self._track_err_max = 0.0
        self._track_err_n = 0

    @property
    def log_path(self) -> str | None:
        return str(self.telemetry.path) if self.telemetry is not None else None

    # ------------------------------------------------------------------ telemetry

    def _write(self, kind: str, t: float, fields: dict[str, object], *, flush: bool = False) -> None:
        telemetry = self.telemetry
        if telemetry is None:
            return

        def out() -> None:
            telemetry.write(kind, t, **fields)
            if flush:
                telemetry.flush()

        self._post(out)

    def header(self, **fields: object) -> None:
        """The log's first record: the trial's spec, world and configuration (and the log's schema_version)."""
        self._write("header", 0.0, {"schema_version": LOG_SCHEMA_VERSION, **fields}, flush=True)

    def event(self, t: float, what: str, **fields: object) -> None:
        self._write("event", t, {"what": what, **fields})

    def map(self, t: float, update: MapUpdate) -> None:
        """The loop uses a new observed map (and its prediction) from loop time ``t``."""
        self._write("map", t, {"grid": update.observed, "stamp": update.stamp_s,
                               "predict_ms": round(update.compute_s * 1e3, 3)})
        if update.planning is not update.observed:
            self._write("prediction", t, {"grid": update.planning})

    def cycle(self, result: CycleResult, observed: OccupancyGrid | None, planning: OccupancyGrid | None) -> None:
        """A replan finished; ``observed`` / ``planning`` are the maps it planned on."""
        self.latest = result
        self.replans += 1
        if not result.ok:
            self.plan_failures += 1
        self.dt_solves += result.dt_solves
        self.dt_failures += result.dt_failures
        for name, sec in result.stage_s.items():
            self.latency.record(name, sec)
        if result.trajectory is not None and observed is not None:
            knots = result.trajectory.states[:, :2]
            obs = observed.values_at(knots, outside=UNKNOWN)
            self._knots += len(knots)
            self._knots_unknown += int(np.count_nonzero(obs == UNKNOWN))
            if planning is not None and planning is not observed:
                plan = planning.values_at(knots, outside=UNKNOWN)
                filled = (obs == UNKNOWN) & (plan != UNKNOWN)
                self._knots_predicted += int(np.count_nonzero(filled))
                self._knots_predicted_occupied += int(np.count_nonzero(filled & (plan == OCCUPIED)))
        self._write("plan", result.t0_s, result.log_fields(), flush=True)

    def result(self, t: float, summary: dict[str, object]) -> None:
        """The log's last record (after the remaining pose rows)."""
        self._flush_poses()
        self._write("result", t, summary, flush=True)

    def _flush_poses(self) -> None:
        if self._poses:
            rows, self._poses = self._poses, []
            self._write("poses", rows[0][0], {"rows": rows}, flush=True)

    # ------------------------------------------------------------------ metrics

    def sample(self, t: float, truth: State, command: DriveCommand, clearance_m: float | None) -> None:
        """A 50 Hz tick: the car's state as measured and the command it was sent."""
        if self._last_xy is not None:
            self._dist += math.hypot(truth.x - self._last_xy[0], truth.y - self._last_xy[1])
        self._last_xy = (truth.x, truth.y)
        self._speed_sum += truth.v
        self._samples += 1
        self._max_speed = max(self._max_speed, truth.v)
        if clearance_m is not None:
            self._min_clear = min(self._min_clear, clearance_m)
        if self.telemetry is not None:
            self._poses.append([round(t, 3), round(truth.x, 3), round(truth.y, 3), round(truth.theta, 4),
                                round(truth.v, 3), round(truth.delta, 4), round(command.speed_mps, 3),
                                round(command.steering_rad, 4), int(command.brake)])
            if len(self._poses) >= POSE_BATCH:
                self._flush_poses()

    def tracking(self, t: float, truth: State, active: CycleResult) -> None:
        """Position error of the car to the active reference at time t (a real plan, not past its end)."""
        gains = active.gains
        if gains is None or not active.ok or t > gains.times[-1]:
            return
        j = max(int(np.searchsorted(gains.times, t, side="right")) - 1, 0)
        err = math.hypot(truth.x - gains.x_ref[j, 0], truth.y - gains.x_ref[j, 1])
        self._track_err_sum += err
        self._track_err_n += 1
        self._track_err_max = max(self._track_err_max, err)

    def metrics(self, *, duration_s: float, wall_s: float, recoveries: int,
                time_to_goal_s: float | None) -> TrialMetrics:
        return TrialMetrics(
            time_to_goal_s=time_to_goal_s,
            duration_s=duration_s,
            path_length_m=self._dist,
            max_speed_mps=self._max_speed,
            mean_speed_mps=self._speed_sum / max(self._samples, 1),
            min_clearance_m=self._min_clear if math.isfinite(self._min_clear) else 0.0,
            replans=self.replans,
            plan_failures=self.plan_failures,
            unknown_share=self._knots_unknown / max(self._knots, 1),
            predicted_share=self._knots_predicted / max(self._knots, 1),
            predicted_occupied_share=self._knots_predicted_occupied / max(self._knots, 1),
            predicted_free_share=(self._knots_predicted - self._knots_predicted_occupied) / max(self._knots, 1),
            wall_time_s=wall_s,
            mean_tracking_error_m=self._track_err_sum / max(self._track_err_n, 1),
            max_tracking_error_m=self._track_err_max,
            stage_latency=self.latency.summary(),
            recoveries=recoveries,
            dt_solves=self.dt_solves,
            dt_failures=self.dt_failures,
        )

    # ------------------------------------------------------------------ live status

    def status(self, t: float, truth: State, *, v_max: float, goal_xy: tuple[float, float],
               goal_yaw: float | None = None, observed: OccupancyGrid | None, planning: OccupancyGrid | None,
               command: DriveCommand) -> None:
        observer = self.observer
        if observer is None:
            return
        status = LiveStatus(
            t_s=t, pose=Pose2D(truth.x, truth.y, truth.theta), speed_mps=truth.v, v_max=v_max, goal_xy=goal_xy,
            goal_yaw=goal_yaw, distance_to_goal_m=math.hypot(truth.x - goal_xy[0], truth.y - goal_xy[1]),
            observed_map=observed, planning_map=planning, cycle=self.latest,
            stage_ms={k: 1e3 * v for k, v in self.latency.latest().items()}, steer_rad=truth.delta,
            command=command)
        self._post(lambda: observer(status))
