"""The prediction step of the loop: a ``MapPredictor`` chosen by mode name.

``none``: the planner sees the observed map only (unknown counts as free for planning).
``oracle``: unknown cells in the robot's 7.5 m output window take the ground truth — the upper
bound that a perfect predictor would reach (an ablation, not a method).
``known-map``: the planner sees the whole ground truth (the planner/controller tests of a fully
known map; not a perception mode).
Learned modes: ``zero-shot`` (the shipped U-Net) and model ids from ``stack.prediction.registry``
(HOME/models of the data dir ``home`` the caller passes; None: the shipped model only);
``predictor.name`` is the model id, recorded with each trial.

``available_predictors(home)`` lists every mode a trial may name, typed, for the server (which
talks to the stack through ``stack.runtime`` only).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from stack.core import OccupancyGrid, Pose2D, UnknownNameError
from stack.core.config import StackConfig
from stack.core.interfaces import MapPredictor, Prediction
from stack.core.window import extract_window, paste_window

BUILTIN_MODES = ("none", "oracle", "known-map")
BUILTIN_DESCRIPTIONS = {
    "none": "no prediction: the planner sees the observed map only",
    "oracle": "unknown cells in the 7.5 m output window take the ground truth (upper bound; an ablation)",
    "known-map": "the planner sees the whole ground truth (planner/controller tests)",
}


@dataclass(frozen=True, slots=True)
class PredictorEntry:
    """One prediction mode a trial may name: a built-in mode or a registered model."""

    id: str  # the mode name / model id (TrialSpec.prediction)
    kind: Literal["builtin", "learned"]
    description: str = ""
    path: Path | None = None  # the checkpoint of a learned model
    shipped: bool = False  # a model shipped inside the package (stack/prediction/models)
    info: dict[str, Any] = field(default_factory=dict)  # a learned model's registry summary (JSON-ready)


def available_predictors(home: Path | None) -> list[PredictorEntry]:
    """The built-in modes, then the registered models of data dir ``home`` (and the shipped ones), by id.

    Unreadable model metadata is skipped by the registry (listing never fails on one bad file).
    """
    from stack.prediction.registry import (
        SHIPPED_ID,
        ZERO_SHOT,
        list_models,  # torch: only when models are asked for
    )

    builtin = [PredictorEntry(m, "builtin", BUILTIN_DESCRIPTIONS[m]) for m in BUILTIN_MODES]
    learned = []
    shipped = [m for m in list_models(home) if m.id == SHIPPED_ID]
    if shipped:  # "zero-shot" (the paper's name, used by the shipped experiment files) is the shipped model
        m = shipped[0]
        learned.append(PredictorEntry(ZERO_SHOT, "learned", f"the shipped model ({SHIPPED_ID}), not fine-tuned",
                                      m.path, True, {**m.public(), "alias_of": SHIPPED_ID}))
    for m in list_models(home):
        if m.id in BUILTIN_MODES:
            continue
        loss = m.train.get("loss")
        what = f"U-Net width {m.width:g}" + (f", {loss} loss" if loss else "")
        learned.append(PredictorEntry(m.id, "learned", f"{'shipped' if m.shipped else 'trained'} {what}",
                                      m.path, m.shipped, m.public()))
    return builtin + learned


def prediction_modes(home: Path | None) -> list[str]:
    """Every mode name a trial may use with data dir ``home`` (the built-ins, "zero-shot", model ids)."""
    return [e.id for e in available_predictors(home)]


def check_prediction_mode(mode: str, available: list[str]) -> None:
    """UnknownNameError (listing the valid names) unless ``mode`` is in ``available``: the one check
    of a mode name, shared by the loop (``make_predictor``), the CLI and the server."""
    if mode not in available:
        raise UnknownNameError("prediction mode", mode, available)


class NoPrediction:
    """The observed map is the planning map."""

    name = "none"

    def predict(self, observed: OccupancyGrid, pose: Pose2D) -> Prediction:
        return Prediction(observed, None)


class OraclePredictor:
    """Fills unknown observed cells inside the output window with the ground truth."""

    name = "oracle"

    def __init__(self, truth: OccupancyGrid, window_cells: int) -> None:
        self._truth = truth
        self._cells = window_cells

    def predict(self, observed: OccupancyGrid, pose: Pose2D) -> Prediction:
        # The same robot-centred window a learned predictor fills (stack.core.window), on the
        # observed map's lattice, holding the truth; merged by the same rule.
        window = extract_window(observed, pose, self._cells)
        rows, cols = np.indices(window.data.shape)
        truth = self._truth.values_at(window.cell_to_world(rows.ravel(), cols.ravel()))
        window = window.with_data(truth.reshape(window.data.shape))
        return Prediction(paste_window(window, observed, only_unknown=True), window)


class KnownMap:
    """The ground truth is the planning map (everything known)."""

    name = "known-map"

    def __init__(self, truth: OccupancyGrid) -> None:
        self._truth = truth

    def predict(self, observed: OccupancyGrid, pose: Pose2D) -> Prediction:
        return Prediction(self._truth, None)


def make_predictor(mode: str, truth: OccupancyGrid, config: StackConfig, *,
                   home: Path | None = None) -> MapPredictor:
    """The predictor for ``mode``; learned modes come from data dir ``home`` (None: the shipped
    model only); unknown names list the valid ones."""
    if mode == "none":
        return NoPrediction()
    if mode == "oracle":
        return OraclePredictor(truth, config.submap.output_cells)
    if mode == "known-map":
        return KnownMap(truth)
    # learned modes: "zero-shot" (the shipped model) or a registry id; ModelError when its file is
    # missing, corrupt or does not match, so the trial does not start (torch is imported only here)
    from stack.prediction.predictor import load_predictor
    check_prediction_mode(mode, prediction_modes(home))
    return load_predictor(mode, prediction=config.prediction, submap=config.submap, home=home)
