"""World specs: the one grammar every entry point uses to name a world.

    l_turn:3                    generator family ``l_turn`` drawn with seed 3
    generator:l_turn:3          the same (the form ``World.source`` records)
    maps/lab.yaml               a map_server YAML; start/goal chosen with seed 0
    maps/lab.yaml@4             ... with seed 4
    building_31  building_31@4  a shipped map by name (see ``prednav world list``)

A spec ending in .yaml/.yml (before any @seed) is always a path. ``parse_spec`` turns a spec into
a ``WorldSpec``, and a ``WorldSpec`` built field by field (a mission's ``[world]`` table,
``prednav world render --generator``) passes the same checks, so ``prednav trial``, ``prednav world``,
``prednav collect``, mission files and the server accept the same worlds with the same errors.
The server parses with ``paths=False`` (names only: no request can make it read a file it does not
ship). Experiment world lists name a family or map without a seed (``world_entry``): trial i gets
seed ``world_seed_offset + i``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from stack.core import ConfigError, UnknownNameError
from stack.core.config import WorldConfig
from stack.world.generators import GENERATORS, generate
from stack.world.shipped import shipped_maps
from stack.world.start_goal import world_from_map
from stack.world.world import World

MAX_SEED = 2**31 - 1  # the server's bound on seeds (TrialCreate.seed); one bound keeps one grammar
GRAMMAR = "NAME:SEED (a generator), a shipped map NAME[@SEED] or FILE.yaml[@SEED]"
_YAML = (".yaml", ".yml")
_SEED = re.compile(r"-?[0-9]+")
_BARE_NAME = re.compile(r"[A-Za-z0-9_-]+")


@dataclass(frozen=True, slots=True)
class WorldSpec:
    """A world: a generator family and seed, or a map (shipped name or YAML path) and start/goal seed.

    Built only valid: an unknown generator or map raises UnknownNameError (listing the valid
    names), a bad seed ConfigError.
    """

    kind: Literal["generator", "map"]
    name: str  # family name, shipped map name, or the YAML path as given
    seed: int  # generator seed, or the seed that picks start/goal on a map

    def __post_init__(self) -> None:
        if self.kind not in ("generator", "map"):
            raise ConfigError(f"world kind must be 'generator' or 'map', got {self.kind!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ConfigError(f"world seed must be an integer, got {self.seed!r}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        if self.seed > MAX_SEED:
            raise ConfigError(f"seed must be <= {MAX_SEED}, got {self.seed}")
        if self.kind == "generator":
            if self.name not in GENERATORS:
                raise UnknownNameError("world generator", self.name, GENERATORS)
        elif not _is_path(self.name):
            maps = shipped_maps()
            if self.name not in maps:
                raise UnknownNameError("shipped map", self.name, maps)

    def __str__(self) -> str:
        """The canonical spec ("l_turn:3", "building_31@4", "maps/lab.yaml@0"); parses back to self."""
        return f"{self.name}:{self.seed}" if self.kind == "generator" else f"{self.name}@{self.seed}"

    @property
    def label(self) -> str:
        """A short, stable name for tables and the database ("l_turn:3", "lab@0")."""
        return str(self) if self.kind == "generator" else f"{Path(self.name).stem}@{self.seed}"

    @property
    def is_path(self) -> bool:
        """A map given as a YAML path (not a shipped name)."""
        return self.kind == "map" and _is_path(self.name)

    @property
    def map_path(self) -> Path | None:
        """The map's YAML file (a shipped map's, or the path as given); None for a generator."""
        if self.kind != "map":
            return None
        return Path(self.name) if _is_path(self.name) else shipped_maps()[self.name]


def parse_spec(spec: str, *, default_seed: int = 0, paths: bool = True) -> WorldSpec:
    """Parse a world spec (see the module docstring).

    ``default_seed``: the seed of a map given without ``@SEED``. ``paths=False`` refuses YAML
    paths (shipped names only). ConfigError / UnknownNameError say what is wrong.
    """
    text = spec.strip()
    if not text:
        raise ConfigError(f"empty world spec; expected {GRAMMAR}")
    try:
        head, at, tail = text.rpartition("@")
        if at and _is_map(head):
            return _map(WorldSpec("map", head, _seed(tail)), paths)
        if _is_map(text):
            return _map(WorldSpec("map", text, default_seed), paths)
        parts = text.split(":")
        if parts[0] == "generator" and len(parts) == 3:
            parts = parts[1:]
        if len(parts) == 1 and not at:
            name = parts[0]
            if name in GENERATORS:
                raise ConfigError(f"generator {name!r} needs a seed; expected NAME:SEED, e.g. {name}:0")
            if _BARE_NAME.fullmatch(name):
                raise UnknownNameError("world", name, [*(f"{g}:SEED" for g in GENERATORS), *shipped_maps()])
        if at and ":" not in text and _BARE_NAME.fullmatch(head):
            raise UnknownNameError("shipped map", head, shipped_maps())
        if len(parts) != 2:
            raise ConfigError(f"expected {GRAMMAR}, with NAME one of {', '.join(GENERATORS)} "
                              f"or a shipped map ({', '.join(shipped_maps())})")
        name, seed = parts
        if name not in GENERATORS:
            raise UnknownNameError("world generator", name, GENERATORS)
        return WorldSpec("generator", name, _seed(seed))
    except ConfigError as exc:
        raise ConfigError(f"world spec {spec!r}: {exc}") from None


def world_entry(entry: str, seed: int, *, paths: bool = True) -> WorldSpec:
    """An experiment's world-list entry (a generator family, shipped map name or map YAML path,
    without a seed) as the world of a trial with ``seed``."""
    text = entry.strip()
    if text in GENERATORS:
        return WorldSpec("generator", text, seed)
    if _is_map(text):
        try:
            return _map(WorldSpec("map", text, seed), paths)
        except ConfigError as exc:
            raise ConfigError(f"world {entry!r}: {exc}") from None
    if ":" in text or "@" in text:
        raise ConfigError(f"world {entry!r}: an experiment's worlds are generator families or maps "
                          f"without a seed (trial i gets seed world_seed_offset + i)")
    raise UnknownNameError("world", text, [*GENERATORS, *shipped_maps()])


def load_world(spec: str | WorldSpec, config: WorldConfig | None = None) -> World:
    """The World a spec names (generated, or a map with start/goal chosen by its seed)."""
    parsed = spec if isinstance(spec, WorldSpec) else parse_spec(spec)
    c = config or WorldConfig()
    if parsed.map_path is None:
        return generate(parsed.name, parsed.seed, c)
    return world_from_map(parsed.map_path, parsed.seed, c.min_path_m, c)


def _is_path(name: str) -> bool:
    return name.lower().endswith(_YAML)


def _is_map(name: str) -> bool:
    return _is_path(name) or name in shipped_maps()


def _map(spec: WorldSpec, paths: bool) -> WorldSpec:
    if spec.is_path and not paths:
        raise ConfigError(f"map paths are not accepted here; name a shipped map "
                          f"({', '.join(shipped_maps())}) or a generator as NAME:SEED")
    return spec


def _seed(text: str) -> int:
    if not _SEED.fullmatch(text):
        raise ConfigError(f"seed {text!r} is not an integer")
    if len(text) > 12:  # int() of thousands of digits is slow, and no such seed is valid
        raise ConfigError(f"seed must be <= {MAX_SEED}, got {text}")
    return int(text, 10)
