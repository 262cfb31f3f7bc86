"""Sub-commands of ``prednav``: each module here defines ``register(subparsers)``.

A module registers its parsers with ``set_defaults(handler=...)``; handlers import heavy stages
lazily and return a process exit code.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil


def register_all(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Import every public module of this package (sorted) and let it add its sub-commands
    (``_name`` modules are helpers, such as ``_home``)."""
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        module.register(sub)
