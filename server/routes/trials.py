"""Trials: create (queued, then run by the worker), list with filters (as JSON pages or one CSV),
read, abort, record the operator's outcome, stream the telemetry log.

The list holds the server's own trials and those ``prednav trial`` / ``prednav experiment``
recorded into the same data dir (``source`` "cli"; server/history.py)."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path as FilePath
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, HTTPException, Path, Query, Request, status
from fastapi.responses import Response, StreamingResponse
from sqlalchemy import ColumnElement, func, select
from sqlalchemy.orm import InstrumentedAttribute, Session

from server.deps import RequireToken, SessionDep, SettingsDep, SupervisorDep
from server.errors import AUTH_RESPONSES, ErrorBody
from server.hardware import HARDWARE_WORLD, build_hardware_trial
from server.messages import Abort
from server.registry import prediction_modes
from server.schemas import (
    METRIC_FIELDS,
    AbortPublic,
    OutcomeUpdate,
    TrialConfigOut,
    TrialCreate,
    TrialMetrics,
    TrialPage,
    TrialPublic,
)
from server.settings import Settings
from server.specs import check_runnable, load_named_mission, parse_world, spec_to_dict
from server.tables import Trial, TrialSource, TrialState, utcnow
from stack.core import ConfigError
from stack.core.config import merge_overrides, nest_overrides
from stack.runtime.missions import TrialSpec
from stack.runtime.outcome import FailureReason, Outcome
from stack.runtime.provenance import code_version, flat_overrides

router = APIRouter(tags=["trials"])

TrialId = Annotated[int, Path(ge=1, le=2**53, description="the trial's id")]
LOG_CHUNK = 64 * 1024
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"description": "no such trial", "model": ErrorBody}}
TrialSort = Literal["id", "-id", "created_at", "-created_at", "v_max", "-v_max", "outcome", "-outcome",
                    "prediction", "-prediction", "world", "-world", "reason", "-reason", "state", "-state",
                    "time_to_goal_s", "-time_to_goal_s", "max_speed_mps", "-max_speed_mps"]


def _reason(stored: str | None) -> FailureReason | None:
    """The stored reason, None for a name this version does not know (a row from another version)."""
    try:
        return None if stored is None else FailureReason(stored)
    except ValueError:
        return None


def trial_public(t: Trial) -> TrialPublic:
    return TrialPublic(
        id=t.id, state=t.state, name=t.name, vehicle=t.vehicle, mission=t.mission, world=t.world, v_max=t.v_max,
        prediction=t.prediction, model=t.model, seed=t.seed, realtime=t.pace > 0, outcome=t.effective_outcome,
        automatic_outcome=t.outcome, reason=_reason(t.reason), operator_outcome=t.operator_outcome, notes=t.notes,
        message=t.message,
        metrics=TrialMetrics.model_validate(t.metrics) if t.metrics else None,
        has_log=bool(t.log_path and FilePath(t.log_path).is_file()),
        experiment_id=t.experiment_id, cell=t.cell, trial_index=t.trial_index,
        config=TrialConfigOut.model_validate(t.config), source=t.source, code_version=t.code_version,
        overrides=t.overrides if t.overrides is not None else flat_overrides(t.config.get("config") or {}),
        created_at=t.created_at, started_at=t.started_at, finished_at=t.finished_at,
        outcome_recorded_at=t.outcome_recorded_at,
        awaiting_outcome=t.state == TrialState.DONE.value and t.effective_outcome is None)


def get_trial_or_404(session: Session, trial_id: int) -> Trial:
    t = session.get(Trial, trial_id)
    if t is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no trial with id {trial_id}")
    return t


def build_spec(body: TrialCreate, settings: Settings) -> TrialSpec:
    """The TrialSpec a request asks for; ConfigError/UnknownNameError/InvalidPoseError say why not."""
    if body.mission is not None:
        if body.start is not None or body.goal is not None:
            raise ConfigError("'start'/'goal' go with 'world'; a mission file sets its own")
        spec = load_named_mission(settings.missions_dir, body.mission)
    else:
        spec = TrialSpec(world=parse_world(str(body.world), body.start, body.goal))
    overrides: dict[str, Any] = {
        k: v for k, v in (("v_max", body.v_max), ("prediction", body.prediction), ("seed", body.seed),
                          ("timeout_s", body.timeout_s), ("latency", body.latency), ("name", body.name or None))
        if v is not None}
    if body.config:
        overrides["config"] = merge_overrides(spec.config, nest_overrides(body.config, "config: "))
    spec = dataclasses.replace(spec, **overrides)
    check_runnable([(spec.prediction, spec.v_max)], prediction_modes(settings.home), settings.v_max_ceiling)
    from stack.runtime.trial import build_world, trial_config

    build_world(spec, trial_config(spec))  # the world exists; explicit start/goal are free and on the map
    return spec


@router.post("/trials", status_code=status.HTTP_201_CREATED, dependencies=[RequireToken],
             operation_id="createTrial", summary="Queue a trial",
             responses={**AUTH_RESPONSES, 422: {"description": "bad input, or vehicle 'vesc' while no VESC is "
                                                "configured", "model": ErrorBody}})
def create_trial(body: TrialCreate, request: Request, session: SessionDep, settings: SettingsDep) -> TrialPublic:
    """Queue one trial; the worker starts it when nothing else runs (real time unless realtime=false)."""
    if body.vehicle == "vesc":  # the car (server/hardware.py); no VESC configured: a 422 that says how
        hw_spec, config = build_hardware_trial(body, settings)
        t = Trial(state=TrialState.QUEUED.value, priority=0, name=hw_spec.name, vehicle="vesc", mission=None,
                  world=HARDWARE_WORLD, v_max=hw_spec.v_max, prediction=hw_spec.prediction, seed=hw_spec.seed,
                  pace=1.0, config=config, notes="", message="", overrides={})
    else:
        spec = build_spec(body, settings)
        t = Trial(state=TrialState.QUEUED.value, priority=0, name=spec.name, vehicle=body.vehicle,
                  mission=body.mission.removesuffix(".toml") if body.mission else None, world=spec.world.label,
                  v_max=spec.v_max, prediction=spec.prediction, seed=spec.seed,
                  pace=1.0 if body.realtime else 0.0, config=spec_to_dict(spec), notes="", message="",
                  overrides=flat_overrides(spec.config))
    t.source, t.code_version = TrialSource.SERVER.value, code_version()
    session.add(t)
    session.commit()
    request.app.state.supervisor.wake()
    return trial_public(t)


def _naive_utc(d: datetime) -> datetime:
    return d.astimezone(UTC).replace(tzinfo=None) if d.tzinfo is not None else d


@dataclass(frozen=True, slots=True)
class TrialQuery:
    """The History page's filters, shared by GET /api/trials and GET /api/trials.csv."""

    conditions: tuple[ColumnElement[bool], ...]
    sort: str


def trial_query(
    outcome: Annotated[Outcome | None, Query(description="the operator's outcome when recorded, else the "
                                             "automatic one")] = None,
    state: Annotated[TrialState | None, Query(description="queued, running or done")] = None,
    prediction: Annotated[str | None, Query(max_length=100, description="the prediction mode asked for")] = None,
    world: Annotated[str | None, Query(max_length=300, description="the world's label, e.g. l_turn:3")] = None,
    world_contains: Annotated[str | None, Query(max_length=300, description="the world's label contains this "
                                                "(case-insensitive), e.g. building_31 for every route on it")] = None,
    vehicle: Annotated[Literal["sim", "vesc"] | None, Query(description="simulated or the real car")] = None,
    source: Annotated[TrialSource | None, Query(description="server (queued here) or cli (recorded by prednav "
                                                "trial / experiment)")] = None,
    v_max: Annotated[float | None, Query(ge=0, le=100, description="exact v_max [m/s]")] = None,
    v_max_min: Annotated[float | None, Query(ge=0, le=100, description="v_max at least [m/s]")] = None,
    v_max_max: Annotated[float | None, Query(ge=0, le=100, description="v_max at most [m/s]")] = None,
    experiment_id: Annotated[int | None, Query(ge=1, le=2**53, description="trials of this experiment")] = None,
    created_after: Annotated[datetime | None, Query(description="created at or after (ISO 8601; naive = UTC)")] = None,
    created_before: Annotated[datetime | None, Query(description="created at or before (ISO 8601; naive = UTC)")
                              ] = None,
    sort: Annotated[TrialSort, Query(description="column to order by; a leading '-' for descending")] = "-id",
) -> TrialQuery:
    if v_max_min is not None and v_max_max is not None and v_max_min > v_max_max:
        raise ConfigError(f"v_max_min ({v_max_min:g}) is above v_max_max ({v_max_max:g}): no trial could match")
    if created_after is not None and created_before is not None and \
            _naive_utc(created_after) > _naive_utc(created_before):
        raise ConfigError(f"created_after ({created_after.isoformat()}) is after created_before "
                          f"({created_before.isoformat()}): no trial could match")
    conds: list[ColumnElement[bool]] = []
    if world_contains:
        conds.append(Trial.world.contains(world_contains, autoescape=True))
    if outcome is not None:
        conds.append(func.coalesce(Trial.operator_outcome, Trial.outcome) == outcome.value)
    state_value = state.value if state is not None else None
    source_value = source.value if source is not None else None
    for col, value in ((Trial.state, state_value), (Trial.prediction, prediction), (Trial.world, world),
                       (Trial.vehicle, vehicle), (Trial.experiment_id, experiment_id), (Trial.source, source_value)):
        if value is not None:
            conds.append(col == value)
    if v_max is not None:
        conds.append(Trial.v_max.between(v_max - 1e-6, v_max + 1e-6))
    if v_max_min is not None:
        conds.append(Trial.v_max >= v_max_min)
    if v_max_max is not None:
        conds.append(Trial.v_max <= v_max_max)
    if created_after is not None:
        conds.append(Trial.created_at >= _naive_utc(created_after))
    if created_before is not None:
        conds.append(Trial.created_at <= _naive_utc(created_before))
    return TrialQuery(tuple(conds), sort)


TrialQueryDep = Annotated[TrialQuery, Depends(trial_query)]


def _select_trials(session: Session, q: TrialQuery, limit: int, offset: int) -> list[Trial]:
    keys: dict[str, ColumnElement[Any] | InstrumentedAttribute[Any]] = {
        "id": Trial.id, "created_at": Trial.created_at, "v_max": Trial.v_max, "prediction": Trial.prediction,
        "world": Trial.world, "outcome": func.coalesce(Trial.operator_outcome, Trial.outcome), "reason": Trial.reason,
        "state": Trial.state, "time_to_goal_s": func.json_extract(Trial.metrics, "$.time_to_goal_s"),
        "max_speed_mps": func.json_extract(Trial.metrics, "$.max_speed_mps")}
    key = keys[q.sort.lstrip("-")]
    order = key.desc() if q.sort.startswith("-") else key.asc()
    return list(session.scalars(select(Trial).where(*q.conditions).order_by(key.is_(None), order, Trial.id.desc())
                                .limit(limit).offset(offset)).all())


@router.get("/trials", operation_id="listTrials", summary="List trials")
def list_trials(
    session: SessionDep,
    query: TrialQueryDep,
    limit: Annotated[int, Query(ge=1, le=500, description="page size")] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9, description="skip this many matching trials")] = 0,
) -> TrialPage:
    """Trials (the server's and CLI-recorded ones), newest first unless ``sort`` says otherwise, one page
    at a time; ``total`` counts every match. ``outcome`` matches the operator's outcome when recorded,
    else the automatic one."""
    total = session.scalar(select(func.count()).select_from(Trial).where(*query.conditions)) or 0
    rows = _select_trials(session, query, limit, offset)
    return TrialPage(items=[trial_public(t) for t in rows], total=total, limit=limit, offset=offset)


CSV_COLUMNS = ["id", "created_at", "finished_at", "state", "source", "vehicle", "name", "mission", "world", "seed",
               "v_max", "prediction", "model", "outcome", "automatic_outcome", "reason", "operator_outcome",
               "experiment_id", "cell", "trial_index", "code_version", "overrides", *METRIC_FIELDS, "notes", "message"]
CSV_MAX_ROWS = 100_000


def _csv_row(t: TrialPublic) -> list[object]:
    m = t.metrics.model_dump() if t.metrics is not None else {}
    base = t.model_dump(mode="json")
    out: list[object] = []
    for col in CSV_COLUMNS:
        if col == "overrides":
            out.append(json.dumps(t.overrides, sort_keys=True) if t.overrides else "")
        elif col in METRIC_FIELDS:
            out.append("" if m.get(col) is None else m[col])
        else:
            out.append("" if base.get(col) is None else base[col])
    return out


@router.get("/trials.csv", response_class=Response, operation_id="exportTrialsCsv",
            summary="Export trials as CSV",
            responses={200: {"content": {"text/csv": {}}, "description": "one row per trial, with a header row"}})
def trials_csv(
    session: SessionDep,
    query: TrialQueryDep,
    limit: Annotated[int, Query(ge=1, le=CSV_MAX_ROWS, description="at most this many rows")] = 10_000,
    offset: Annotated[int, Query(ge=0, le=10**9, description="skip this many matching trials")] = 0,
) -> Response:
    """The trials GET /api/trials lists for the same filters and sort, as one CSV file (columns: the
    trial's fields, its config overrides as JSON, then its metrics), for a spreadsheet or pandas."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(CSV_COLUMNS)
    for t in _select_trials(session, query, limit, offset):
        w.writerow(_csv_row(trial_public(t)))
    return Response(buf.getvalue(), media_type="text/csv",
                    headers={"Content-Disposition": 'attachment; filename="trials.csv"'})


@router.get("/trials/{trial_id}", responses=NOT_FOUND, operation_id="getTrial", summary="Get a trial")
def get_trial(trial_id: TrialId, session: SessionDep) -> TrialPublic:
    """One trial: what ran (world, seed, config, code version, model), its state, outcome and metrics."""
    return trial_public(get_trial_or_404(session, trial_id))


@router.post("/trials/{trial_id}/abort", dependencies=[RequireToken],
             operation_id="abortTrial", summary="Abort a trial",
             responses={**AUTH_RESPONSES, **NOT_FOUND,
                        409: {"description": "the trial has ended, or is not running in the worker",
                              "model": ErrorBody}})
def abort_trial(trial_id: TrialId, session: SessionDep, supervisor: SupervisorDep) -> AbortPublic:
    """A queued trial ends as ``aborted`` at once; a running one at its loop's next tick."""
    t = get_trial_or_404(session, trial_id)
    if t.state == TrialState.DONE.value:
        raise HTTPException(status.HTTP_409_CONFLICT, f"trial {trial_id} has already ended ({t.effective_outcome})")
    if t.state == TrialState.QUEUED.value:
        t.state, t.outcome, t.finished_at = TrialState.DONE.value, Outcome.ABORTED.value, utcnow()
        t.message = "aborted while queued"
        session.commit()
        return AbortPublic(trial=trial_public(t), detail="aborted before it started")
    cur = supervisor.current()
    if cur is None or cur.trial_id != trial_id or not supervisor.command(Abort(trial_id)):
        raise HTTPException(status.HTTP_409_CONFLICT, f"trial {trial_id} is not running in the worker now")
    return AbortPublic(trial=trial_public(t), detail="abort delivered; the trial ends at its next tick")


@router.put("/trials/{trial_id}/outcome", dependencies=[RequireToken],
            operation_id="recordTrialOutcome", summary="Record the operator's outcome",
            responses={**AUTH_RESPONSES, **NOT_FOUND,
                       409: {"description": "the trial has not ended", "model": ErrorBody}})
def record_outcome(trial_id: TrialId, body: OutcomeUpdate, session: SessionDep) -> TrialPublic:
    """Record (or override, or with null clear) the operator's outcome of an ended trial, with notes."""
    t = get_trial_or_404(session, trial_id)
    if t.state != TrialState.DONE.value:
        raise HTTPException(status.HTTP_409_CONFLICT, f"trial {trial_id} is {t.state}; record its outcome when it ends")
    t.operator_outcome = body.outcome.value if body.outcome is not None else None
    t.outcome_recorded_at = utcnow() if body.outcome is not None else None
    if body.notes is not None:
        t.notes = body.notes
    session.commit()
    return trial_public(t)


@router.get("/trials/{trial_id}/log", response_class=StreamingResponse,
            responses={200: {"content": {"application/x-ndjson": {}}, "description": "telemetry, JSON lines"},
                       404: {"description": "no such trial, or no log yet", "model": ErrorBody}},
            operation_id="getTrialLog", summary="Download a trial's telemetry log")
def trial_log(trial_id: TrialId, session: SessionDep) -> StreamingResponse:
    """The trial's telemetry log (JSON lines: header, poses, map, prediction, plan, event, result), streamed
    as written so far."""
    t = get_trial_or_404(session, trial_id)
    path = FilePath(t.log_path) if t.log_path else None
    if path is None or not path.is_file():
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"trial {trial_id} has no log (yet)")

    def chunks() -> Iterator[bytes]:
        with path.open("rb") as f:
            while chunk := f.read(LOG_CHUNK):
                yield chunk

    return StreamingResponse(chunks(), media_type="application/x-ndjson",
                             headers={"Content-Disposition": f'inline; filename="trial-{trial_id}.jsonl"'})
