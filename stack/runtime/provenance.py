"""What ran a trial: the code version and the config overrides, as trial JSON and history rows
carry them (``prednav trial --json``, server/history.py, the server's own trials).

``code_version()`` is the installed package's version, plus ``git describe`` when the package is
imported from a git checkout (a wheel install has no checkout, so it is the version alone).
"""

from __future__ import annotations

import functools
import logging
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from stack.runtime.missions import TrialSpec

log = logging.getLogger(__name__)

Scalar = bool | int | float | str | None
GIT_TIMEOUT_S = 2.0


def package_version() -> str:
    try:
        return version("prednav")
    except PackageNotFoundError:
        return "0+unknown"


@functools.cache
def code_version() -> str:
    """``VERSION`` or ``VERSION+DESCRIBE`` (e.g. ``0.1.0+c399dd4-dirty``) in a git checkout."""
    base = package_version()
    root = Path(__file__).resolve().parents[2]  # the checkout holding stack/, when there is one
    if not (root / ".git").exists():
        return base
    try:
        out = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty", "--tags"],
                             capture_output=True, text=True, timeout=GIT_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return base
    describe = out.stdout.strip()
    if out.returncode != 0 or not describe:
        log.debug("git describe failed: %s", out.stderr.strip())
        return base
    return f"{base}+{describe}"[:100]  # the database column's width


def flat_overrides(config: Mapping[str, Any], prefix: str = "") -> dict[str, Scalar]:
    """Nested StackConfig overrides as ``{"SECTION.FIELD": scalar}`` (lists become strings)."""
    out: dict[str, Scalar] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flat_overrides(value, f"{name}."))
        elif value is None or isinstance(value, bool | int | float | str):
            out[name] = value
        else:
            out[name] = str(list(value)) if isinstance(value, tuple | list) else str(value)
    return out


@dataclass(frozen=True, slots=True)
class TrialProvenance:
    """Where a trial's result comes from; ``as_dict()`` is merged into trial JSON."""

    world: str  # the world's label ("l_turn:3", "building_31@1")
    seed: int
    mission: str | None  # the mission file's stem, when it came from one
    prediction: str  # the mode asked for (TrialResult.model: the predictor actually used)
    v_max: float  # [m/s]
    overrides: dict[str, Scalar] = field(default_factory=dict)
    code_version: str = ""

    @classmethod
    def of(cls, spec: TrialSpec, mission: str | None = None) -> TrialProvenance:
        return cls(world=spec.world.label, seed=spec.seed, mission=mission, prediction=spec.prediction,
                   v_max=spec.v_max, overrides=flat_overrides(spec.config), code_version=code_version())

    def as_dict(self) -> dict[str, object]:
        return {"world": self.world, "seed": self.seed, "mission": self.mission, "prediction": self.prediction,
                "v_max": self.v_max, "overrides": dict(self.overrides), "code_version": self.code_version}
