"""Request and response schemas (pydantic), kept apart from the database tables (server/tables.py).

One family per resource: ``*Create`` / ``*Update`` bodies (unknown fields rejected, sizes and
ranges bounded) and ``*Public`` responses. Units are in the field names and descriptions.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from server.tables import ExperimentState, TrialState
from stack.runtime.outcome import Outcome

Finite = Annotated[float, Field(allow_inf_nan=False)]
Name = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.@:-]*$")]
# The outcome vocabulary is the runtime's enum (``interrupted`` included: only the server sets it);
# OpenAPI shows it as the ``Outcome`` enum, and GET /api/vocabulary serves it to the console.
OutcomeName = Outcome
LatencyMode = Literal["measured", "budget"]  # TrialSpec.latency / LoopConfig.latency
Utc = Annotated[datetime, AfterValidator(lambda d: d.replace(tzinfo=UTC) if d.tzinfo is None else d)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


# ---------------------------------------------------------------- health and status


class WorkerInfo(BaseModel):
    alive: bool
    ready: bool
    pid: int | None
    restarts: int


class HealthPublic(BaseModel):
    status: Literal["ok"]
    version: str
    database: str
    worker: WorkerInfo | None  # None when the server runs without a worker


class PoseOut(BaseModel):
    x: float  # [m], world frame
    y: float  # [m]
    yaw: float  # [rad]


class StatusPublic(BaseModel):
    """The run state and the running trial's latest snapshot (sent every replan, 5 Hz sim time)."""

    state: Literal["idle", "running"]
    estop: bool
    trial_id: int | None = None
    vehicle: str | None = None
    prediction: str | None = None
    realtime: bool | None = None
    queue_length: int = 0
    worker: WorkerInfo | None = None
    t_s: float | None = Field(None, description="simulated (or vehicle) time of the snapshot [s]")
    pose: PoseOut | None = None
    speed_mps: float | None = None
    v_max: float | None = Field(None, description="the running trial's speed limit [m/s]")
    goal: list[float] | None = Field(None, description="goal [x, y] in the world frame [m]")
    distance_to_goal_m: float | None = None
    path: list[list[float]] | None = Field(None, description="latest smoothed path, decimated, [[x, y], ...] [m]")
    stage_ms: dict[str, float] = Field(default_factory=dict, description="latest compute time per stage [ms]")
    rates: dict[str, float] = Field(default_factory=dict,
                                    description="replan_hz (wall clock) and realtime_factor (sim s per wall s)")
    updated_at: float | None = Field(None, description="wall-clock time of the snapshot [s since the epoch]")


# ---------------------------------------------------------------- trials


class TrialCreate(Strict):
    """One trial: a mission file name, or an explicit world (with start/goal on a map)."""

    mission: Name | None = Field(None, description="a mission file in missions/ (name or name.toml)")
    world: Name | None = Field(None, description="GENERATOR:SEED (e.g. straight:3) or a shipped map NAME[@SEED]")
    start: tuple[Finite, Finite, Finite] | None = Field(None, description="start pose [x m, y m, yaw rad]; maps only")
    goal: tuple[Finite, Finite] | None = Field(None, description="goal [x, y] [m]; maps only; vehicle 'vesc': "
                                               "required, in the mapper's frame")
    v_max: Finite | None = Field(None, gt=0, description="speed limit [m/s], at most the server's ceiling")
    prediction: Name | None = Field(None, description="none | oracle | known-map | a model id (GET /api/models)")
    seed: int | None = Field(None, ge=0, le=2**31 - 1)
    timeout_s: Finite | None = Field(None, gt=0, le=3600, description="simulated time limit [s]")
    latency: LatencyMode | None = None
    vehicle: Literal["sim", "vesc"] = Field("sim", description="'vesc': the real car (a goal, no mission/world; "
                                            "see GET /api/hardware)")
    realtime: bool = Field(True, description="run in real time (pace 1.0) so an operator can watch; "
                                             "false: as fast as the CPU allows")
    name: str = Field("", max_length=200)

    @model_validator(mode="after")
    def _one_source(self) -> TrialCreate:
        if self.vehicle == "vesc":  # the real world: a goal only (server/hardware.py checks the rest)
            return self
        if (self.mission is None) == (self.world is None):
            raise ValueError("give exactly one of 'mission' or 'world'")
        return self


class TrialPublic(BaseModel):
    id: int
    state: TrialState
    name: str
    vehicle: str
    mission: str | None
    world: str
    v_max: float
    prediction: str
    model: str | None
    seed: int
    realtime: bool
    outcome: Outcome | None = Field(description="the operator's outcome when recorded, else the automatic one")
    automatic_outcome: Outcome | None
    operator_outcome: Outcome | None
    notes: str
    message: str
    metrics: dict[str, Any] | None
    has_log: bool
    experiment_id: int | None
    cell: int | None
    trial_index: int | None
    config: dict[str, Any]
    created_at: Utc
    started_at: Utc | None
    finished_at: Utc | None
    outcome_recorded_at: Utc | None
    awaiting_outcome: bool = Field(False, description="done without an outcome (a hardware trial the operator "
                                                      "ended, or that reached its goal): PUT .../outcome records one")


class TrialPage(BaseModel):
    items: list[TrialPublic]
    total: int
    limit: int
    offset: int


class OutcomeUpdate(Strict):
    """An operator's judgement of a finished trial (null outcome clears the override)."""

    outcome: Outcome | None
    notes: str | None = Field(None, max_length=10_000, description="replaces the notes when given")


class AbortPublic(BaseModel):
    trial: TrialPublic
    detail: str


# ---------------------------------------------------------------- live controls


class EstopPublic(BaseModel):
    engaged: bool
    trial_id: int | None = None
    acknowledged: bool = Field(False, description="the running trial's loop commanded the brake")
    braking: bool = False
    t_s: float | None = Field(None, description="sim time of the trial's latest snapshot at the ack [s]")
    speed_mps: float | None = None
    latency_ms: float | None = Field(None, description="request forwarded -> brake commanded, wall clock [ms]")


class VMaxUpdate(Strict):
    v_max: Finite = Field(gt=0, description="new speed limit [m/s], in (0, ceiling]")


class GoalUpdate(Strict):
    goal: tuple[Finite, Finite] = Field(description="new goal [x, y] in the world frame [m]")


class ControlPublic(BaseModel):
    trial_id: int
    applied: bool
    detail: str


# ---------------------------------------------------------------- experiments


class MatrixIn(Strict):
    prediction: list[Name] = Field(min_length=1, max_length=20)
    v_max: list[Annotated[Finite, Field(gt=0)]] = Field(min_length=1, max_length=20)


class CellIn(Strict):
    prediction: Name = "none"
    v_max: Finite = Field(3.0, gt=0)
    label: str = Field("", max_length=200)
    latency: LatencyMode = "measured"


class ExperimentCreate(Strict):
    """An experiment file name from missions/, or a matrix/cells body (as the TOML files hold)."""

    file: Name | None = Field(None, description="an experiment file in missions/")
    name: str = Field("", max_length=200)
    description: str = Field("", max_length=2000)
    worlds: list[Name] | None = Field(None, max_length=50, description="generator families or shipped map names")
    trials: int | None = Field(None, ge=1, le=1000, description="trials per cell (overrides the file's)")
    seed: int = Field(0, ge=0, le=2**31 - 1)
    world_seed_offset: int = Field(10_000, ge=0, le=2**31 - 1)
    timeout_s: Finite = Field(60.0, gt=0, le=3600)
    matrix: MatrixIn | None = None
    cells: list[CellIn] | None = Field(None, max_length=50)

    @model_validator(mode="after")
    def _source(self) -> ExperimentCreate:
        if self.file is not None:
            if self.matrix is not None or self.cells is not None or self.worlds is not None:
                raise ValueError("give either 'file' or a body with worlds and matrix/cells, not both")
        elif not self.worlds or (self.matrix is None and not self.cells):
            raise ValueError("a body experiment needs 'worlds' and 'matrix' and/or 'cells' (or give 'file')")
        return self


class CellSummaryOut(BaseModel):
    label: str
    prediction: str
    v_max: float
    n: int
    successes: int
    rate: float
    ci_low: float = Field(description="95% Wilson interval, lower bound")
    ci_high: float
    mean_time_to_goal_s: float | None
    outcomes: dict[str, int]


class ExperimentPublic(BaseModel):
    id: int
    name: str
    source: str
    state: ExperimentState
    n_trials: int
    progress: dict[str, int] = Field(description="trials per state: queued, running, done")
    cells: list[CellSummaryOut] = Field(description="Table-I-style summary over the finished trials")
    spec: dict[str, Any]
    created_at: Utc
    finished_at: Utc | None


# ---------------------------------------------------------------- missions and models


class MissionPublic(BaseModel):
    name: str
    kind: Literal["mission", "experiment"]
    description: str = ""
    world: str | None = None
    v_max: float | None = None
    prediction: str | None = None
    cells: int | None = None
    trials: int | None = None
    error: str | None = Field(None, description="why the file does not load, if it does not")


class ModelPublic(BaseModel):
    id: str
    kind: Literal["builtin", "learned"]
    description: str
    path: str | None
    created_at: Utc


class HardwarePublic(BaseModel):
    """Whether vehicle 'vesc' trials can run here, and where the car and the mapper bridge are."""

    configured: bool
    detail: str
    config_file: str | None = Field(None, description="the racecar.toml in use (None: the shipped one)")
    vesc_port: str | None = None
    vesc_port_present: bool | None = Field(None, description="the serial device exists now")
    bridge: str | None = Field(None, description="host:port the mapper bridge listens on during a trial")
    frame_id: str | None = Field(None, description="the fixed frame of poses, maps and hardware goals")
