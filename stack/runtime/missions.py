"""Mission and experiment files (TOML) parsed into frozen specs; unknown keys are rejected.

A mission is one trial's world, start/goal, v_max, prediction mode and timeout. An experiment is
a batch: cells (prediction mode x v_max) crossed with worlds and trials, as the paper's Table I.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from stack.core import ConfigError
from stack.core.config import StackConfig, from_mapping, merge_overrides, with_overrides
from stack.world.spec import WorldSpec, parse_spec, world_entry

# The shipped missions are package data of ``stack`` (stack/missions; ./missions links to it in a checkout).
MISSIONS_DIR = Path(str(resources.files("stack") / "missions"))


@dataclass(frozen=True, slots=True)
class MissionWorld:
    """Where a trial runs: a generator family with a seed, or a map file (with start/goal).

    The fields are the mission file's ``[world]`` table; ``world_spec`` is the same world as a
    ``stack.world.spec.WorldSpec``, whose checks (known generator or map, seed range) run here too.
    """

    generator: str | None = None  # e.g. "l_turn"
    seed: int = 0  # generator seed, or the seed that picks start/goal on a map
    map: str | None = None  # map YAML path (relative to the mission file) or a shipped map name
    start: tuple[float, ...] | None = None  # (x, y, yaw) [m, m, rad]; map worlds only
    goal: tuple[float, ...] | None = None  # (x, y) [m]; map worlds only

    def __post_init__(self) -> None:
        if (self.generator is None) == (self.map is None):
            raise ConfigError("world: give exactly one of 'generator' or 'map'")
        if self.start is not None and len(self.start) != 3:
            raise ConfigError(f"world.start must be [x, y, yaw], got {list(self.start)}")
        if self.goal is not None and len(self.goal) != 2:
            raise ConfigError(f"world.goal must be [x, y], got {list(self.goal)}")
        if (self.start is None) != (self.goal is None):
            raise ConfigError("world: give both 'start' and 'goal', or neither")
        if self.generator is not None and self.start is not None:
            raise ConfigError("world: 'start'/'goal' apply to map worlds; generators choose their own")
        try:
            _ = self.world_spec  # its checks: a known generator or map, the seed's range
        except ConfigError as exc:
            raise ConfigError(f"world: {exc}") from None

    @classmethod
    def of(cls, world: WorldSpec, start: tuple[float, ...] | None = None,
           goal: tuple[float, ...] | None = None) -> MissionWorld:
        """The mission world of a parsed spec, with an explicit start/goal on a map."""
        if world.kind == "generator":
            return cls(generator=world.name, seed=world.seed, start=start, goal=goal)
        return cls(map=world.name, seed=world.seed, start=start, goal=goal)

    @property
    def world_spec(self) -> WorldSpec:
        """This world as a ``WorldSpec`` (what ``load_world`` builds)."""
        if self.generator is not None:
            return WorldSpec("generator", self.generator, self.seed)
        return WorldSpec("map", str(self.map), self.seed)

    @property
    def spec(self) -> str:
        """The world spec string of ``stack.world.spec`` ("l_turn:3", "building_31@4", "x.yaml@0")."""
        return str(self.world_spec)

    @property
    def label(self) -> str:
        """A short, stable name for tables and the database ("l_turn:3", "lab@0")."""
        return self.world_spec.label


@dataclass(frozen=True, slots=True)
class TrialSpec:
    """Everything that determines one simulated trial."""

    world: MissionWorld
    v_max: float = 3.0  # [m/s]
    prediction: str = "none"  # "none", "zero-shot", "oracle" or a model id
    seed: int = 0  # randomness of sensors and planner
    timeout_s: float = 60.0
    latency: str = "measured"  # "measured" or "budget" (see LoopConfig)
    name: str = ""
    # StackConfig overrides as nested tables, e.g. {"depth_filter": {"enabled": False}} (ablations)
    config: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not 0 < self.v_max <= 20:
            raise ConfigError(f"v_max must be in (0, 20] m/s, got {self.v_max}")
        if not self.timeout_s > 0:
            raise ConfigError(f"timeout_s must be > 0, got {self.timeout_s}")
        if self.latency not in ("measured", "budget"):
            raise ConfigError(f"latency must be 'measured' or 'budget', got {self.latency!r}")
        if not self.prediction:
            raise ConfigError("prediction must be 'none', 'zero-shot', 'oracle' or a model id")
        if self.config:
            with_overrides(StackConfig(), self.config, "config")


@dataclass(frozen=True, slots=True)
class _MissionFile:
    name: str = ""
    description: str = ""
    world: Mapping[str, Any] = field(default_factory=dict)
    v_max: float = 3.0
    prediction: str = "none"
    seed: int = 0
    timeout_s: float = 60.0
    latency: str = "measured"
    config: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class CellSpec:
    """One cell of an experiment: a prediction mode at a v_max, plus optional StackConfig
    overrides (``config``, nested tables) for ablations."""

    prediction: str = "none"
    v_max: float = 3.0
    label: str = ""
    latency: str = "measured"
    config: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.config:
            with_overrides(StackConfig(), self.config, "config")


@dataclass(frozen=True, slots=True)
class Comparison:
    """A paired comparison of two cells, named by their labels (``cell_label``): b against a."""

    a: str
    b: str


@dataclass(frozen=True, slots=True)
class ExperimentSpec:
    """A batch: every cell runs ``trials`` trials, trial i on worlds[i % len(worlds)] (world seed
    ``world_seed_offset + i``) or, for a benchmark of fixed routes, on pairs[i % len(pairs)]
    (explicit start/goal on a map, as ``prednav world pairs --toml`` writes them)."""

    name: str
    cells: tuple[CellSpec, ...]
    worlds: tuple[str, ...]  # generator families ("office"), shipped map names or map YAML paths
    trials: int = 30  # per cell
    seed: int = 0  # base seed of trial randomness
    world_seed_offset: int = 10_000  # generated test worlds use seeds offset + i (not training seeds)
    timeout_s: float = 60.0
    description: str = ""
    pairs: tuple[MissionWorld, ...] = ()  # fixed map routes (start and goal given), instead of worlds
    comparisons: tuple[Comparison, ...] = ()  # paired comparisons the summary reports (batch.paired)
    # StackConfig overrides of every cell (a file's top-level ``config``, ``--set``), under each
    # cell's own; not part of the cells' labels
    config: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ConfigError(f"trials must be >= 1, got {self.trials}")
        if not self.cells:
            raise ConfigError("an experiment needs at least one cell")
        if bool(self.worlds) == bool(self.pairs):
            raise ConfigError("an experiment needs 'worlds' or '[[pairs]]' (one of them, not both)")
        for i, pair in enumerate(self.pairs):
            if pair.map is None or pair.start is None:
                raise ConfigError(f"pairs[{i}]: a pair is a map with a start and a goal")
        if self.config:
            with_overrides(StackConfig(), self.config, "config")
            for i, cell in enumerate(self.cells):
                with_overrides(StackConfig(), self.cell_config(cell), f"cells[{i}] with the experiment's config")
        labels = [cell_label(c) for c in self.cells]
        for i, comp in enumerate(self.comparisons):
            for side in (comp.a, comp.b):
                if side not in labels:
                    raise ConfigError(f"comparisons[{i}]: no cell is labelled {side!r}; cells: "
                                      + ", ".join(repr(x) for x in labels))
            if comp.a == comp.b:
                raise ConfigError(f"comparisons[{i}]: a and b are the same cell ({comp.a!r})")
        if self.comparisons and len(set(labels)) < len(labels):
            raise ConfigError("comparisons name cells by label, and two cells have the same label: "
                              "give them distinct 'label's")
        last_seed = self.world_seed_offset + self.trials - 1
        for i, w in enumerate(self.worlds):
            try:
                world_entry(w, last_seed)
            except ConfigError as exc:
                raise ConfigError(f"worlds[{i}]: {exc}") from None

    def trial_specs(self) -> list[tuple[int, int, TrialSpec]]:
        """(cell index, trial index, spec) for every trial; cells share the same worlds (paired)."""
        out = []
        for c, cell in enumerate(self.cells):
            for i in range(self.trials):
                out.append((c, i, self.trial(cell, i)))
        return out

    def cell_config(self, cell: CellSpec) -> dict[str, Any]:
        """The overrides ``cell``'s trials run with: the experiment's, then the cell's own."""
        return merge_overrides(self.config, cell.config)

    def trial(self, cell: CellSpec, i: int) -> TrialSpec:
        if self.pairs:
            world = self.pairs[i % len(self.pairs)]
        else:
            world = MissionWorld.of(world_entry(self.worlds[i % len(self.worlds)], self.world_seed_offset + i))
        return TrialSpec(world=world, v_max=cell.v_max, prediction=cell.prediction, seed=self.seed + i,
                         timeout_s=self.timeout_s, latency=cell.latency, config=self.cell_config(cell),
                         name=f"{self.name}/{cell.label or cell_label(cell)}/{i}")


def cell_label(cell: CellSpec) -> str:
    """The row name of a cell in summaries; unlabelled overrides are spelled out."""
    if cell.label:
        return cell.label
    base = f"{cell.prediction} @ {cell.v_max:g} m/s"
    return f"{base} ({', '.join(_flatten(cell.config))})" if cell.config else base


def _flatten(table: Mapping[str, Any], prefix: str = "") -> list[str]:
    """["depth_filter.enabled=False", ...] for a nested override table."""
    out: list[str] = []
    for key, value in table.items():
        if isinstance(value, Mapping):
            out += _flatten(value, f"{prefix}{key}.")
        else:
            out.append(f"{prefix}{key}={value}")
    return out


def _cell(data: Any, where: str) -> CellSpec:
    try:
        return from_mapping(CellSpec, data, where)
    except ConfigError as exc:
        message = str(exc)
        raise ConfigError(message if message.startswith(where) else f"{where}: {message}") from exc


def _read_toml(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError(f"no such file: {path}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc


def _resolve_map(ref: str, base: Path) -> str:
    p = Path(ref)
    if not p.is_absolute() and (base / p).exists():
        return str((base / p).resolve())
    return ref


def parse_mission(data: Mapping[str, Any], base: Path = MISSIONS_DIR, name: str = "") -> TrialSpec:
    """A mission table -> TrialSpec; map paths resolve relative to ``base``.

    ``world`` is a table (``generator``/``map``, ``seed``, ``start``/``goal``) or a world spec
    string (``world = "l_turn:3"``, ``"building_31@4"``, ``"maps/lab.yaml"``; see stack.world.spec).
    """
    spec_text = data.get("world") if isinstance(data, Mapping) else None
    if isinstance(spec_text, str):
        raw = from_mapping(_MissionFile, {k: v for k, v in data.items() if k != "world"})
        ws = parse_spec(spec_text)
        if ws.is_path:
            ws = WorldSpec("map", _resolve_map(ws.name, base), ws.seed)
        mission_world = MissionWorld.of(ws)
    else:
        raw = from_mapping(_MissionFile, data)
        world = dict(raw.world)
        if "map" in world and isinstance(world["map"], str):
            world["map"] = _resolve_map(world["map"], base)
        mission_world = from_mapping(MissionWorld, world, "world")
    return TrialSpec(world=mission_world, v_max=raw.v_max,
                     prediction=raw.prediction, seed=raw.seed, timeout_s=raw.timeout_s,
                     latency=raw.latency, name=raw.name or name, config=raw.config)


def load_mission(path: str | Path) -> TrialSpec:
    """Read a mission TOML file."""
    p = Path(path)
    try:
        return parse_mission(_read_toml(p), p.parent, p.stem)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from exc


@dataclass(frozen=True, slots=True)
class _ExperimentFile:
    name: str = ""
    description: str = ""
    trials: int = 30
    seed: int = 0
    world_seed_offset: int = 10_000
    timeout_s: float = 60.0
    worlds: tuple[str, ...] = ()
    cells: tuple[Any, ...] = ()
    matrix: Mapping[str, Any] | None = None
    pairs: tuple[Any, ...] = ()
    comparisons: tuple[Any, ...] = ()
    config: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class _Matrix:
    prediction: tuple[str, ...] = ("none",)
    v_max: tuple[float, ...] = (3.0,)


def parse_experiment(data: Mapping[str, Any], name: str = "", base: Path = MISSIONS_DIR) -> ExperimentSpec:
    """An experiment table -> ExperimentSpec; explicit ``[[cells]]`` and/or a ``[matrix]``; a
    ``[[pairs]]`` list (map, start, goal) instead of ``worlds`` runs one trial per pair unless
    ``trials`` says otherwise. Pair map paths resolve relative to ``base``."""
    raw = from_mapping(_ExperimentFile, data)
    cells = [_cell(c, f"cells[{i}]") for i, c in enumerate(raw.cells)]
    if raw.matrix is not None:
        m = from_mapping(_Matrix, raw.matrix, "matrix")
        cells += [CellSpec(prediction=p, v_max=v) for p in m.prediction for v in m.v_max]
    pairs = tuple(_pair(p, base, f"pairs[{i}]") for i, p in enumerate(raw.pairs))
    trials = raw.trials if "trials" in data or not pairs else len(pairs)
    comparisons = tuple(from_mapping(Comparison, c, f"comparisons[{i}]") for i, c in enumerate(raw.comparisons))
    return ExperimentSpec(name=raw.name or name, cells=tuple(cells), worlds=raw.worlds,
                          trials=trials, seed=raw.seed, world_seed_offset=raw.world_seed_offset,
                          timeout_s=raw.timeout_s, description=raw.description, pairs=pairs,
                          comparisons=comparisons, config=raw.config)


def _pair(data: Any, base: Path, where: str) -> MissionWorld:
    """One ``[[pairs]]`` table: ``map``, ``start = [x, y, yaw]``, ``goal = [x, y]`` (a MissionWorld)."""
    if isinstance(data, Mapping) and isinstance(data.get("map"), str):
        data = {**data, "map": _resolve_map(data["map"], base)}
    try:
        return from_mapping(MissionWorld, data, where)
    except ConfigError as exc:
        message = str(exc)
        raise ConfigError(message if message.startswith(where) else f"{where}: {message}") from exc


def load_experiment(path: str | Path, trials: int | None = None) -> ExperimentSpec:
    """Read an experiment TOML file; ``trials`` overrides the per-cell count."""
    p = Path(path)
    try:
        spec = parse_experiment(_read_toml(p), p.stem, p.parent)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from exc
    return spec if trials is None else replace(spec, trials=trials)
