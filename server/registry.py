"""The predictors a trial may name, for the server: ``stack.runtime.predictors.available_predictors``
of the server's data dir (``Settings.home``), in the shape the models table stores.

Typed through ``stack.runtime`` (the server talks to the stack through runtime and core only);
the data dir is passed in by every caller, never read from the environment here.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from stack.core import PrednavError
from stack.runtime.predictors import BUILTIN_DESCRIPTIONS, BUILTIN_MODES, PredictorEntry, available_predictors

log = logging.getLogger(__name__)

__all__ = ["BUILTIN_DESCRIPTIONS", "ModelInfo", "available_models", "display_path", "prediction_modes"]


@dataclass(frozen=True, slots=True)
class ModelInfo:
    """One row of ``GET /api/models`` and of the models table."""

    id: str
    kind: Literal["builtin", "learned"]
    description: str = ""
    path: str | None = None  # a learned model's checkpoint, relative (``display_path``): no server paths shown
    info: dict[str, Any] = field(default_factory=dict)  # registry summary (width, loss, data hash, eval)

    @classmethod
    def of(cls, entry: PredictorEntry, home: Path | None = None) -> ModelInfo:
        info = dict(entry.info)
        if isinstance(info.get("file"), str):
            info["file"] = display_path(Path(info["file"]), home)
        return cls(entry.id, entry.kind, entry.description,
                   display_path(entry.path, home) if entry.path is not None else None, info)


def display_path(path: Path, home: Path | None) -> str:
    """``path`` as a client may see it (issue 22, item 9: no absolute server paths in answers):
    relative to the data dir (``models/x.pt``), to the installed package (``package:stack/...``),
    or, for anything else, its file name only."""
    path = Path(path)
    roots: list[tuple[Path, str]] = [(Path(home).resolve(), "")] if home is not None else []
    import stack.core  # the packages' root: stack/core/__init__.py -> its grandparent

    roots.append((Path(stack.core.__file__).resolve().parents[2], "package:"))
    for root, prefix in roots:
        try:
            return prefix + path.resolve().relative_to(root).as_posix()
        except ValueError:
            continue
    return path.name


def available_models(home: Path) -> list[ModelInfo]:
    """The built-in modes, then the shipped model and the models of data dir ``home``.

    A registry that cannot be read (e.g. an unreadable models folder) must not take the API down:
    it is logged and the built-in modes are offered alone.
    """
    try:
        entries = available_predictors(home)
    except (PrednavError, OSError):
        log.exception("the model registry of %s cannot be read; offering built-in modes only", home)
        entries = [PredictorEntry(m, "builtin", BUILTIN_DESCRIPTIONS[m]) for m in BUILTIN_MODES]
    return [ModelInfo.of(e, home) for e in entries]


def prediction_modes(home: Path) -> list[str]:
    """The ids a trial's ``prediction`` may name on a server with data dir ``home``."""
    return [m.id for m in available_models(home)]
