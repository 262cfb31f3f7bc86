"""The protocol between the server (``server.supervisor``) and its worker process (``server.worker``).

Every message is a frozen slotted dataclass defined here, pickled through the two multiprocessing
(spawn) queues; each side dispatches on the type (``match msg: case Estop(): ...``), never on a
string, so a misspelt message is a type error, not a command that silently does nothing.

    server -> worker (requests; ``seq`` is the request id the reply names)
    ├── Start(trial_id, spec, log_path, pace, estop, view, vehicle)  ─► Started, then Finished | Failed
    ├── TrialCommand: for the running trial, by id               ─► Ack(applied)
    │   ├── Abort(trial_id, seq)
    │   ├── SetVMax(trial_id, value, seq)
    │   ├── SetGoal(trial_id, xy, seq)
    │   └── End(trial_id, seq)          a hardware trial ends for the operator to judge
    ├── Estop(seq)      ─► EstopAck at the 50 Hz tick that brakes (at once, braking False, with no trial);
    │                      the server's e-stop does not queue here: it goes through server.safety_channel
    ├── Clear(seq)      ─► Ack(applied: a trial was running)
    └── Stop()          the worker aborts its trial and exits; no reply
    anything else (an unknown type, a request that fails to apply)  ─► ErrorReply(seq, error)

    worker -> server (replies resolve the supervisor's futures by ``seq``; events are pushed)
    ├── Reply
    │   ├── Ack(seqs, trial_id, wall, applied)
    │   ├── EstopAck(seqs, trial_id, wall, braking, t_s, speed_mps)  one ack answers every e-stop
    │   │                                    that the same brake tick read (seqs empty: one through the
    │   │                                    safety channel, sent on for the stream)
    │   └── ErrorReply(seqs, wall, error)
    └── Event
        ├── Ready(pid)                     the worker imported the runtime and takes requests
        ├── Heartbeat(pid, mono)           every Settings.worker_hang_timeout_s / 8, from its own thread:
        │                                  none for the hang timeout (the set-up timeout before a trial's
        │                                  first tick: server.hang_watch) and the supervisor kills the worker
        ├── Started(trial_id, wall)
        ├── Status(trial_id, ...)          every replan: the snapshot behind GET /api/status
        ├── Maps(trial_id, t_s, observed, planning)   PNG grids, only when changed, <= 1 Hz
        ├── Finished(trial_id, summary)
        ├── Failed(trial_id, message)
        ├── Scene(trial_id, header)        with Start.view: the log header (truth), once per trial
        └── View(trial_id, t_s, wall, car, goal, v_max, plan)   with Start.view: every replan

Payloads that go on as JSON as they are (the stream's snapshot, the 3D view's car and plan, the
log header, a trial summary, an encoded grid) are ``TypedDict``s or plain JSON dicts: the
browser, the log replay and the SQLite columns read the same shapes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, TypedDict

JsonDict = dict[str, Any]


def _finite(name: str, *values: float) -> None:
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be finite numbers, got {values!r}")


# ---------------------------------------------------------------- requests (server -> worker)


@dataclass(frozen=True, slots=True)
class Start:
    """Run one trial; every later request refers to it by ``trial_id`` (a new Start replaces it)."""

    trial_id: int
    spec: JsonDict  # the trial's stored config (server.specs.spec_from_dict; server.hardware for "vesc")
    log_path: str | None
    pace: float  # 0: as fast as possible, 1: real time
    estop: bool = False  # the server's latch when it started: the trial starts braked
    view: bool = False  # also send Scene / View events (the 3D view is on)
    vehicle: str = "sim"  # "sim" or "vesc" (the car, server/hardware.py)


@dataclass(frozen=True, slots=True)
class Abort:
    """End the running trial as aborted."""

    trial_id: int
    seq: int = 0


@dataclass(frozen=True, slots=True)
class SetVMax:
    """The running trial's speed limit from its next replan."""

    trial_id: int
    value: float  # [m/s]
    seq: int = 0

    def __post_init__(self) -> None:
        _finite("SetVMax.value", self.value)
        if self.value <= 0:
            raise ValueError(f"SetVMax.value must be > 0 m/s, got {self.value}")


@dataclass(frozen=True, slots=True)
class SetGoal:
    """The running trial's goal from its next replan (checked against the map by the route)."""

    trial_id: int
    xy: tuple[float, float]  # [m] in the world (or, on the car, the mapper's) frame
    seq: int = 0
    yaw: float | None = None  # the goal's heading [rad], logged and drawn (Controls.goal_yaw)

    def __post_init__(self) -> None:
        if len(self.xy) != 2:
            raise ValueError(f"SetGoal.xy must be [x, y], got {self.xy!r}")
        _finite("SetGoal.xy", *self.xy)
        if self.yaw is not None:
            _finite("SetGoal.yaw", self.yaw)


@dataclass(frozen=True, slots=True)
class End:
    """End a hardware trial normally; its outcome is then the operator's call."""

    trial_id: int
    seq: int = 0


TrialCommand = Abort | SetVMax | SetGoal | End


@dataclass(frozen=True, slots=True)
class Estop:
    """Brake the running trial and keep it braked (latched until Clear)."""

    seq: int = 0


@dataclass(frozen=True, slots=True)
class Clear:
    """Release the running trial's e-stop."""

    seq: int = 0


@dataclass(frozen=True, slots=True)
class Stop:
    """Abort the running trial (it is still recorded) and exit the worker."""


Request = Start | TrialCommand | Estop | Clear | Stop
Acked = TrialCommand | Estop | Clear  # the requests that get a reply by seq


# ---------------------------------------------------------------- replies (worker -> server)


@dataclass(frozen=True, slots=True)
class Ack:
    """A trial command or Clear was applied (``applied``) or found no such trial."""

    seqs: tuple[int, ...]
    trial_id: int | None  # the trial the worker was running
    wall: float  # [s since the epoch]
    applied: bool


@dataclass(frozen=True, slots=True)
class EstopAck:
    """The e-stop took effect: sent by the tracking tick that read it and commanded the brake."""

    seqs: tuple[int, ...]  # every e-stop that tick read
    trial_id: int | None  # None: no trial was running (``braking`` False)
    wall: float  # when the brake was commanded [s since the epoch]
    braking: bool
    t_s: float | None = None  # the trial's time at that tick [s]
    speed_mps: float | None = None  # the car's speed then


@dataclass(frozen=True, slots=True)
class ErrorReply:
    """A request the worker does not know or could not apply; ``seqs`` empty when it carried none."""

    seqs: tuple[int, ...]
    wall: float
    error: str


Reply = Ack | EstopAck | ErrorReply


# ---------------------------------------------------------------- events (worker -> server)


class PoseOut(TypedDict):
    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]


@dataclass(frozen=True, slots=True)
class Ready:
    """The worker imported the runtime and takes requests."""

    pid: int


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """The worker process still runs and its queues move (server.supervisor's hang watchdog)."""

    pid: int
    mono: float  # time.monotonic() in the worker when sent [s] (CLOCK_MONOTONIC: one clock per host)


@dataclass(frozen=True, slots=True)
class Started:
    trial_id: int
    wall: float


@dataclass(frozen=True, slots=True)
class Status:
    """The running trial's snapshot at a replan, rounded for the wire (GET /api/status, the stream)."""

    trial_id: int
    t_s: float  # the trial's time [s]
    wall: float  # [s since the epoch]
    pose: PoseOut
    speed_mps: float
    v_max: float  # [m/s]
    goal: list[float]  # [x, y] [m]
    distance_to_goal_m: float
    path: list[list[float]] | None  # the smoothed path, decimated, [[x, y], ...] [m]
    stage_ms: dict[str, float]  # latest compute time per stage [ms]
    replan_hz: float  # measured on the wall clock
    realtime_factor: float  # trial s per wall s
    goal_yaw: float | None = None  # the goal's heading when the operator gave one [rad]

    def live(self) -> JsonDict:
        """The fields of StatusPublic this snapshot fills (``updated_at`` is ``wall``)."""
        return {"t_s": self.t_s, "pose": self.pose, "speed_mps": self.speed_mps, "v_max": self.v_max,
                "goal": self.goal, "goal_yaw": self.goal_yaw, "distance_to_goal_m": self.distance_to_goal_m,
                "path": self.path,
                "stage_ms": self.stage_ms,
                "rates": {"replan_hz": self.replan_hz, "realtime_factor": self.realtime_factor},
                "updated_at": self.wall}


@dataclass(frozen=True, slots=True)
class Maps:
    """The planner's maps as encoded grids (stack.runtime.telemetry.encode_grid)."""

    trial_id: int
    t_s: float
    observed: JsonDict
    planning: JsonDict | None  # None: the planner uses the observed map

    def as_dict(self) -> JsonDict:
        """What GET /api/maps and the stream's ``maps`` message carry."""
        return {"trial_id": self.trial_id, "t_s": self.t_s, "observed": self.observed, "planning": self.planning}


@dataclass(frozen=True, slots=True)
class Finished:
    """The trial ended; ``summary["outcome"]`` None is a hardware trial awaiting the operator."""

    trial_id: int
    summary: JsonDict  # TrialResult.summary(): outcome, message, metrics, model, log_path


@dataclass(frozen=True, slots=True)
class Failed:
    """The trial raised (bad input past the API's checks, or a bug): it is an error."""

    trial_id: int
    message: str


class CarView(TypedDict):
    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    v: float  # [m/s]
    delta: float  # steering angle [rad]
    cmd_steer: float  # commanded steering [rad]
    cmd_speed: float  # commanded speed [m/s]
    brake: bool


class PlanView(TypedDict):
    """The shape of a log's ``plan`` record, so that live and replay draw the same (viser_scene)."""

    t_s: float
    ok: bool
    status: str
    rrt: list[list[float]] | None  # [[x, y], ...] [m], decimated
    smoothed: list[list[float]] | None
    trajectory: list[list[float]] | None


@dataclass(frozen=True, slots=True)
class Scene:
    """The trial log's header (world, start, goal, route, truth grid, model), once per trial."""

    trial_id: int
    header: JsonDict


@dataclass(frozen=True, slots=True)
class View:
    """The 3D view's car state at a replan, with the plan only when the loop made a new one."""

    trial_id: int
    t_s: float
    wall: float
    car: CarView
    goal: list[float]  # [x, y] [m]
    v_max: float
    plan: PlanView | None


Event = Ready | Heartbeat | Started | Status | Maps | Finished | Failed | Scene | View
WorkerMessage = Reply | Event
ViewEvent = Scene | View  # what the supervisor hands to the 3D view (Supervisor.view_sink)


class Outbox(Protocol):
    """Where the worker's messages go: its events queue (a test's list-backed stand-in)."""

    def put(self, obj: WorkerMessage, /) -> None: ...
