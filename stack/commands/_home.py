"""The data dir of a command: ``--home``, else ``$PREDNAV_HOME``, else ``./prednav-data``.

This is the one place the CLI reads ``PREDNAV_HOME``; handlers resolve the data dir here and pass
the resulting ``Path`` down explicitly (registry, trials, experiment workers, the server), so no
stage reads the environment. Datasets are named inside it: a bare ``NAME`` (no ``/``) means
``HOME/datasets/NAME``; anything else is a path.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Mapping
from pathlib import Path

HOME_ENV = "PREDNAV_HOME"
DEFAULT_HOME = Path("prednav-data")


def add_home_option(parser: argparse.ArgumentParser, what: str = "models, datasets") -> None:
    """Add ``--home DIR`` (default: resolved by ``resolve_home`` when the command runs)."""
    parser.add_argument("--home", type=Path, default=None, metavar="DIR",
                        help=f"data dir ({what}); default ${HOME_ENV}, else ./{DEFAULT_HOME}")


def resolve_home(flag: Path | None, environ: Mapping[str, str] | None = None) -> Path:
    """The data dir: ``flag``, else ``$PREDNAV_HOME`` (non-empty), else ``./prednav-data``; absolute."""
    env = os.environ if environ is None else environ
    if flag is not None:
        home = Path(flag)
    elif env.get(HOME_ENV, "").strip():
        home = Path(env[HOME_ENV])
    else:
        home = DEFAULT_HOME
    return home.expanduser().resolve()


def dataset_path(value: str | Path, home: Path) -> Path:
    """A dataset argument: a bare name (no path separator) is ``home/datasets/NAME``, else the path."""
    text = str(value)
    if text and "/" not in text and os.sep not in text and text not in (".", ".."):
        return home / "datasets" / text
    return Path(value)
