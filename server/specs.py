"""Requests -> runtime specs, with the names they use kept inside their folders.

A request names a mission or experiment *file* in the missions folder, or a world in the stack's
one world-spec grammar (``stack.world.spec``, through ``stack.runtime.worlds``) parsed with
``paths=False``: ``GENERATOR:SEED`` or a shipped map ``NAME[@SEED]``, never a path, so nothing a
client sends can make the server read a file outside those folders. Mission files themselves are
trusted (they live in the repository) and may reference maps by relative path.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

from stack.core import ConfigError, UnknownNameError
from stack.runtime.missions import (
    ExperimentSpec,
    MissionWorld,
    TrialSpec,
    load_experiment,
    load_mission,
    parse_experiment,
)
from stack.runtime.worlds import parse_spec, world_entry

FILE_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}$")


# ---------------------------------------------------------------- specs <-> plain mappings


def spec_to_dict(spec: TrialSpec) -> dict[str, Any]:
    """A TrialSpec as JSON-able data (the database's ``config``, the worker's job)."""
    return dataclasses.asdict(spec)


def spec_from_dict(data: dict[str, Any]) -> TrialSpec:
    """Inverse of ``spec_to_dict`` (lists from JSON become tuples)."""
    w = dict(data["world"])
    for key in ("start", "goal"):
        if w.get(key) is not None:
            w[key] = tuple(float(v) for v in w[key])
    rest = {k: v for k, v in data.items() if k != "world"}
    return TrialSpec(world=MissionWorld(**w), **rest)


def experiment_to_dict(spec: ExperimentSpec) -> dict[str, Any]:
    return dataclasses.asdict(spec)


def experiment_from_dict(data: dict[str, Any]) -> ExperimentSpec:
    return parse_experiment(data, str(data.get("name", "")))


# ---------------------------------------------------------------- names inside their folders


def mission_files(missions_dir: Path) -> dict[str, Path]:
    """Stem -> path of every TOML file directly in the missions folder."""
    if not missions_dir.is_dir():
        return {}
    return {p.stem: p for p in sorted(missions_dir.glob("*.toml")) if FILE_NAME.match(p.name)}


def mission_path(missions_dir: Path, name: str) -> Path:
    """The file a mission/experiment name refers to; UnknownNameError lists the valid names."""
    stem = name.removesuffix(".toml")
    files = mission_files(missions_dir)
    if not FILE_NAME.match(name) or stem not in files:
        raise UnknownNameError("mission", name, files)
    path = files[stem].resolve()
    if not path.is_relative_to(missions_dir.resolve()):  # a symlink pointing out of the folder
        raise UnknownNameError("mission", name, files)
    return path


def mission_kind(path: Path) -> str:
    """'experiment' when the file holds a batch (cells/matrix/worlds), else 'mission'."""
    import tomllib

    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return "mission"
    return "experiment" if {"cells", "matrix", "worlds"} & set(data) else "mission"


def load_named_mission(missions_dir: Path, name: str) -> TrialSpec:
    path = mission_path(missions_dir, name)
    if mission_kind(path) != "mission":
        raise ConfigError(f"{name!r} is an experiment file; POST it to /api/experiments")
    return load_mission(path)


def load_named_experiment(missions_dir: Path, name: str, trials: int | None) -> ExperimentSpec:
    path = mission_path(missions_dir, name)
    if mission_kind(path) != "experiment":
        raise ConfigError(f"{name!r} is a mission file (one trial); POST it to /api/trials")
    return load_experiment(path, trials)


def parse_world(text: str, start: tuple[float, ...] | None = None,
                goal: tuple[float, ...] | None = None) -> MissionWorld:
    """A request's world spec (``GENERATOR:SEED``, ``MAP`` or ``MAP@SEED``, a shipped map) -> MissionWorld."""
    return MissionWorld.of(parse_spec(text, paths=False), start, goal)


def check_world_names(spec: ExperimentSpec) -> None:
    """Every world of a requested experiment is a generator family or a shipped map name (no path)."""
    for w in spec.worlds:
        world_entry(w, spec.world_seed_offset, paths=False)


def check_prediction(mode: str, available: list[str]) -> None:
    """The stack's one mode check (the loop and the CLI use it too), on this server's modes."""
    from stack.runtime.predictors import check_prediction_mode

    check_prediction_mode(mode, available)


def check_runnable(needs: list[tuple[str, float]], modes: list[str], ceiling: float) -> None:
    """The (prediction, v_max) pairs of a mission or experiment can run on this server: every
    mode exists here (checked first: the fix is a model), every v_max is within the ceiling."""
    for prediction, _ in needs:
        check_prediction(prediction, modes)
    for _, v_max in needs:
        check_v_max(v_max, ceiling)


def check_v_max(v_max: float, ceiling: float) -> None:
    if not 0 < v_max <= ceiling:
        raise ConfigError(f"v_max must be in (0, {ceiling:g}] m/s (the server's ceiling), got {v_max:g}")
