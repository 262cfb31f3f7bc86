"""Held-out evaluation of a model against the baselines on the hidden region (stack/prediction/metrics.py).

``model`` is the network's argmax after the post-processing the planner gets (closing when
``PredictionConfig.closing_enabled``), ``model_raw`` the argmax alone; ``keep_unknown`` and
``wall_extension`` are the baselines of stack/prediction/baselines.py. Each method's report also
holds ``occupied_by_world``: its occupied TP/FP/FN per world, for the world-level bootstrap of
``metrics.f1_margin``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from stack.core.config import PredictionConfig
from stack.prediction.baselines import keep_unknown, wall_extension
from stack.prediction.dataset import WindowDataset
from stack.prediction.encoding import classes_to_codes, codes_to_classes
from stack.prediction.metrics import Confusion, hidden_mask, occupied_counts
from stack.prediction.postprocess import close_occupied
from stack.prediction.predictor import WindowModel, decide

METHODS = ("model", "model_raw", "keep_unknown", "wall_extension")


def evaluate(data: WindowDataset, model: WindowModel | None, prediction: PredictionConfig | None = None, *,
             batch_size: int = 16, progress: Callable[[int, int], None] | None = None) -> dict[str, dict[str, Any]]:
    """Metrics of every method on ``data``'s hidden cells; without ``model`` only the baselines.

    Method -> ``Confusion.report()`` plus ``occupied_by_world`` (world -> [TP, FP, FN]).
    """
    cfg = prediction or PredictionConfig()
    n_out = data.targets.shape[-1]
    conf = {m: Confusion() for m in METHODS if model is not None or not m.startswith("model")}
    worlds = sorted({r.world for r in data.records})
    index = {w: i for i, w in enumerate(worlds)}
    world_of = np.array([index[r.world] for r in data.records], dtype=np.int64)
    by_world = {m: np.zeros((len(worlds), 3), np.int64) for m in conf}
    n = len(data)
    for start in range(0, n, batch_size):
        ins = data.inputs[start:start + batch_size]
        tgs = data.targets[start:start + batch_size]
        mask = hidden_mask(ins, tgs)
        preds = {"keep_unknown": keep_unknown(ins, n_out), "wall_extension": wall_extension(ins, n_out)}
        if model is not None:
            codes = model.predict_codes(classes_to_codes(ins))
            preds["model_raw"] = codes_to_classes(codes)
            if cfg.closing_enabled:
                codes = np.stack([close_occupied(c, cfg.closing_kernel) for c in codes])
            preds["model"] = codes_to_classes(codes)
        for name, p in preds.items():
            conf[name].add(p, tgs, mask)
            np.add.at(by_world[name], world_of[start:start + batch_size], occupied_counts(p, tgs, mask))
        if progress is not None:
            progress(min(start + batch_size, n), n)
    return {name: {**c.report(), "occupied_by_world": dict(zip(worlds, by_world[name].tolist(), strict=True))}
            for name, c in conf.items()}


def calibrate_offset(data: WindowDataset, model: WindowModel, offsets: tuple[float, ...],
                     prediction: PredictionConfig | None = None,
                     progress: Callable[[int, int], None] | None = None) -> dict[float, float]:
    """Occupied F1 (after closing) on ``data``'s hidden cells for each occupied-logit offset.

    The network runs once per window; each offset re-takes the argmax of the same logits."""
    cfg = prediction or PredictionConfig()
    conf = {o: Confusion() for o in offsets}
    n = len(data)
    for start in range(0, n, 16):
        ins, tgs = data.inputs[start:start + 16], data.targets[start:start + 16]
        mask = hidden_mask(ins, tgs)
        logits = model.logits(classes_to_codes(ins)).numpy()
        for o in offsets:
            codes = decide(logits, o)
            if cfg.closing_enabled:
                codes = np.stack([close_occupied(c, cfg.closing_kernel) for c in codes])
            conf[o].add(codes_to_classes(codes), tgs, mask)
        if progress is not None:
            progress(min(start + 16, n), n)
    return {o: float(c.report()["occupied"]["f1"]) for o, c in conf.items()}  # type: ignore[index]
