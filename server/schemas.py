"""Request and response schemas (pydantic), kept apart from the database tables (server/tables.py).

One family per resource: ``*Create`` / ``*Update`` bodies (unknown fields rejected, sizes and
ranges bounded) and ``*Public`` responses. Units are in the field names and descriptions.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from server.tables import ExperimentState, TrialSource, TrialState
from stack.runtime.outcome import FailureReason, Outcome

# Numbers of requests are strict (issue 22, item 6): a float field takes a JSON number (an integer
# too) and nothing else, no true/"3"; NaN, Infinity and 1e309 (inf once parsed) are refused.
Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Int = Annotated[int, Field(strict=True)]
Name = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.@:-]*$")]
ConfigName = Annotated[str, Field(min_length=3, max_length=200, pattern=r"^[a-z_][a-z0-9_]*(\.[a-z_][a-z0-9_]*)+$")]
# The outcome vocabulary is the runtime's enum (``interrupted`` included: only the server sets it);
# OpenAPI shows it as the ``Outcome`` enum, and GET /api/vocabulary serves it to the console.
OutcomeName = Outcome
LatencyMode = Literal["measured", "budget"]  # TrialSpec.latency / LoopConfig.latency
Utc = Annotated[datetime, AfterValidator(lambda d: d.replace(tzinfo=UTC) if d.tzinfo is None else d)]


def _surrogate_free(value: Any, where: str) -> None:
    """Raise for a string (or a list of them) holding a lone UTF-16 surrogate: it cannot be stored or
    sent. Objects inside are nested bodies (``Strict`` too), which check their own fields."""
    if isinstance(value, str):
        if any("\ud800" <= ch <= "\udfff" for ch in value):
            raise ValueError(f"{where}: the text holds a lone UTF-16 surrogate (not valid Unicode)")
    elif isinstance(value, list | tuple):
        for v in value:
            _surrogate_free(v, where)


class Strict(BaseModel):
    """A request body: unknown fields refused, every string valid Unicode (no lone surrogates)."""

    model_config = ConfigDict(extra="forbid")

    @field_validator("*", mode="before")
    @classmethod
    def _valid_unicode(cls, value: Any, info: ValidationInfo) -> Any:
        _surrogate_free(value, str(info.field_name))
        return value


# ---------------------------------------------------------------- health and status


class WorkerFault(BaseModel):
    """The worker's latest fault (docs/reliability.md)."""

    kind: Literal["hung", "died"] = Field(description=
        "hung: no heartbeat for the hang timeout; died: the process exited")
    at: float = Field(description="when it was handled (the hung worker killed) [s since the epoch]")
    pid: int | None = Field(None, description="the faulty worker process's id")
    silent_s: float | None = Field(None, description="how long the hung worker had sent nothing [s]")
    phase: Literal["idle", "setup", "driving"] | None = Field(None, description=
        "what the hung worker's trial was doing: idle (none), setup (dispatched, its loop had not ticked: "
        "the car at rest, allowed worker_setup_timeout_s), driving; None for a death")
    detail: str = Field(description="what happened, in a sentence")


class WorkerInfo(BaseModel):
    alive: bool = Field(description="the worker process exists")
    ready: bool = Field(description="it has started and takes trials")
    pid: int | None = Field(description="its process id (None before the first start)")
    restarts: int = Field(description="how often the supervisor restarted it since the server started")
    hung: bool = Field(False, description="declared hung (no heartbeat for the hang timeout): being restarted")
    hangs: int = Field(0, description="how often it was declared hung and killed")
    heartbeat_age_s: float | None = Field(None, description="time since the worker last sent anything [s]")
    last_fault: WorkerFault | None = Field(None, description="the latest fault, None when none happened")


class StorageInfo(BaseModel):
    ok: bool = Field(description="the database and the log folder take writes")
    error: str | None = Field(None, description="the latest storage fault (e.g. a full disk); None when healthy")
    unrecorded: list[int] = Field(default_factory=list, description="trials ended but not yet recorded (retried)")
    estop_stored: bool = Field(True, description="the e-stop latch in memory is stored durably")


class HealthPublic(BaseModel):
    status: Literal["ok", "degraded"] = Field(description="degraded: the worker is hung or restarting, or "
                                              "storage failed (see worker and storage)")
    version: str = Field(description="the prednav package version serving")
    database: str = Field(description='"ok" when a query answered')
    worker: WorkerInfo | None = Field(description="the trial worker; None when the server runs without one")
    storage: StorageInfo | None = Field(None, description="storage health (database, logs)")
    estop: bool | None = Field(None, description="the e-stop latch (stored; survives restarts)")


class PoseOut(BaseModel):
    x: float = Field(description="[m], world frame")
    y: float = Field(description="[m], world frame")
    yaw: float = Field(description="heading [rad], counter-clockwise from +x")


class StatusPublic(BaseModel):
    """The run state and the running trial's latest snapshot (sent every replan, 5 Hz sim time)."""

    state: Literal["idle", "running"] = Field(description="running: a trial is in the worker now")
    estop: bool = Field(description="the e-stop latch is engaged (nothing starts until cleared)")
    trial_id: int | None = Field(None, description="the running trial's id")
    vehicle: str | None = Field(None, description="the running trial's vehicle: sim or vesc")
    prediction: str | None = Field(None, description="the running trial's prediction mode")
    realtime: bool | None = Field(None, description="the running trial is paced to real time")
    queue_length: int = Field(0, description="trials waiting for the worker")
    accepting: bool = Field(True, description="queued trials may start (false while shutting down or after a "
                            "storage fault)")
    storage: StorageInfo | None = Field(None, description="storage health (database, logs)")
    worker: WorkerInfo | None = Field(None, description="the trial worker process")
    t_s: float | None = Field(None, description="simulated (or vehicle) time of the snapshot [s]")
    pose: PoseOut | None = Field(None, description="the car's pose at the snapshot")
    speed_mps: float | None = Field(None, description="the car's speed at the snapshot [m/s]")
    v_max: float | None = Field(None, description="the running trial's speed limit [m/s]")
    goal: list[float] | None = Field(None, description="goal [x, y] in the world frame [m]")
    goal_yaw: float | None = Field(None, description="the goal's heading, when the operator gave one (PUT /api/goal) "
                                   "[rad]")
    distance_to_goal_m: float | None = Field(None, description="straight-line distance to the goal [m]")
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
    seed: Int | None = Field(None, ge=0, le=2**31 - 1,
        description="seed of sensor noise and planner randomness (default: the mission's, else 0)")
    timeout_s: Finite | None = Field(None, gt=0, le=3600, description="simulated time limit [s]")
    latency: LatencyMode | None = Field(None,
        description="stage latencies: measured compute times or fixed budgets (deterministic)")
    vehicle: Literal["sim", "vesc"] = Field("sim", description="'vesc': the real car (a goal, no mission/world; "
                                            "see GET /api/hardware)")
    realtime: bool = Field(True, description="run in real time (pace 1.0) so an operator can watch; "
                                             "false: as fast as the CPU allows")
    name: str = Field("", max_length=200, description="a label shown in History")
    config: dict[ConfigName, bool | Int | Finite | Annotated[str, Field(max_length=200)]] = Field(
        default_factory=dict, max_length=64,
        description="StackConfig overrides, flat: {\"SECTION.FIELD\": value}, over the mission's own (as "
                    "`prednav trial --set SECTION.FIELD=VALUE`), e.g. {\"transcription.hold_on_failure\": true}")

    @model_validator(mode="after")
    def _one_source(self) -> TrialCreate:
        if self.vehicle == "vesc":  # the real world: a goal only (server/hardware.py checks the rest)
            if self.config:
                raise ValueError("'config' overrides are for simulated trials; the car's configuration is "
                                 "its racecar.toml (GET /api/hardware)")
            return self
        if (self.mission is None) == (self.world is None):
            raise ValueError("give exactly one of 'mission' or 'world'")
        return self


ConfigScalar = bool | int | float | str | None  # a StackConfig field's value in a flat override


class StageLatencyOut(BaseModel):
    """Compute time of one stage over a trial (stack.runtime.outcome.StageLatency) [ms]."""

    p50: float = Field(description="median [ms]")
    p95: float = Field(description="95th percentile [ms]")
    max: float = Field(description="largest [ms]")


class TrialMetrics(BaseModel):
    """A trial's figures: ``TrialResult.summary()`` (stack/runtime/outcome.py) without message and
    log path, which have their own fields. Unknown keys of older rows are ignored."""

    model_config = ConfigDict(extra="ignore")

    outcome: Outcome | None = Field(None, description="the automatic outcome (None: a hardware trial awaiting the "
                                    "operator's)")
    time_to_goal_s: float | None = Field(None,
        description="loop time until the goal was reached; None unless it was [s]")
    path_length_m: float = Field(description="distance driven [m]")
    max_speed_mps: float = Field(description="top speed [m/s]")
    mean_speed_mps: float = Field(description="mean speed over the trial [m/s]")
    min_clearance_m: float = Field(description="smallest footprint clearance to the ground truth (car: to the "
                                   "observed map) [m]")
    duration_s: float = Field(description="loop time until the trial ended (simulated; wall clock on the car) [s]")
    replans: int = Field(description="replanning cycles (5 Hz of loop time)")
    plan_failures: int = Field(description="replanning cycles without a usable plan")
    recoveries: int = Field(0, description="backing-up manoeuvres out of a dead stop")
    dt_solves: int = Field(0, description="direct-transcription solver calls (a failed first solve adds a retry)")
    dt_failures: int = Field(0, description="of those, the ones that did not succeed")
    dt_failure_rate: float = Field(0.0, description="dt_failures / dt_solves (0 without any)")
    unknown_share: float = Field(description="share of planned DT knots in unknown space of the observed map")
    predicted_share: float = Field(description="share of planned DT knots in predicted (not observed) space")
    predicted_occupied_share: float = Field(0.0, description="of those, the share in cells predicted occupied "
                                            "(the only ones that can change a plan: unknown space is free to it)")
    predicted_free_share: float = Field(0.0, description="of those, the share in cells predicted free")
    realtime_factor: float | None = Field(None, description="simulated seconds per wall-clock second (None: not "
                                          "finite, or a hardware trial, which runs in real time)")
    mean_tracking_error_m: float = Field(description="mean position error to the active reference [m]")
    max_tracking_error_m: float = Field(description="largest position error to the active reference [m]")
    model: str | None = Field(None, description="the predictor actually used")
    goal_reached: bool | None = Field(None, description="hardware trials: the mapper's odometry put the car "
                                      "within the goal tolerance")
    reason: str | None = Field(None, description="hardware trials: why it failed (a FailureReason), None when "
                               "it ended normally")
    stage_latency_ms: dict[str, StageLatencyOut] = Field(default_factory=dict,
                                                         description="compute time per stage name [ms]")


METRIC_FIELDS = [name for name in TrialMetrics.model_fields  # the CSV columns of GET /api/trials.csv
                 if name not in ("outcome", "model", "stage_latency_ms", "goal_reached", "reason")]


def _flat(config: Any, prefix: str = "") -> dict[str, Any]:
    """Nested StackConfig overrides -> {"SECTION.FIELD": scalar} (stack.runtime.provenance's form)."""
    from stack.runtime.provenance import flat_overrides

    return flat_overrides(config, prefix) if isinstance(config, dict) else {}


# A spec's nested StackConfig overrides, shown flat ({"SECTION.FIELD": value}) in responses
FlatConfig = Annotated[dict[str, ConfigScalar], BeforeValidator(_flat)]


class MissionWorldOut(BaseModel):
    """Where a simulated trial runs (stack.runtime.missions.MissionWorld)."""

    model_config = ConfigDict(extra="ignore")

    generator: str | None = Field(None, description="a generator family (with seed), e.g. l_turn")
    seed: int = Field(0, description="the generator's seed, or the seed that picks start/goal on a map")
    map: str | None = Field(None, description="a map: a shipped name or a YAML path")
    start: list[float] | None = Field(None, description="explicit start [x m, y m, yaw rad] (maps only)")
    goal: list[float] | None = Field(None, description="explicit goal [x m, y m] (maps only)")


class TrialConfigOut(BaseModel):
    """The spec a trial ran with: a simulated TrialSpec (``world``) or a hardware one (``goal_xy``,
    ``hardware``). ``config`` holds the StackConfig overrides, flat."""

    model_config = ConfigDict(extra="ignore")

    world: MissionWorldOut | None = Field(None, description="simulated trials: the world")
    goal_xy: list[float] | None = Field(None, description="hardware trials: the goal [x, y] in the mapper's frame [m]")
    v_max: float = Field(description="speed limit [m/s]")
    prediction: str = Field(description="the prediction mode asked for")
    seed: int = Field(0, description="seed of sensor noise and planner randomness")
    timeout_s: float = Field(description="time limit [s] (simulated; wall clock on the car)")
    latency: LatencyMode | None = Field(None, description="simulated trials: measured or budget stage latencies")
    name: str = Field("", description="the trial's label")
    config: FlatConfig = Field(default_factory=dict, description="StackConfig overrides, flat: "
                               "{\"SECTION.FIELD\": value}")
    hardware: dict[str, Any] | None = Field(None, description="hardware trials: the racecar.toml in effect (VESC, "
                                            "safety, mapper bridge; docs/hardware.md)")


class TrialPublic(BaseModel):
    id: int = Field(description="the trial's id")
    state: TrialState = Field(description="queued, running or done")
    name: str = Field(description="the trial's label (an experiment's trials: EXPERIMENT/CELL/INDEX)")
    vehicle: str = Field(description="sim (the simulator) or vesc (the real car)")
    mission: str | None = Field(description="the mission file's name, when it came from one")
    world: str = Field(description="the world's label: GENERATOR:SEED or MAP[@SEED] (hardware: the mapper's map)")
    v_max: float = Field(description="speed limit [m/s]")
    prediction: str = Field(description="the prediction mode asked for")
    model: str | None = Field(description="the predictor actually used (None until it ran)")
    seed: int = Field(description="seed of sensor noise and planner randomness")
    realtime: bool = Field(description="paced to real time (else as fast as the CPU allows)")
    outcome: Outcome | None = Field(description="the operator's outcome when recorded, else the automatic one")
    automatic_outcome: Outcome | None = Field(description="what the runtime reported")
    reason: FailureReason | None = Field(None, description="why it did not succeed, machine-readable (GET "
                                         "/api/vocabulary: failure_reasons); None when it did, or before it ended")
    operator_outcome: Outcome | None = Field(description="what an operator recorded (PUT .../outcome)")
    notes: str = Field(description="the operator's notes")
    message: str = Field(description="why it ended as it did (e.g. what collided, an error's traceback)")
    metrics: TrialMetrics | None = Field(description="the trial's figures, once it ended (None for errors)")
    has_log: bool = Field(description="its telemetry log exists: GET .../log")
    experiment_id: int | None = Field(description="the experiment it belongs to")
    cell: int | None = Field(description="its experiment cell's index")
    trial_index: int | None = Field(description="its index within the cell")
    config: TrialConfigOut = Field(description="the spec it ran with (world, speed, prediction, seed, overrides)")
    source: TrialSource = Field(TrialSource.SERVER, description="server: queued here; cli: run by prednav trial / "
                                "experiment and recorded when it ended")
    code_version: str | None = Field(None, description="prednav version that ran it (+ git describe in a checkout)")
    overrides: dict[str, ConfigScalar] = Field(default_factory=dict, description="its StackConfig overrides, "
                                               "flat: {\"SECTION.FIELD\": value}")
    created_at: Utc = Field(description="when it was queued (CLI: when it started), UTC")
    started_at: Utc | None = Field(description="when it started, UTC")
    finished_at: Utc | None = Field(description="when it ended, UTC")
    outcome_recorded_at: Utc | None = Field(description="when the operator recorded the outcome, UTC")
    awaiting_outcome: bool = Field(False, description="done without an outcome (a hardware trial the operator "
                                                      "ended, or that reached its goal): PUT .../outcome records one")


class TrialPage(BaseModel):
    items: list[TrialPublic] = Field(description="this page of trials, in the requested order")
    total: int = Field(description="trials matching the filters, over all pages")
    limit: int = Field(description="the page size asked for")
    offset: int = Field(description="matching trials skipped before this page")


class OutcomeUpdate(Strict):
    """An operator's judgement of a finished trial (null outcome clears the override)."""

    outcome: Outcome | None = Field(description=
        "the operator's outcome; null clears it (the automatic one shows again)")
    notes: str | None = Field(None, max_length=10_000, description="replaces the notes when given")


class AbortPublic(BaseModel):
    trial: TrialPublic = Field(description="the trial after the request")
    detail: str = Field(description="what happens now, in a sentence")


# ---------------------------------------------------------------- live controls


class AuthPublic(BaseModel):
    ok: bool = Field(description="the bearer token is the server's")
    detail: str = Field(description="what the check found, in a sentence")


class EstopPublic(BaseModel):
    engaged: bool = Field(description="the e-stop latch is engaged")
    trial_id: int | None = Field(None, description="the trial that was running")
    acknowledged: bool = Field(False, description="the running trial's loop commanded the brake")
    braking: bool = Field(False, description="the car is braking now")
    t_s: float | None = Field(None, description="sim time of the trial's latest snapshot at the ack [s]")
    speed_mps: float | None = Field(None, description="the car's speed at the ack [m/s]")
    latency_ms: float | None = Field(None, description="request forwarded -> brake commanded, wall clock [ms]")
    persisted: bool = Field(True, description="the latch is stored durably (a restart comes up the same)")
    detail: str | None = Field(None, description="why the brake was not acknowledged, when it was not; or that "
                               "the trial had not started driving (acknowledged at once: its first tick brakes)")


class VMaxUpdate(Strict):
    v_max: Finite = Field(gt=0, description="new speed limit [m/s], in (0, ceiling]")


class GoalUpdate(Strict):
    goal: tuple[Finite, Finite] = Field(description="new goal [x, y] in the world frame [m]")
    yaw: Finite | None = Field(None, ge=-2 * math.pi, le=2 * math.pi,
                               description="the goal's heading [rad], as rviz's 2D goal pose: logged with the goal "
                               "and drawn; the planner plans to the position (the paper's goal, Sec. IV)")


class ControlPublic(BaseModel):
    trial_id: int = Field(description="the running trial")
    applied: bool = Field(description="the trial's loop took the change")
    detail: str = Field(description="what happened, in a sentence")


# ---------------------------------------------------------------- experiments


class MatrixIn(Strict):
    prediction: list[Name] = Field(min_length=1, max_length=20, description="prediction modes: one row of cells each")
    v_max: list[Annotated[Finite, Field(gt=0)]] = Field(min_length=1, max_length=20,
        description="speed limits [m/s]: one column of cells each")


class CellIn(Strict):
    prediction: Name = Field("none", description="the cell's prediction mode")
    v_max: Finite = Field(3.0, gt=0, description="the cell's speed limit [m/s]")
    label: str = Field("", max_length=200, description="the row name in summaries (default: from mode and speed)")
    latency: LatencyMode = Field("measured", description="stage latencies of the cell's trials")


class ComparisonIn(Strict):
    """Compare cell b against cell a, trial by trial (labels as the summary shows them)."""

    a: str = Field(min_length=1, max_length=300, description="cell a's label, e.g. 'none @ 4 m/s'")
    b: str = Field(min_length=1, max_length=300, description="cell b's label")


class ExperimentCreate(Strict):
    """An experiment file name from missions/, or a matrix/cells body (as the TOML files hold)."""

    file: Name | None = Field(None, description="an experiment file in missions/")
    name: str = Field("", max_length=200, description="the experiment's name (a file: its own)")
    description: str = Field("", max_length=2000, description="what it measures, in a sentence")
    worlds: list[Name] | None = Field(None, max_length=50, description="generator families or shipped map names")
    trials: Int | None = Field(None, ge=1, le=1000, description="trials per cell (overrides the file's)")
    seed: Int = Field(0, ge=0, le=2**31 - 1, description="base seed: trial i uses seed + i")
    world_seed_offset: Int = Field(10_000, ge=0, le=2**31 - 1,
        description="generated world i uses seed offset + i (not training seeds)")
    timeout_s: Finite = Field(60.0, gt=0, le=3600, description="simulated time limit of each trial [s]")
    matrix: MatrixIn | None = Field(None, description="cells as prediction x v_max")
    cells: list[CellIn] | None = Field(None, max_length=50, description="cells given one by one (after the matrix's)")
    comparisons: list[ComparisonIn] | None = Field(None, max_length=50,
        description="paired comparisons of cells by label (a file names its own)")

    @model_validator(mode="after")
    def _source(self) -> ExperimentCreate:
        if self.file is not None:
            if (self.matrix is not None or self.cells is not None or self.worlds is not None
                    or self.comparisons is not None):
                raise ValueError("give either 'file' or a body with worlds and matrix/cells, not both")
        elif not self.worlds or (self.matrix is None and not self.cells):
            raise ValueError("a body experiment needs 'worlds' and 'matrix' and/or 'cells' (or give 'file')")
        return self


class ExperimentProgress(BaseModel):
    """An experiment's trials per state."""

    queued: int = Field(0, description="waiting for the worker")
    running: int = Field(0, description="in the worker now")
    done: int = Field(0, description="ended")
    not_run: int = Field(0, description="of the ended, stopped by someone (aborted, interrupted): not in the rates")


class CellSpecOut(BaseModel):
    """One cell of an experiment (stack.runtime.missions.CellSpec)."""

    model_config = ConfigDict(extra="ignore")

    prediction: str = Field(description="the cell's prediction mode")
    v_max: float = Field(description="the cell's speed limit [m/s]")
    label: str = Field("", description="the row name in summaries (empty: from mode, speed and overrides)")
    latency: LatencyMode = Field("measured", description="stage latencies of the cell's trials")
    config: FlatConfig = Field(default_factory=dict, description="StackConfig overrides, flat: "
                               "{\"SECTION.FIELD\": value}")


class ComparisonOut(BaseModel):
    """A paired comparison an experiment names (stack.runtime.missions.Comparison): b against a."""

    a: str = Field(description="cell a's label")
    b: str = Field(description="cell b's label")


class ExperimentSpecOut(BaseModel):
    """What an experiment runs (stack.runtime.missions.ExperimentSpec)."""

    model_config = ConfigDict(extra="ignore")

    name: str = Field(description="its name")
    description: str = Field("", description="what it measures")
    cells: list[CellSpecOut] = Field(description="the cells (rows of the summary)")
    worlds: list[str] = Field(default_factory=list, description="generator families, shipped maps or map paths; "
                              "trial i runs on worlds[i % len(worlds)]")
    pairs: list[MissionWorldOut] = Field(default_factory=list, description="fixed map routes instead of worlds; "
                                         "trial i runs on pairs[i % len(pairs)]")
    trials: int = Field(description="trials per cell")
    seed: int = Field(0, description="base seed: trial i uses seed + i")
    world_seed_offset: int = Field(10_000, description="generated world i uses seed offset + i")
    timeout_s: float = Field(description="simulated time limit of each trial [s]")
    comparisons: list[ComparisonOut] = Field(default_factory=list, description="paired comparisons of cells")
    config: FlatConfig = Field(default_factory=dict, description="StackConfig overrides of every cell (under each "
                               "cell's own), flat: {\"SECTION.FIELD\": value}")


class CellSummaryOut(BaseModel):
    label: str = Field(description="the cell's row name")
    prediction: str = Field(description="the cell's prediction mode")
    v_max: float = Field(description="the cell's speed limit [m/s]")
    n: int = Field(description="finished trials")
    successes: int = Field(description="of them, successful")
    rate: float = Field(description="successes / n (0 when n is 0)")
    ci_low: float = Field(description="95% Wilson interval, lower bound")
    ci_high: float = Field(description="95% Wilson interval, upper bound")
    mean_time_to_goal_s: float | None = Field(description="over the successful trials [s]")
    outcomes: dict[str, int] = Field(description="trials per outcome name (the judged ones)")
    not_run: int = Field(0, description="trials stopped by someone (aborted, interrupted): left out of n and "
                         "the rate, counted here")


class PairedComparisonOut(BaseModel):
    """One of the experiment file's ``[[comparisons]]`` over the finished trials both cells ran
    (stack/runtime/batch/paired.py): the paired 2x2 table, exact McNemar p, time-to-goal difference."""

    a: str = Field(description="cell a's label")
    b: str = Field(description="cell b's label")
    pairs: int = Field(description="trial indices both cells finished")
    both: int = Field(description="pairs where both reached the goal")
    a_only: int = Field(description="pairs where only a did")
    b_only: int = Field(description="pairs where only b did")
    neither: int = Field(description="pairs where neither did")
    mcnemar_p: float = Field(description="exact two-sided McNemar p-value on (a_only, b_only)")
    time_pairs: int = Field(description="pairs both succeeded with a time to goal")
    time_diff_mean_s: float | None = Field(description="mean time to goal b - a over those [s]")
    time_diff_ci_s: tuple[float, float] | None = Field(description="its 95% bootstrap interval [s]")
    failures_a: dict[str, int] = Field(description="a's failures by reason (else outcome)")
    failures_b: dict[str, int] = Field(description="b's failures by reason (else outcome)")


class ExperimentPublic(BaseModel):
    id: int = Field(description="the experiment's id")
    name: str = Field(description="its name")
    source: str = Field(description=
        'the experiment file\'s name, "request" (a body), or "cli:FILE" (prednav experiment)')
    state: ExperimentState = Field(description="queued, running, done or aborted")
    n_trials: int = Field(description="trials in all (cells x trials per cell)")
    progress: ExperimentProgress = Field(description="trials per state: queued, running, done")
    cells: list[CellSummaryOut] = Field(description="Table-I-style summary over the finished trials")
    comparisons: list[PairedComparisonOut] = Field(default_factory=list,
                                                   description="the experiment's paired comparisons, if it names any")
    spec: ExperimentSpecOut = Field(description="what it runs: cells, worlds, trials per cell, seeds")
    code_version: str | None = Field(None, description="prednav version that queued or ran it")
    created_at: Utc = Field(description="when it was queued, UTC")
    finished_at: Utc | None = Field(description="when its last trial ended, UTC")


# ---------------------------------------------------------------- missions and models


class MissionPublic(BaseModel):
    name: str = Field(description="the file's name without .toml (what POST /api/trials or /api/experiments names)")
    kind: Literal["mission", "experiment"] = Field(description="mission: one trial; experiment: a batch")
    description: str = Field("", description="the file's description")
    world: str | None = Field(None, description="a mission's world label")
    v_max: float | None = Field(None, description="a mission's speed limit [m/s]")
    prediction: str | None = Field(None, description="a mission's prediction mode")
    cells: int | None = Field(None, description="an experiment's cells")
    trials: int | None = Field(None, description="an experiment's trials per cell")
    error: str | None = Field(None, description="why the file does not load, if it does not")


class ModelPublic(BaseModel):
    id: str = Field(description="the name a trial's prediction uses")
    kind: Literal["builtin", "learned"] = Field(description=
        "builtin: a mode without weights; learned: a U-Net checkpoint")
    description: str = Field(description="what it is, in a sentence")
    path: str | None = Field(description="the checkpoint file (learned models)")
    created_at: Utc = Field(description="when the server first saw it, UTC")


class HardwarePublic(BaseModel):
    """Whether vehicle 'vesc' trials can run here, and where the car and the mapper bridge are."""

    configured: bool = Field(description="vehicle 'vesc' trials can run here")
    detail: str = Field(description="what is configured, or how to configure it")
    config_file: str | None = Field(None, description="the racecar.toml in use (None: the shipped one)")
    vesc_port: str | None = Field(None, description="the VESC's serial device")
    vesc_port_present: bool | None = Field(None, description="the serial device exists now")
    bridge: str | None = Field(None, description="host:port the mapper bridge listens on during a trial")
    frame_id: str | None = Field(None, description="the fixed frame of poses, maps and hardware goals")
