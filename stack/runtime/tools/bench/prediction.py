"""Bench cases of map prediction (paper Sec. IV-A) on real observed windows.

predict_shipped / predict_full: one forward pass (batch 1, one-hot 256 x 256 canvas plus the
wall-extension channel for a model that has one -> argmax of the central 150 x 150) of the
shipped model and of the paper's full-width network (untrained
weights: the cost does not depend on them). predict_stage: the loop's whole prediction step on a
global observed map, as ``UNetPredictor.predict`` (window extraction, network, 5 x 5 closing,
merge into the observed map's unknown cells). Inputs are the observed maps of a scripted drive
through a generated office world (seed 1; the perception bench's world), cycled along the route.
All on one torch thread, as the loop's predictor runs (stack/prediction/predictor.py).
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from stack.runtime.tools.scripted_drive import MapSnapshot

_WORLD = "office:1"
_WINDOWS = 24


@functools.lru_cache(maxsize=1)
def _snapshots() -> tuple[MapSnapshot, ...]:
    from stack.runtime.tools.scripted_drive import drive_route
    from stack.world.spec import load_world

    world = load_world(_WORLD)
    drive = drive_route(world.grid, world.route, speed_mps=1.0, rng=np.random.default_rng(0), keep_snapshots=True)
    snaps = list(drive.snapshots)
    step = max(1, len(snaps) // _WINDOWS)
    return tuple(snaps[::step][:_WINDOWS])  # cached: the three cases share one drive


def _windows() -> np.ndarray:
    from stack.core.window import input_window

    return np.stack([input_window(s.grid, s.pose_world).data for s in _snapshots()])


def _forward(width: float | None) -> Callable[[], object]:
    import torch

    from stack.core.config import PredictionConfig
    from stack.prediction.predictor import WindowModel
    from stack.prediction.registry import load_model
    from stack.prediction.unet import UNet

    torch.set_num_threads(1)
    net, info = load_model("zero-shot") if width is None else (UNet(PredictionConfig(width=width)), None)
    model = WindowModel(net) if info is None else WindowModel.of(net, info)
    cycle = itertools.cycle(_windows())
    return lambda: model.predict_codes(next(cycle)[None])


def _stage() -> Callable[[], object]:
    from stack.prediction.predictor import load_predictor

    predictor = load_predictor("zero-shot")
    cycle = itertools.cycle(_snapshots())

    def step() -> object:
        snap = next(cycle)
        return predictor.predict(snap.grid, snap.pose_world)

    return step


CASES: dict[str, Callable[[], Callable[[], object]]] = {
    "predict_shipped": lambda: _forward(None),
    "predict_full": lambda: _forward(1.0),
    "predict_stage": _stage,
}
