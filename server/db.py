"""SQLite engine (WAL journal, busy timeout), sessions and start-up migrations.

The schema comes only from Alembic: ``migrate(url)`` runs ``alembic upgrade head``
programmatically with the package's ``server/migrations/`` scripts; ``create_all`` is never used.
"""

from __future__ import annotations

import logging
from importlib import resources
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, update
from sqlalchemy.orm import Session, sessionmaker

from server.tables import Trial, TrialState, utcnow
from stack.runtime.outcome import Outcome

log = logging.getLogger(__name__)

# The migrations are package data of ``server`` (server/migrations), so a wheel install migrates too.
ALEMBIC_DIR = Path(str(resources.files("server") / "migrations"))
BUSY_TIMEOUT_MS = 5000


def sqlite_url(path: Path) -> str:
    return f"sqlite:///{path}"


def make_engine(url: str) -> Engine:
    """An engine whose connections use WAL and wait up to BUSY_TIMEOUT_MS for a lock."""
    engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": BUSY_TIMEOUT_MS / 1e3})

    @event.listens_for(engine, "connect")
    def _pragmas(dbapi_conn: Any, _record: Any) -> None:
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    return engine


def alembic_config(url: str):  # -> alembic.config.Config
    """The Alembic config of the repository's migrations, pointed at ``url``."""
    from alembic.config import Config

    cfg = Config()  # no ini file: the options below are all a migration needs (alembic.ini is for the CLI)
    cfg.set_main_option("script_location", str(ALEMBIC_DIR))
    cfg.set_main_option("sqlalchemy.url", url)
    cfg.attributes["configure_logger"] = False
    return cfg


def migrate(url: str, revision: str = "head") -> None:
    """``alembic upgrade <revision>`` on ``url``."""
    from alembic import command

    command.upgrade(alembic_config(url), revision)


def session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)


def mark_interrupted(sessions: sessionmaker[Session]) -> int:
    """Trials left ``running`` by a server that died become ``done``/``interrupted``; logs are kept."""
    with sessions.begin() as s:
        res = s.execute(
            update(Trial).where(Trial.state == TrialState.RUNNING.value)
            .values(state=TrialState.DONE.value, outcome=Outcome.INTERRUPTED.value, finished_at=utcnow(),
                    message="the server stopped while this trial ran; its log up to then is kept"))
        n = getattr(res, "rowcount", 0) or 0  # a CursorResult for an UPDATE (typed as Result)
    if n:
        log.warning("marked %d trial(s) interrupted (left running by a previous server)", n)
    return n
