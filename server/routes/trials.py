"""Trials: create (queued, then run by the worker), list with filters, read, abort, record the
operator's outcome, stream the telemetry log."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path as FilePath
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Request, status
from fastapi.responses import StreamingResponse
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.deps import RequireToken, SessionDep, SettingsDep, SupervisorDep
from server.hardware import HARDWARE_WORLD, build_hardware_trial
from server.messages import Abort
from server.registry import prediction_modes
from server.schemas import AbortPublic, OutcomeUpdate, TrialCreate, TrialPage, TrialPublic
from server.settings import Settings
from server.specs import check_prediction, check_v_max, load_named_mission, parse_world, spec_to_dict
from server.tables import Trial, TrialState, utcnow
from stack.core import ConfigError
from stack.runtime.missions import TrialSpec
from stack.runtime.outcome import Outcome

router = APIRouter(tags=["trials"])

TrialId = Annotated[int, Path(ge=1, le=2**53, description="the trial's id")]
LOG_CHUNK = 64 * 1024
TrialSort = Literal["id", "-id", "created_at", "-created_at", "v_max", "-v_max", "outcome", "-outcome",
                    "prediction", "-prediction", "world", "-world"]


def trial_public(t: Trial) -> TrialPublic:
    return TrialPublic(
        id=t.id, state=t.state, name=t.name, vehicle=t.vehicle, mission=t.mission, world=t.world, v_max=t.v_max,
        prediction=t.prediction, model=t.model, seed=t.seed, realtime=t.pace > 0, outcome=t.effective_outcome,
        automatic_outcome=t.outcome, operator_outcome=t.operator_outcome, notes=t.notes, message=t.message,
        metrics=t.metrics, has_log=bool(t.log_path and FilePath(t.log_path).is_file()),
        experiment_id=t.experiment_id, cell=t.cell, trial_index=t.trial_index, config=t.config,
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
    spec = dataclasses.replace(spec, **overrides)
    check_v_max(spec.v_max, settings.v_max_ceiling)
    check_prediction(spec.prediction, prediction_modes(settings.home))
    from stack.runtime.trial import build_world, trial_config

    build_world(spec, trial_config(spec))  # the world exists; explicit start/goal are free and on the map
    return spec


@router.post("/trials", status_code=status.HTTP_201_CREATED, dependencies=[RequireToken],
             responses={422: {"description": "bad input, or vehicle 'vesc' while no VESC is configured"}})
def create_trial(body: TrialCreate, request: Request, session: SessionDep, settings: SettingsDep) -> TrialPublic:
    """Queue one trial; the worker starts it when nothing else runs (real time unless realtime=false)."""
    if body.vehicle == "vesc":  # the car (server/hardware.py); no VESC configured: a 422 that says how
        hw_spec, config = build_hardware_trial(body, settings)
        t = Trial(state=TrialState.QUEUED.value, priority=0, name=hw_spec.name, vehicle="vesc", mission=None,
                  world=HARDWARE_WORLD, v_max=hw_spec.v_max, prediction=hw_spec.prediction, seed=hw_spec.seed,
                  pace=1.0, config=config, notes="", message="")
    else:
        spec = build_spec(body, settings)
        t = Trial(state=TrialState.QUEUED.value, priority=0, name=spec.name, vehicle=body.vehicle,
                  mission=body.mission.removesuffix(".toml") if body.mission else None, world=spec.world.label,
                  v_max=spec.v_max, prediction=spec.prediction, seed=spec.seed,
                  pace=1.0 if body.realtime else 0.0, config=spec_to_dict(spec), notes="", message="")
    session.add(t)
    session.commit()
    request.app.state.supervisor.wake()
    return trial_public(t)


def _naive_utc(d: datetime) -> datetime:
    return d.astimezone(UTC).replace(tzinfo=None) if d.tzinfo is not None else d


@router.get("/trials")
def list_trials(
    session: SessionDep,
    outcome: Outcome | None = None,
    state: TrialState | None = None,
    prediction: Annotated[str | None, Query(max_length=100)] = None,
    world: Annotated[str | None, Query(max_length=300)] = None,
    vehicle: Literal["sim", "vesc"] | None = None,
    v_max: Annotated[float | None, Query(ge=0, le=100, description="exact v_max [m/s]")] = None,
    v_max_min: Annotated[float | None, Query(ge=0, le=100)] = None,
    v_max_max: Annotated[float | None, Query(ge=0, le=100)] = None,
    experiment_id: Annotated[int | None, Query(ge=1, le=2**53)] = None,
    created_after: datetime | None = None,
    created_before: datetime | None = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    sort: Annotated[TrialSort, Query(description="column to order by; a leading '-' for descending")] = "-id",
) -> TrialPage:
    """Trials, newest first unless ``sort`` says otherwise. ``outcome`` matches the operator's outcome when
    recorded, else the automatic one."""
    conds = []
    if outcome is not None:
        conds.append(func.coalesce(Trial.operator_outcome, Trial.outcome) == outcome.value)
    state_value = state.value if state is not None else None
    for col, value in ((Trial.state, state_value), (Trial.prediction, prediction), (Trial.world, world),
                       (Trial.vehicle, vehicle), (Trial.experiment_id, experiment_id)):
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
    total = session.scalar(select(func.count()).select_from(Trial).where(*conds)) or 0
    key = {"id": Trial.id, "created_at": Trial.created_at, "v_max": Trial.v_max, "prediction": Trial.prediction,
           "world": Trial.world, "outcome": func.coalesce(Trial.operator_outcome, Trial.outcome)}[sort.lstrip("-")]
    order = key.desc() if sort.startswith("-") else key.asc()
    rows = session.scalars(select(Trial).where(*conds).order_by(order, Trial.id.desc())
                           .limit(limit).offset(offset)).all()
    return TrialPage(items=[trial_public(t) for t in rows], total=total, limit=limit, offset=offset)


@router.get("/trials/{trial_id}", responses={404: {"description": "no such trial"}})
def get_trial(trial_id: TrialId, session: SessionDep) -> TrialPublic:
    return trial_public(get_trial_or_404(session, trial_id))


@router.post("/trials/{trial_id}/abort", dependencies=[RequireToken],
             responses={404: {"description": "no such trial"}, 409: {"description": "the trial has ended"}})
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
            responses={404: {"description": "no such trial"}, 409: {"description": "the trial has not ended"}})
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
                       404: {"description": "no such trial, or no log yet"}})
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
