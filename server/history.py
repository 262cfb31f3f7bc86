"""The trial history of a data dir, written from the command line: ``prednav trial`` and
``prednav experiment`` record what they ran in the server's own database (DATA_DIR/prednav.sqlite,
the server's tables and Alembic migrations), so the console's History shows CLI runs too.

Why here, and how the CLI gets here: the stack never imports the server (DESIGN.md; the
import-linter contract in pyproject.toml). Recording needs SQLAlchemy and the server's tables, so
it lives in the server package, and the two commands reach it through a deliberate crossing,
like ``prednav serve`` -> ``server.serve``: they import this module inside their handlers only,
and the contract lists exactly ``stack.commands.trial -> server.history`` and
``stack.commands.experiment -> server.history`` as allowed. The commands hand over stack values
only (TrialSpec, ExperimentSpec, TrialProvenance, ``TrialResult.summary()`` dicts), so nothing of
the server leaks back into the stack.

A server may be running on the same data dir: the engine is the server's (WAL journal, busy
timeout), rows are inserted ``done`` with ``source = "cli"`` (the supervisor only ever starts
``queued`` rows and only marks ``running`` ones interrupted), and the CLI never holds a write
transaction longer than one insert.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from datetime import datetime
from pathlib import Path
from typing import Any

from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from server import db
from server.specs import experiment_to_dict, spec_to_dict
from server.tables import Experiment, ExperimentState, Trial, TrialSource, TrialState, utcnow
from stack.runtime.missions import ExperimentSpec, TrialSpec
from stack.runtime.provenance import TrialProvenance, code_version

log = logging.getLogger(__name__)

DB_NAME = "prednav.sqlite"  # Settings.db_path: the one database of a data dir
SUMMARY_DROP = ("message", "log_path")  # kept in their own columns (as server/supervisor.py does)


def history_path(home: Path) -> Path:
    return Path(home) / DB_NAME


class History:
    """A data dir's database, opened for recording finished CLI trials (migrated to head first)."""

    def __init__(self, home: Path) -> None:
        self.home = Path(home).resolve()
        self.home.mkdir(parents=True, exist_ok=True)
        url = db.sqlite_url(history_path(self.home))
        db.migrate(url)  # a no-op at head; a running server of the same version migrated it already
        self._engine: Engine = db.make_engine(url)
        self._sessions: sessionmaker[Session] = db.session_factory(self._engine)

    @property
    def logs_dir(self) -> Path:
        """Where a CLI trial's log goes when it is recorded and no --log was given (the server's folder)."""
        return self.home / "logs"

    def record_trial(self, spec: TrialSpec, summary: Mapping[str, Any], provenance: TrialProvenance, *,
                     started_at: datetime, finished_at: datetime | None = None,
                     experiment_id: int | None = None, cell: int | None = None,
                     trial_index: int | None = None) -> int:
        """Insert one ended trial (``summary``: TrialResult.summary(), or an error row); its id."""
        outcome = summary.get("outcome")
        log_path = summary.get("log_path")
        t = Trial(state=TrialState.DONE.value, priority=1, name=spec.name, vehicle="sim",
                  mission=provenance.mission, world=provenance.world, v_max=spec.v_max,
                  prediction=spec.prediction, model=summary.get("model"), seed=spec.seed, pace=0.0,
                  config=spec_to_dict(spec), outcome=None if outcome is None else str(outcome), notes="",
                  reason=None if summary.get("reason") is None else str(summary["reason"]),
                  message=str(summary.get("message") or ""),
                  metrics={k: v for k, v in summary.items() if k not in SUMMARY_DROP} if "replans" in summary
                  else None,
                  log_path=str(Path(log_path).resolve()) if log_path else None, experiment_id=experiment_id,
                  cell=cell, trial_index=trial_index, created_at=started_at, started_at=started_at,
                  finished_at=finished_at or utcnow(), source=TrialSource.CLI.value,
                  code_version=provenance.code_version, overrides=dict(provenance.overrides))
        with self._sessions.begin() as s:
            s.add(t)
            s.flush()
            trial_id = t.id
        log.info("recorded trial %d in %s", trial_id, history_path(self.home))
        return trial_id

    def start_experiment(self, spec: ExperimentSpec, file_name: str) -> int:
        """Insert a ``running`` experiment whose trials ``record_trial`` adds as they end; its id."""
        n = len(spec.cells) * spec.trials
        exp = Experiment(name=spec.name, source=f"cli:{file_name}"[:200], spec=experiment_to_dict(spec),
                         state=ExperimentState.RUNNING.value, n_trials=n, code_version=code_version())
        with self._sessions.begin() as s:
            s.add(exp)
            s.flush()
            return exp.id

    def finish_experiment(self, experiment_id: int, *, aborted: bool = False) -> None:
        with self._sessions.begin() as s:
            exp = s.get(Experiment, experiment_id)
            if exp is not None:
                exp.state = (ExperimentState.ABORTED if aborted else ExperimentState.DONE).value
                exp.finished_at = utcnow()

    def close(self) -> None:
        self._engine.dispose()

    def __enter__(self) -> History:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

