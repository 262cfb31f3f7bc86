"""``--set SECTION.FIELD=VALUE`` (repeatable) on ``prednav trial`` and ``prednav experiment``: any
StackConfig field, checked as the mission files' ``config`` tables are (unknown names and wrong
types are refused, naming the field)."""

from __future__ import annotations

import argparse
from typing import Any

SET_HELP = ("override a StackConfig field, e.g. --set transcription.hold_on_failure=true or "
            "--set rrt.max_iterations=400 (repeatable; VALUE is read as TOML, else as a string)")


def add_set_option(parser: argparse.ArgumentParser, what: str = "") -> None:
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help=SET_HELP + what)


def set_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The nested overrides that ``--set`` gave (empty without any)."""
    from stack.core.config import parse_assignments

    return parse_assignments(args.overrides)
