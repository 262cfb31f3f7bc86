"""Trial outcomes and metrics: what a trial reports when it ends."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum


class Outcome(StrEnum):
    """How a trial ended. ``interrupted``: the server shut down (or died) while it ran."""

    SUCCESS = "success"  # reached the goal within the goal tolerance, no collision
    COLLISION = "collision"  # the footprint touched an obstacle of the ground truth
    TIMEOUT = "timeout"  # the trial's time limit passed first
    PLANNER_FAILURE = "planner_failure"  # no feasible plan for too long while stopped
    ABORTED = "aborted"  # an operator or script stopped it
    ERROR = "error"  # a stage raised; the traceback is in the log
    INTERRUPTED = "interrupted"  # the server hosting it shut down or died


INTERRUPTED_MESSAGE = "the server shut down while this trial ran; it was stopped and its log up to then is kept"


class FailureReason(StrEnum):
    """Why a trial did not succeed, machine-readable (summaries count them; the message has detail).

    Collisions are split by what the car knew: a wall on the map it planned on (the planner or the
    controller failed with the obstacle in view) or a wall that map held unknown (planned through
    as free, the paper's convention, and met too late).
    """

    NO_PATH = "no_path"  # planner failure: RRT found no path on the planning map
    START_BLOCKED = "start_blocked"  # planner failure: the car stands within the RRT obstacle radius
    GOAL_BLOCKED = "goal_blocked"  # planner failure: the goal lies within the obstacle radius
    DT_INFEASIBLE = "dt_infeasible"  # planner failure: paths, but the direct transcription failed
    RECOVERY_EXHAUSTED = "recovery_exhausted"  # planner failure after the last allowed manoeuvre
    STUCK_TIMEOUT = "stuck_timeout"  # timeout, having moved < 1 m in its last 10 s
    SLOW_TIMEOUT = "slow_timeout"  # timeout while still making way
    COLLISION_KNOWN_WALL = "collision_known_wall"
    COLLISION_UNKNOWN_WALL = "collision_unknown_wall"
    ABORTED = "aborted"  # aborted, or ended by the operator
    INTERRUPTED = "interrupted"  # the server shut down (or died) while it ran: nobody judged it
    STAGE_ERROR = "stage_error"  # a stage raised (traceback in the message)
    WATCHDOG = "watchdog"  # the car's watchdog tripped (stalled loop, lost VESC link)
    MAPPER_LOST = "mapper_lost"  # no pose or map from the external mapper
    WALL_DEADLINE = "wall_deadline"  # the wall-clock deadline passed: a stage hangs


@dataclass(frozen=True, slots=True)
class StageLatency:
    """Compute time of one stage over a trial [ms]."""

    p50_ms: float
    p95_ms: float
    max_ms: float
    n: int


@dataclass(frozen=True, slots=True)
class TrialMetrics:
    """Figures of one trial, simulated or on the car (stack/runtime/recorder.py measures them)."""

    time_to_goal_s: float | None  # None unless the goal was reached
    duration_s: float  # loop time until the trial ended (simulated; wall clock on the car)
    path_length_m: float  # distance driven
    max_speed_mps: float
    mean_speed_mps: float
    min_clearance_m: float  # smallest footprint clearance to the ground truth (car: to the observed map)
    replans: int
    plan_failures: int  # replanning cycles without a usable plan
    unknown_share: float  # share of planned DT knots lying in unknown space of the observed map
    predicted_share: float  # share of planned DT knots lying in predicted (not observed) space
    wall_time_s: float  # wall-clock time the trial took
    mean_tracking_error_m: float  # position error to the active reference, over tracking ticks
    max_tracking_error_m: float
    stage_latency: dict[str, StageLatency] = field(default_factory=dict)
    recoveries: int = 0  # backing-up manoeuvres out of a dead stop (RecoveryConfig)
    dt_solves: int = 0  # direct-transcription solver calls (a failed first solve adds a retry)
    dt_failures: int = 0  # of those, the ones that did not succeed (each braked or was retried)
    # predicted_share split (issue 18): only predicted-occupied cells can change a plan, since unknown
    # space is free to RRT, the DT and recovery alike; predicted-free ones change nothing
    predicted_occupied_share: float = 0.0
    predicted_free_share: float = 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.duration_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    @property
    def dt_failure_rate(self) -> float:
        """Failed DT solves / DT solves (0 without any): the solver's own reliability, which
        ``plan_failures`` hides when the retry rescues a cycle."""
        return self.dt_failures / self.dt_solves if self.dt_solves else 0.0


@dataclass(frozen=True, slots=True)
class TrialResult:
    """The result of one trial: outcome, metrics, the model used and where its log is."""

    outcome: Outcome
    metrics: TrialMetrics
    model: str  # prediction mode or model id actually used
    log_path: str | None
    message: str = ""  # e.g. the traceback of an error, or what collided
    reason: FailureReason | None = None  # None on success

    def summary(self) -> dict[str, object]:
        """The flat dict `prednav trial --json` prints and CSV rows hold."""
        m = self.metrics
        return {
            "outcome": self.outcome.value,
            "time_to_goal_s": m.time_to_goal_s,
            "path_length_m": round(m.path_length_m, 3),
            "max_speed_mps": round(m.max_speed_mps, 3),
            "mean_speed_mps": round(m.mean_speed_mps, 3),
            "min_clearance_m": round(m.min_clearance_m, 3),
            "duration_s": round(m.duration_s, 3),
            "replans": m.replans,
            "plan_failures": m.plan_failures,
            "recoveries": m.recoveries,
            "dt_solves": m.dt_solves,
            "dt_failures": m.dt_failures,
            "dt_failure_rate": round(m.dt_failure_rate, 4),
            "unknown_share": round(m.unknown_share, 4),
            "predicted_share": round(m.predicted_share, 4),
            "predicted_occupied_share": round(m.predicted_occupied_share, 4),
            "predicted_free_share": round(m.predicted_free_share, 4),
            "realtime_factor": round(m.realtime_factor, 2),
            "mean_tracking_error_m": round(m.mean_tracking_error_m, 3),
            "max_tracking_error_m": round(m.max_tracking_error_m, 3),
            "model": self.model,
            "log_path": self.log_path,
            "message": self.message,
            "reason": self.reason.value if self.reason is not None else None,
            "stage_latency_ms": {k: {"p50": round(v.p50_ms, 3), "p95": round(v.p95_ms, 3),
                                      "max": round(v.max_ms, 3)} for k, v in m.stage_latency.items()},
        }
