"""The ``prednav`` command: one sub-command per user task (DESIGN.md, 'Interfaces').

Each sub-command imports its stage lazily so that ``prednav --help`` stays fast. Conventions
every command keeps (tests/commands/test_cli.py checks them):

- quiet by default: warnings and errors only; ``-v`` logs INFO, ``-vv`` DEBUG (before or after
  the command name); ``prednav serve`` logs INFO by default (``set_defaults(quiet=False)``);
- ``--json`` prints one JSON document to stdout and nothing else there; files go with ``--out``;
- progress bars (stderr) only on a terminal: a script's stderr carries warnings and errors only;
- ``--home DIR`` on every command that reads or writes the data dir (stack/commands/_home.py);
  the others refuse it as an unknown option.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from stack.core import PrednavError

Handler = Callable[[argparse.Namespace], int]
_VERBOSE_HELP = "log INFO messages (-vv: DEBUG); default: warnings and errors only"


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="prednav",
        description="High-speed navigation with predicted occupancy maps: simulate, plan, "
        "train and serve (see README.md).",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help=_VERBOSE_HELP)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    from stack import commands

    commands.register_all(sub)
    for command in sub.choices.values():
        _add_verbose(command)
    return parser


def _add_verbose(parser: argparse.ArgumentParser) -> None:
    """``-v`` after the command name too (``prednav trial ... -v``), on nested actions as well.

    SUPPRESS as the default keeps a sub-parser from resetting a ``-v`` given before the command."""
    if not any("--verbose" in a.option_strings for a in parser._actions):
        parser.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS, help=_VERBOSE_HELP)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _add_verbose(child)


def log_level(verbose: int, quiet: bool = True) -> int:
    """The root log level for ``-v`` given ``verbose`` times; a command that is not ``quiet`` (a
    service, ``prednav serve``: its INFO lines are what its operator reads) starts one step up."""
    verbose += 0 if quiet else 1
    return logging.WARNING if verbose <= 0 else logging.INFO if verbose == 1 else logging.DEBUG


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``prednav`` console script."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=log_level(args.verbose, getattr(args, "quiet", True)),
                        format="%(levelname)s %(name)s: %(message)s")
    handler: Handler = args.handler
    try:
        return handler(args)
    except PrednavError as exc:
        sys.stderr.write(f"prednav {args.command}: error: {exc}\n")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
