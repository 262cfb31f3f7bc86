"""Are an experiment's worlds kept apart from what its models were trained on?

A learned prediction mode (``zero-shot`` or a model id) lists the worlds of its training data in
its registry entry (``data.worlds``; a fine-tuned one also its base models', recorded in
``train.base.worlds``, or found through the base's entry for older models). A trial world
counts as seen when a generated world has the same generator and seed, or a map world the same
map at any seed (another start/goal pair in a building the model has learned is not a new
building). ``prednav experiment`` writes the verdict into summary.md.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from stack.runtime.missions import ExperimentSpec

NOT_LEARNED = ("none", "oracle", "known-map")


def world_key(world: str) -> str:
    """"l_turn:10000" stays as it is; a map world "building_31@4" or "x/lab.yaml@2" -> its map."""
    if "@" in world or ":" not in world:
        return "map:" + Path(world.split("@", 1)[0]).stem
    return world


@dataclass(frozen=True, slots=True)
class Holdout:
    """The training worlds each learned mode saw, and which of the experiment's worlds they include."""

    seen: dict[str, frozenset[str]]  # mode -> keys of its training worlds (base models included)
    overlap: dict[str, tuple[str, ...]]  # mode -> experiment worlds among them
    missing: tuple[str, ...] = ()  # modes not in the registry (not checked; their trials would fail)

    @property
    def held_out(self) -> bool:
        return not any(self.overlap.values())

    def line(self) -> str:
        """One sentence for summary.md."""
        unchecked = f" Not registered, not checked: {', '.join(self.missing)}." if self.missing else ""
        if not self.seen:
            return ("No learned prediction mode in this experiment." if not self.missing else unchecked.strip())
        if self.held_out:
            sizes = ", ".join(f"{m} ({len(k)} training worlds)" for m, k in self.seen.items())
            return f"Held out: no world of this experiment is in the training data of {sizes}.{unchecked}"
        bad = "; ".join(f"{m}: {', '.join(w)}" for m, w in self.overlap.items() if w)
        return f"NOT held out: worlds in the training data: {bad}.{unchecked}"


def training_worlds(model: str, home: Path | None = None) -> frozenset[str]:
    """Keys of the worlds model ``model`` and its base models were trained on."""
    from stack.prediction.registry import resolve

    keys: set[str] = set()
    seen_ids: set[str] = set()
    current: str | None = model
    while current is not None and current not in seen_ids:
        seen_ids.add(current)
        info = resolve(current, home)
        keys |= {world_key(w) for w in info.meta.get("data", {}).get("worlds", [])}
        base = info.train.get("base") or {}
        if "worlds" in base:  # the whole lineage, recorded when it was fine-tuned
            keys |= {world_key(w) for w in base["worlds"]}
            break
        current = base.get("id")
    return frozenset(keys)


def check_holdout(spec: ExperimentSpec, home: Path | None = None) -> Holdout:
    """The held-out verdict of every learned mode in ``spec`` over all of its trial worlds."""
    from stack.core import ModelError, UnknownNameError

    worlds = [t.world.label for _, _, t in spec.trial_specs()]
    seen: dict[str, frozenset[str]] = {}
    missing: list[str] = []
    for mode in sorted({c.prediction for c in spec.cells if c.prediction not in NOT_LEARNED}):
        try:
            seen[mode] = training_worlds(mode, home)
        except (ModelError, UnknownNameError):
            missing.append(mode)
    return Holdout(seen, {m: _among(worlds, k) for m, k in seen.items()}, tuple(missing))


def _among(worlds: Iterable[str], keys: frozenset[str]) -> tuple[str, ...]:
    return tuple(sorted({w for w in worlds if world_key(w) in keys}))
