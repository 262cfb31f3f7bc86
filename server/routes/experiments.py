"""Experiments: a batch of trials (cells x worlds x trials) queued behind interactive trials and run
as fast as possible; progress and the Table-I-style summary (success k/n, 95% Wilson interval)."""

from __future__ import annotations

import csv
import io
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Query, status
from fastapi.responses import Response
from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from server.deps import RequireToken, SessionDep, SettingsDep, SupervisorDep
from server.errors import AUTH_RESPONSES, ErrorBody
from server.messages import Abort
from server.registry import prediction_modes
from server.schemas import (
    CellSummaryOut,
    ExperimentCreate,
    ExperimentProgress,
    ExperimentPublic,
    ExperimentSpecOut,
    PairedComparisonOut,
)
from server.settings import Settings
from server.specs import (
    check_runnable,
    check_world_names,
    experiment_from_dict,
    experiment_to_dict,
    load_named_experiment,
    spec_to_dict,
)
from server.tables import Experiment, ExperimentState, Trial, TrialSource, TrialState, utcnow
from stack.core import ConfigError
from stack.runtime.batch.experiment import NOT_RUN, compare_cells, summarise
from stack.runtime.missions import ExperimentSpec, parse_experiment
from stack.runtime.outcome import Outcome
from stack.runtime.provenance import code_version, flat_overrides

router = APIRouter(tags=["experiments"])

ExperimentId = Annotated[int, Path(ge=1, le=2**53, description="the experiment's id")]
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"description": "no such experiment", "model": ErrorBody}}
MAX_TRIALS = 5000  # per experiment
CSV_HEADER = ["label", "prediction", "v_max", "successes", "n", "rate", "ci_low", "ci_high", "mean_time_to_goal_s",
              "not_run"]


def _spec(body: ExperimentCreate, settings: Settings) -> tuple[ExperimentSpec, str]:
    if body.file is not None:
        spec = load_named_experiment(settings.missions_dir, body.file, body.trials)
        source = body.file.removesuffix(".toml")
    else:
        data: dict[str, Any] = body.model_dump(exclude={"file"}, exclude_none=True)
        data["name"] = body.name or "experiment"
        data.setdefault("trials", 30)
        spec = parse_experiment(data)
        check_world_names(spec)
        source = "request"
    check_runnable([(c.prediction, c.v_max) for c in spec.cells], prediction_modes(settings.home),
                   settings.v_max_ceiling)  # the check GET /api/missions reports in ``error``
    n = spec.trials * len(spec.cells)
    if n > MAX_TRIALS:
        raise ConfigError(f"{n} trials ({len(spec.cells)} cells x {spec.trials}); at most {MAX_TRIALS} per experiment")
    return spec, source


def _get(session: Session, experiment_id: int) -> Experiment:
    exp = session.get(Experiment, experiment_id)
    if exp is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no experiment with id {experiment_id}")
    return exp


def _summaries(session: Session, exp: Experiment) -> tuple[list[CellSummaryOut], list[PairedComparisonOut]]:
    spec = experiment_from_dict(exp.spec)
    rows = [{"cell": t.cell, "trial": t.trial_index, "world": t.world, "seed": t.seed,
             "outcome": t.effective_outcome, "reason": t.reason,
             "time_to_goal_s": (t.metrics or {}).get("time_to_goal_s")}
            for t in session.scalars(select(Trial).where(Trial.experiment_id == exp.id,
                                                         Trial.state == TrialState.DONE.value))]
    return ([CellSummaryOut.model_validate(c, from_attributes=True) for c in summarise(spec, rows)],
            [PairedComparisonOut.model_validate(c, from_attributes=True) for c in compare_cells(spec, rows)])


def experiment_public(session: Session, exp: Experiment) -> ExperimentPublic:
    counts = dict.fromkeys((s.value for s in TrialState), 0)
    for state, n in session.execute(select(Trial.state, func.count()).where(Trial.experiment_id == exp.id)
                                    .group_by(Trial.state)):
        counts[state] = n
    counts["not_run"] = session.scalar(select(func.count()).select_from(Trial).where(
        Trial.experiment_id == exp.id, Trial.state == TrialState.DONE.value,
        func.coalesce(Trial.operator_outcome, Trial.outcome).in_(NOT_RUN))) or 0
    cells, comparisons = _summaries(session, exp)
    return ExperimentPublic(id=exp.id, name=exp.name, source=exp.source, state=exp.state, n_trials=exp.n_trials,
                            progress=ExperimentProgress(**counts), cells=cells, comparisons=comparisons,
                            spec=ExperimentSpecOut.model_validate(exp.spec), code_version=exp.code_version,
                            created_at=exp.created_at, finished_at=exp.finished_at)


@router.post("/experiments", status_code=status.HTTP_201_CREATED, dependencies=[RequireToken],
             operation_id="createExperiment", summary="Queue an experiment", responses=AUTH_RESPONSES)
def create_experiment(body: ExperimentCreate, session: SessionDep, settings: SettingsDep,
                      supervisor: SupervisorDep) -> ExperimentPublic:
    """Queue every trial of an experiment (a file in missions/, or a matrix/cells body)."""
    spec, source = _spec(body, settings)
    jobs = spec.trial_specs()
    exp = Experiment(name=spec.name, source=source, spec=experiment_to_dict(spec), state=ExperimentState.QUEUED.value,
                     n_trials=len(jobs), code_version=code_version())
    session.add(exp)
    session.flush()
    session.add_all(Trial(state=TrialState.QUEUED.value, priority=1, name=t.name, vehicle="sim", mission=None,
                          world=t.world.label, v_max=t.v_max, prediction=t.prediction, seed=t.seed, pace=0.0,
                          config=spec_to_dict(t), notes="", message="", experiment_id=exp.id, cell=c,
                          trial_index=i, source=TrialSource.SERVER.value, code_version=code_version(),
                          overrides=flat_overrides(t.config)) for c, i, t in jobs)
    session.commit()
    supervisor.wake()
    return experiment_public(session, exp)


@router.get("/experiments", operation_id="listExperiments", summary="List experiments",
            description="Experiments, newest first, each with its progress per trial state and its "
            "Table-I-style summary per cell (success k/n, rate, 95% Wilson interval).")
def list_experiments(session: SessionDep,
                     limit: Annotated[int, Query(ge=1, le=200, description="at most this many experiments")] = 50,
                     offset: Annotated[int, Query(ge=0, le=10**9, description="skip this many (newest first)")] = 0,
                     ) -> list[ExperimentPublic]:
    rows = session.scalars(select(Experiment).order_by(Experiment.id.desc()).limit(limit).offset(offset)).all()
    return [experiment_public(session, e) for e in rows]


@router.get("/experiments/{experiment_id}", responses=NOT_FOUND, operation_id="getExperiment",
            summary="Get an experiment",
            description="One experiment: its spec, its progress per trial state and the per-cell summary "
            "over its finished trials (success k/n, rate, 95% Wilson interval, mean time to goal).")
def get_experiment(experiment_id: ExperimentId, session: SessionDep) -> ExperimentPublic:
    return experiment_public(session, _get(session, experiment_id))


@router.get("/experiments/{experiment_id}/summary.csv", response_class=Response,
            responses={200: {"content": {"text/csv": {}}, "description": "one row per cell"}, **NOT_FOUND},
            operation_id="getExperimentSummaryCsv", summary="Experiment summary as CSV")
def experiment_summary_csv(experiment_id: ExperimentId, session: SessionDep) -> Response:
    """The summary table as CSV (the columns of ``prednav experiment``'s summary.csv)."""
    exp = _get(session, experiment_id)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(CSV_HEADER)
    for s in _summaries(session, exp)[0]:
        w.writerow([s.label, s.prediction, s.v_max, s.successes, s.n, f"{s.rate:.4f}", f"{s.ci_low:.4f}",
                    f"{s.ci_high:.4f}", "" if s.mean_time_to_goal_s is None else f"{s.mean_time_to_goal_s:.3f}",
                    s.not_run])
    return Response(buf.getvalue(), media_type="text/csv",
                    headers={"Content-Disposition": f'attachment; filename="experiment-{experiment_id}-summary.csv"'})


@router.post("/experiments/{experiment_id}/abort", dependencies=[RequireToken],
             responses={**AUTH_RESPONSES, **NOT_FOUND}, operation_id="abortExperiment", summary="Abort an experiment")
def abort_experiment(experiment_id: ExperimentId, session: SessionDep, supervisor: SupervisorDep) -> ExperimentPublic:
    """Queued trials end as ``aborted``; the running one (if it belongs here) is aborted."""
    exp = _get(session, experiment_id)
    session.execute(update(Trial).where(Trial.experiment_id == exp.id, Trial.state == TrialState.QUEUED.value)
                    .values(state=TrialState.DONE.value, outcome=Outcome.ABORTED.value, finished_at=utcnow(),
                            message="experiment aborted"))
    if exp.state != ExperimentState.DONE.value:
        exp.state = ExperimentState.ABORTED.value
    left = session.scalar(select(func.count()).select_from(Trial).where(
        Trial.experiment_id == exp.id, Trial.state != TrialState.DONE.value)) or 0
    if not left:
        exp.finished_at = exp.finished_at or utcnow()
    session.commit()
    cur = supervisor.current()
    if cur is not None and cur.experiment_id == exp.id:
        supervisor.command(Abort(cur.trial_id))
    session.refresh(exp)
    return experiment_public(session, exp)
