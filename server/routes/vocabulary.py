"""GET /api/vocabulary: the names the API uses for outcomes, failure reasons, trial and experiment
states, built-in prediction modes and latency modes, each with a short description.

The console fetches this at start-up instead of keeping its own copy of the lists, so the Python
enums (``stack.runtime.outcome.Outcome``, ``server.tables.TrialState``, ...) are the one
definition. Learned prediction models are per server: ``GET /api/models``.
"""

from __future__ import annotations

import typing

from fastapi import APIRouter
from pydantic import BaseModel, Field

from server.schemas import LatencyMode
from server.tables import ExperimentState, TrialState
from stack.runtime.outcome import FailureReason, Outcome
from stack.runtime.predictors import BUILTIN_DESCRIPTIONS, BUILTIN_MODES

router = APIRouter(tags=["console"])

OUTCOME_DESCRIPTIONS: dict[Outcome, str] = {
    Outcome.SUCCESS: "reached the goal within the goal tolerance, without a collision",
    Outcome.COLLISION: "the car's footprint touched an obstacle of the ground truth",
    Outcome.TIMEOUT: "the trial's time limit passed before the goal was reached",
    Outcome.PLANNER_FAILURE: "no feasible plan for too long while stopped",
    Outcome.ABORTED: "an operator or a script stopped the trial",
    Outcome.ERROR: "a stage raised an exception; the message holds the traceback",
    Outcome.INTERRUPTED: "the server stopped (or its worker died) while the trial ran; nobody judged it",
}
REASON_DESCRIPTIONS: dict[FailureReason, str] = {
    FailureReason.NO_PATH: "planner failure: RRT found no path on the planning map",
    FailureReason.START_BLOCKED: "planner failure: the car stands within the RRT obstacle radius",
    FailureReason.GOAL_BLOCKED: "planner failure: the goal lies within the obstacle radius",
    FailureReason.DT_INFEASIBLE: "planner failure: paths were found, but the direct transcription failed",
    FailureReason.RECOVERY_EXHAUSTED: "planner failure after the last allowed recovery manoeuvre",
    FailureReason.STUCK_TIMEOUT: "timeout, having moved less than 1 m in the last 10 s",
    FailureReason.SLOW_TIMEOUT: "timeout while still making way",
    FailureReason.COLLISION_KNOWN_WALL: "collision with a wall on the map the car planned on",
    FailureReason.COLLISION_UNKNOWN_WALL: "collision with a wall that map held unknown (planned through as free)",
    FailureReason.ABORTED: "aborted, or ended by the operator",
    FailureReason.INTERRUPTED: "the server shut down or died while it ran (left out of experiment rates)",
    FailureReason.STAGE_ERROR: "a stage raised an exception (the message holds the traceback)",
    FailureReason.WATCHDOG: "the car's watchdog tripped (a stalled loop, a lost VESC link)",
    FailureReason.MAPPER_LOST: "no pose or map from the external mapper",
    FailureReason.WALL_DEADLINE: "the wall-clock deadline passed: a stage hangs",
}
TRIAL_STATE_DESCRIPTIONS: dict[TrialState, str] = {
    TrialState.QUEUED: "waiting for the worker (interactive trials before experiment trials)",
    TrialState.RUNNING: "the worker runs it now",
    TrialState.DONE: "ended; it has an outcome, or awaits the operator's (a hardware trial)",
}
EXPERIMENT_STATE_DESCRIPTIONS: dict[ExperimentState, str] = {
    ExperimentState.QUEUED: "its trials wait behind interactive trials",
    ExperimentState.RUNNING: "some of its trials have run",
    ExperimentState.DONE: "every trial has ended",
    ExperimentState.ABORTED: "an operator aborted it; its queued trials ended as aborted",
}
LATENCY_DESCRIPTIONS: dict[str, str] = {
    "measured": "each stage takes its measured compute time (times compute_scale) of simulated time",
    "budget": "each stage takes a fixed time budget, so the run does not depend on the computer's speed",
}


class OutcomeTerm(BaseModel):
    name: Outcome = Field(description="the name the API uses")
    description: str = Field(description="what it means, in a sentence")


class ReasonTerm(BaseModel):
    name: FailureReason = Field(description="the name the API uses (a trial's ``reason``)")
    description: str = Field(description="what it means, in a sentence")


class TrialStateTerm(BaseModel):
    name: TrialState = Field(description="the name the API uses")
    description: str = Field(description="what it means, in a sentence")


class ExperimentStateTerm(BaseModel):
    name: ExperimentState = Field(description="the name the API uses")
    description: str = Field(description="what it means, in a sentence")


class Term(BaseModel):
    name: str = Field(description="the name the API uses")
    description: str = Field(description="what it means, in a sentence")


class VocabularyPublic(BaseModel):
    """Every name, in the order the console shows it."""

    outcomes: list[OutcomeTerm] = Field(description="how a trial ended (automatic, or recorded by an operator)")
    failure_reasons: list[ReasonTerm] = Field(default_factory=list, description="why a trial did not succeed")
    trial_states: list[TrialStateTerm] = Field(description="where a trial is in its life")
    experiment_states: list[ExperimentStateTerm] = Field(description="where an experiment is in its life")
    prediction_modes: list[Term] = Field(description="the built-in modes; learned models: GET /api/models")
    latency_modes: list[Term] = Field(description="how stage latencies become simulated time")


@router.get("/vocabulary", operation_id="getVocabulary", summary="Names and what they mean")
def vocabulary() -> VocabularyPublic:
    """The outcome, failure-reason, state, prediction-mode and latency-mode names with a description
    each (no token)."""
    return VocabularyPublic(
        outcomes=[OutcomeTerm(name=o, description=OUTCOME_DESCRIPTIONS.get(o, "")) for o in Outcome],
        failure_reasons=[ReasonTerm(name=r, description=REASON_DESCRIPTIONS.get(r, "")) for r in FailureReason],
        trial_states=[TrialStateTerm(name=s, description=TRIAL_STATE_DESCRIPTIONS.get(s, "")) for s in TrialState],
        experiment_states=[ExperimentStateTerm(name=s, description=EXPERIMENT_STATE_DESCRIPTIONS.get(s, ""))
                           for s in ExperimentState],
        prediction_modes=[Term(name=m, description=BUILTIN_DESCRIPTIONS.get(m, "")) for m in BUILTIN_MODES],
        latency_modes=[Term(name=m, description=LATENCY_DESCRIPTIONS.get(m, "")) for m in typing.get_args(LatencyMode)],
    )
