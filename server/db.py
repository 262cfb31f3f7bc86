"""SQLite engine (WAL journal, busy timeout), sessions and start-up migrations.

The schema comes only from Alembic: ``migrate(url)`` runs ``alembic upgrade head``
programmatically with the package's ``server/migrations/`` scripts; ``create_all`` is never used.
"""

from __future__ import annotations

import logging
import os
import sqlite3
from importlib import resources
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, update
from sqlalchemy.orm import Session, sessionmaker

from server.tables import Trial, TrialState, utcnow
from stack.core import PrednavError
from stack.runtime.outcome import FailureReason, Outcome

log = logging.getLogger(__name__)

# The migrations are package data of ``server`` (server/migrations), so a wheel install migrates too.
ALEMBIC_DIR = Path(str(resources.files("server") / "migrations"))
BUSY_TIMEOUT_MS = 5000


class DatabaseStartupError(PrednavError):
    """The data dir or its database cannot be used; the message names the file and what to do."""


SQLITE_HEADER = b"SQLite format 3\x00"


def check_database(path: Path) -> None:
    """Refuse to start on a database that is not sound, before anything touches it.

    A data dir that cannot be written, a file that is not SQLite (bad header), that is damaged
    (``PRAGMA quick_check``) or that is empty (0 bytes) raises DatabaseStartupError and nothing
    is changed. An empty file is refused rather than re-created (or moved aside): it is where a
    history was, and the operator decides whether it is lost (a backup) or may be started afresh.
    """
    home = path.parent
    what = f"move it aside (e.g. mv {path} {path}.bad) to start an empty history, or restore it from a backup"
    try:
        home.mkdir(parents=True, exist_ok=True)
        probe = home / f".prednav-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        if path.exists():
            with path.open("r+b"):  # writable by this user (nothing is written)
                pass
    except OSError as exc:
        raise DatabaseStartupError(f"the data dir {home} cannot be written ({exc.strerror or exc}): fix its "
                                   f"permissions (or a read-only mount), or pass another --home") from None
    if not path.exists():
        return
    if path.stat().st_size == 0:
        raise DatabaseStartupError(f"the database {path} is empty (0 bytes), so its history is gone or was "
                                   f"never written; nothing was changed: {what}")
    with path.open("rb") as f:
        header = f.read(len(SQLITE_HEADER))
    if header != SQLITE_HEADER:
        raise DatabaseStartupError(f"the database {path} is not a SQLite file (corrupt header); nothing was "
                                   f"changed: {what}")
    con = None
    try:
        con = sqlite3.connect(path, timeout=BUSY_TIMEOUT_MS / 1e3)
        rows = con.execute("PRAGMA quick_check").fetchall()
    except sqlite3.Error as exc:
        raise DatabaseStartupError(f"the database {path} is damaged or unreadable (sqlite: {exc}); nothing was "
                                   f"changed: {what}") from None
    finally:
        if con is not None:
            con.close()
    if rows != [("ok",)]:
        first = str(rows[0][0]) if rows else "no answer"
        raise DatabaseStartupError(f"the database {path} is damaged (quick_check: {first}); nothing was "
                                   f"changed: {what}")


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
        # FULL, not NORMAL: in WAL mode NORMAL may lose the last commits on a power cut; the server
        # commits a few rows per trial (telemetry goes to log files), so an fsync each costs nothing
        # that matters, and a recorded trial, outcome or e-stop survives the cut (docs/hostile-input.md)
        cur.execute("PRAGMA synchronous=FULL")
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
                    reason=FailureReason.INTERRUPTED.value,
                    message="the server stopped while this trial ran; its log up to then is kept"))
        n = getattr(res, "rowcount", 0) or 0  # a CursorResult for an UPDATE (typed as Result)
    if n:
        log.warning("marked %d trial(s) interrupted (left running by a previous server)", n)
    return n
