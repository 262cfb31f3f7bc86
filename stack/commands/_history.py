"""``--record`` / ``--no-record`` of ``prednav trial`` and ``prednav experiment``: whether a run goes
into the data dir's trial history (its SQLite database, the one the server and console use).

Default (neither flag): record when the data dir already has a database, i.e. a server has used
it, so ``prednav trial --home D`` next to ``prednav serve --home D`` shows up in the console.
This module is the stack's one door to ``server.history``, imported inside ``open_history`` only
when a run records: a deliberate crossing, listed in the import-linter contract (pyproject.toml).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from server.history import History

log = logging.getLogger(__name__)

RecordMode = Literal["auto", "on", "off"]


def add_record_option(parser: argparse.ArgumentParser) -> None:
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--record", dest="record", action="store_const", const="on", default="auto",
                   help="record the run in the data dir's trial history (DATA_DIR/prednav.sqlite, created "
                   "if missing); default: record when that database exists")
    g.add_argument("--no-record", dest="record", action="store_const", const="off",
                   help="do not record the run in the trial history")


def open_history(home: Path, mode: RecordMode) -> History | None:
    """The data dir's history to record into, or None (``mode`` off, or auto without a database)."""
    if mode == "off" or (mode == "auto" and not (home / "prednav.sqlite").is_file()):
        return None
    from server.history import History  # the deliberate crossing (see the module docstring)

    return History(home)
