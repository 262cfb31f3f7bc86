"""Inference: the learned ``MapPredictor`` of the loop (paper Sec. IV-A, Fig. 2).

observed map -> 120 x 120 window around the robot -> one-hot 256 x 256 canvas -> U-Net ->
argmax of the central 150 x 150 logits -> closing of the occupied class (5 x 5) -> merge into
the observed map's unknown cells -> planning map. The network runs in eval mode (batch norm uses
its running statistics), under ``torch.inference_mode``, in channels-last layout (on this CPU
about 1.6x faster for the transposed convolutions; measured in docs/prediction/README.md), with
its batch norms folded into the convolutions (stack/prediction/unet.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from stack.core import OccupancyGrid, Pose2D
from stack.core.config import PredictionConfig, SubmapConfig
from stack.core.interfaces import Prediction
from stack.core.window import extract_window, input_window
from stack.prediction.encoding import OCC, classes_to_codes, codes_to_classes
from stack.prediction.postprocess import close_occupied, merge
from stack.prediction.registry import ModelInfo, load_model, occupied_offset
from stack.prediction.training import encode_inputs
from stack.prediction.unet import UNet, center_logits, fold_batch_norm


class WindowModel:
    """A U-Net as a function from 120 x 120 observed codes to 150 x 150 predicted codes.

    ``occupied_offset`` is added to the occupied logit before the argmax: the model's decision
    threshold, chosen on validation data (``prednav calibrate-predictor``) and kept in its
    registry entry. The class-balanced loss's extra 5x on occupied buys recall with false walls;
    the offset moves the operating point back without retraining.
    """

    def __init__(self, net: UNet, output_cells: int = 150, occupied_offset: float = 0.0) -> None:
        # torch's stubs lack Module.to's memory_format overload (it is supported at runtime)
        self.net: UNet = fold_batch_norm(net).to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        self.output_cells = output_cells
        self.occupied_offset = float(occupied_offset)

    @classmethod
    def of(cls, net: UNet, info: ModelInfo, output_cells: int = 150) -> WindowModel:
        """The model with the decision offset of its registry entry (0 if it has none)."""
        return cls(net, output_cells, occupied_offset(info))

    def logits(self, inputs: NDArray[np.int8]) -> torch.Tensor:
        """(B, 120, 120) ROS codes -> (B, 3, 150, 150) class logits."""
        x = encode_inputs(codes_to_classes(inputs), self.output_cells, self.net.input_prior)
        with torch.inference_mode():
            return center_logits(self.net, x, self.output_cells)

    def predict_codes(self, inputs: NDArray[np.int8]) -> NDArray[np.int8]:
        """(B, 120, 120) ROS codes -> (B, 150, 150) predicted ROS codes (argmax, no closing)."""
        return decide(self.logits(inputs).numpy(), self.occupied_offset)


def decide(logits: NDArray[np.float32], occupied_offset: float = 0.0) -> NDArray[np.int8]:
    """(B, 3, H, W) class logits -> (B, H, W) ROS codes: the argmax after adding
    ``occupied_offset`` to the occupied logit (``logits`` is left as it is)."""
    if occupied_offset:
        logits = logits.copy()
        logits[:, OCC] += occupied_offset
    return classes_to_codes(logits.argmax(axis=1).astype(np.uint8))


class UNetPredictor:
    """``MapPredictor``: predicts the 150 x 150 window around the robot and merges it.

    Inference runs on one torch thread: a trial is one process (batches run one per core), and on
    this 2-core machine two threads measured a p99 of ~0.4 s against ~11 ms on one
    (docs/prediction/README.md).
    """

    def __init__(self, model: WindowModel, name: str, config: PredictionConfig | None = None,
                 submap: SubmapConfig | None = None) -> None:
        torch.set_num_threads(1)
        self.model = model
        self._name = name
        self.config = config or PredictionConfig()
        self.submap = submap or SubmapConfig()

    @property
    def name(self) -> str:
        """The model id (recorded with each trial)."""
        return self._name

    def predict_window(self, observed: OccupancyGrid, pose: Pose2D) -> OccupancyGrid:
        """The post-processed 150 x 150 prediction around ``pose`` (on the observed map's lattice)."""
        inp = input_window(observed, pose, self.submap)
        codes = self.model.predict_codes(inp.data[None])[0]
        if self.config.closing_enabled:
            codes = close_occupied(codes, self.config.closing_kernel)
        # the output window's geometry (origin), the same robot-centred rule as the input window
        frame = extract_window(observed, pose, self.submap.output_cells, robot_aligned=self.submap.robot_aligned)
        return frame.with_data(codes)

    def predict(self, observed: OccupancyGrid, pose: Pose2D) -> Prediction:
        window = self.predict_window(observed, pose)
        return Prediction(merge(observed, window), window)


def load_predictor(model: str, *, prediction: PredictionConfig | None = None, submap: SubmapConfig | None = None,
                   home: Path | None = None) -> UNetPredictor:
    """The predictor of registered model ``model`` ("zero-shot": the shipped one).

    ModelError when its file is missing, corrupt or does not match its config or ``submap``;
    UnknownNameError when no such model is registered. ``prediction`` supplies the
    post-processing switches (closing); the architecture comes from the checkpoint.
    """
    submap = submap or SubmapConfig()
    net, info = load_model(model, home, submap)
    return UNetPredictor(WindowModel.of(net, info, submap.output_cells), info.id, prediction, submap)
