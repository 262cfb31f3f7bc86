"""Continual learning in a new environment, as the paper does it (Sec. V, "fine-tuned"):

1. drive the new environment at low speed and record self-supervised pairs (``collect``),
2. fine-tune the shipped (or any registered) model on them offline (``train_model`` with a base,
   keeping the base's loss beta and rotation augmentation),
3. re-evaluate base and fine-tuned model on pairs recorded in held-out worlds of the same
   environment (other seeds, or other maps), against the baselines.

Each step is its own command as well (``prednav collect``, ``prednav finetune``,
``prednav eval-predictor``); ``prednav adapt`` runs all three and writes a report.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stack.core import ConfigError
from stack.core.config import PredictionConfig, PredictionTrainConfig
from stack.prediction.dataset import WindowDataset
from stack.prediction.evaluation import evaluate
from stack.prediction.predictor import WindowModel
from stack.prediction.registry import load_model, prednav_home
from stack.prediction.training import Progress, train_model
from stack.runtime.tools.collect import collect


@dataclass(frozen=True, slots=True)
class AdaptReport:
    """What ``adapt`` did and measured."""

    model_id: str
    base: str
    train_dir: Path
    eval_dir: Path
    train_samples: int
    eval_samples: int
    scores: dict[str, dict[str, Any]]  # method -> metrics on the eval pairs ("base", "adapted", baselines)
    report: Path  # JSON written next to the data

    def table(self) -> str:
        """A Markdown table of occupied and free F1 per method."""
        lines = ["| method | occ P | occ R | occ F1 | free F1 |", "|---|---|---|---|---|"]
        for name, r in self.scores.items():
            o, f = r["occupied"], r["free"]
            lines.append(f"| {name} | {o['precision']:.3f} | {o['recall']:.3f} | {o['f1']:.3f} | {f['f1']:.3f} |")
        return "\n".join(lines)


def adapt(worlds: Sequence[str], eval_worlds: Sequence[str], model_id: str, *, base: str = "zero-shot",
          home: Path | None = None, speed_mps: float = 1.0, seed: int = 0,
          train: PredictionTrainConfig | None = None, progress: Callable[[str], None] | None = None,
          collect_progress: Callable[[str, int], None] | None = None,
          train_progress: Progress | None = None) -> AdaptReport:
    """Collect in ``worlds``, fine-tune ``base`` into ``model_id``, evaluate on ``eval_worlds``;
    ``progress`` hears each stage, ``collect_progress`` each world driven, ``train_progress``
    each training step."""
    if not worlds or not eval_worlds:
        raise ConfigError("adapt: give at least one world to learn from and one to evaluate on")
    overlap = sorted(set(worlds) & set(eval_worlds))
    if overlap:
        raise ConfigError(f"adapt: evaluation worlds must differ from the training worlds: {', '.join(overlap)}")
    say = progress or (lambda _msg: None)
    root = prednav_home(home) / "datasets" / f"adapt-{model_id}"
    train_dir, eval_dir = root / "train", root / "eval"
    say(f"collecting {len(worlds)} world(s) at {speed_mps:g} m/s")
    got = collect(worlds, train_dir, speed_mps=speed_mps, seed=seed, progress=collect_progress)
    say(f"collecting {len(eval_worlds)} evaluation world(s)")
    held = collect(eval_worlds, eval_dir, speed_mps=speed_mps, seed=seed + 50_000, progress=collect_progress)
    base_net, base_info = load_model(base, home)
    beta = base_info.train.get("cb_beta", PredictionConfig().cb_beta)
    say(f"fine-tuning {base_info.id} -> {model_id}")
    # a step budget, not epochs: adaptation data sets differ in size (epochs only bound it)
    train = train or PredictionTrainConfig(epochs=100, max_steps=500, lr=2e-4, seed=seed)
    # the base's augmentation, as its loss beta: continuous angles would turn the straight walls it
    # learnt into staircases (docs/prediction/README.md)
    train = dataclasses.replace(train, rotate=base_info.train.get("rotate", train.rotate),
                                rotation=base_info.train.get("rotation", train.rotation))
    train_model([train_dir], model_id, prediction=PredictionConfig(cb_beta=beta), train=train, home=home,
                base=base, progress=train_progress)
    new_net, new_info = load_model(model_id, home)
    say("evaluating")
    data = WindowDataset([eval_dir])
    before = evaluate(data, WindowModel.of(base_net, base_info))
    after = evaluate(data, WindowModel.of(new_net, new_info))
    scores = {"base": before["model"], "adapted": after["model"],
              "wall_extension": after["wall_extension"], "keep_unknown": after["keep_unknown"]}
    report = root / "report.json"
    report.write_text(json.dumps({"model": model_id, "base": base_info.id, "worlds": list(worlds),
                                  "eval_worlds": list(eval_worlds), "train_samples": got.samples,
                                  "eval_samples": held.samples, "scores": scores}, indent=2))
    return AdaptReport(model_id, base_info.id, train_dir, eval_dir, got.samples, held.samples, scores, report)
