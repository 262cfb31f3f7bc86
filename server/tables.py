"""The database tables (SQLAlchemy 2 ``Mapped`` models). Alembic owns the schema: every change
here comes with a migration in ``server/migrations/versions`` (tests/server/test_migrations.py checks that
the migrated schema equals these models).

Times are naive UTC. A trial's automatic ``outcome`` (what the runtime reported) and its
``operator_outcome`` (what an operator recorded; hardware trials are judged by a person) are kept
apart; ``effective_outcome`` is the operator's when given.
"""

from __future__ import annotations

from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import JSON, Boolean, DateTime, Float, ForeignKey, Index, Integer, String, Text
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> datetime:
    """Now, naive UTC (the form stored)."""
    return datetime.now(UTC).replace(tzinfo=None)


class TrialState(StrEnum):
    """Where a trial is in its life; ``done`` trials have an outcome."""

    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"


class TrialSource(StrEnum):
    """Where a trial row came from: queued on the server, or recorded by a CLI run when it ended."""

    SERVER = "server"
    CLI = "cli"


class ExperimentState(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    ABORTED = "aborted"


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, datetime: DateTime()}


class Experiment(Base):
    __tablename__ = "experiments"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    source: Mapped[str] = mapped_column(String(200))  # the experiment file's name, or "request"
    spec: Mapped[dict[str, Any]]  # the ExperimentSpec as a mapping (parse_experiment reads it back)
    state: Mapped[str] = mapped_column(String(16), default=ExperimentState.QUEUED.value)
    n_trials: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    finished_at: Mapped[datetime | None]
    code_version: Mapped[str | None] = mapped_column(String(100))  # prednav version (+ git describe) that ran it

    trials: Mapped[list[Trial]] = relationship(back_populates="experiment")


class Trial(Base):
    __tablename__ = "trials"
    __table_args__ = (
        Index("ix_trials_state_priority", "state", "priority", "id"),
        Index("ix_trials_created_at", "created_at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    state: Mapped[str] = mapped_column(String(16), default=TrialState.QUEUED.value)
    priority: Mapped[int] = mapped_column(Integer, default=0)  # 0 interactive, 1 batch; lower runs first
    name: Mapped[str] = mapped_column(String(200), default="")
    vehicle: Mapped[str] = mapped_column(String(16), default="sim")
    mission: Mapped[str | None] = mapped_column(String(200))  # mission file name, when started from one
    world: Mapped[str] = mapped_column(String(300))  # the world's label ("l_turn:3", "building_31@1")
    v_max: Mapped[float] = mapped_column(Float)
    prediction: Mapped[str] = mapped_column(String(100))  # the mode asked for
    model: Mapped[str | None] = mapped_column(String(100))  # the predictor actually used
    seed: Mapped[int] = mapped_column(Integer, default=0)
    pace: Mapped[float] = mapped_column(Float, default=0.0)  # 1.0 real time, 0 as fast as possible
    config: Mapped[dict[str, Any]]  # the TrialSpec as a mapping
    outcome: Mapped[str | None] = mapped_column(String(32))  # automatic (the runtime's)
    reason: Mapped[str | None] = mapped_column(String(32))  # why it did not succeed (FailureReason); None if it did
    operator_outcome: Mapped[str | None] = mapped_column(String(32))
    notes: Mapped[str] = mapped_column(Text, default="")
    message: Mapped[str] = mapped_column(Text, default="")  # e.g. an error's traceback
    metrics: Mapped[dict[str, Any] | None]  # TrialResult.summary()
    log_path: Mapped[str | None] = mapped_column(String(500))
    experiment_id: Mapped[int | None] = mapped_column(ForeignKey("experiments.id"), index=True)
    cell: Mapped[int | None] = mapped_column(Integer)  # experiment cell index
    trial_index: Mapped[int | None] = mapped_column(Integer)  # index within the cell
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
    outcome_recorded_at: Mapped[datetime | None]  # when the operator outcome was set
    # Who ran it: "server" (queued here, run by the worker) or "cli" (`prednav trial`/`experiment`
    # wrote it when done, server/history.py); the supervisor only ever picks ``queued`` rows.
    source: Mapped[str] = mapped_column(String(16), default=TrialSource.SERVER.value,
                                        server_default=TrialSource.SERVER.value)
    code_version: Mapped[str | None] = mapped_column(String(100))  # prednav version (+ git describe) that ran it
    overrides: Mapped[dict[str, Any] | None]  # StackConfig overrides, flat: {"SECTION.FIELD": scalar}

    experiment: Mapped[Experiment | None] = relationship(back_populates="trials")

    @property
    def effective_outcome(self) -> str | None:
        return self.operator_outcome or self.outcome


class Model(Base):
    """A map predictor the server knows of: built-in modes and the prediction registry's models."""

    __tablename__ = "models"

    id: Mapped[str] = mapped_column(String(100), primary_key=True)  # the name a trial's prediction uses
    kind: Mapped[str] = mapped_column(String(16))  # "builtin" or "learned"
    description: Mapped[str] = mapped_column(Text, default="")
    path: Mapped[str | None] = mapped_column(String(500))
    info: Mapped[dict[str, Any] | None]  # registry metadata (config, training data, metrics)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class SafetyState(Base):
    """The operator's e-stop latch, one row (id 1), written durably (synchronous=FULL) before the
    e-stop or clear is answered, so that a restart after a crash comes up as the operator left it."""

    __tablename__ = "safety_state"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    estop: Mapped[bool] = mapped_column(Boolean, default=False)
    changed_at: Mapped[datetime] = mapped_column(default=utcnow)  # when the latch last changed
    engaged_at: Mapped[datetime | None]  # the last e-stop
    cleared_at: Mapped[datetime | None]  # the operator's last clear
