"""U-Net checkpoints that carry their config, training settings and data manifest.

A checkpoint is a ``torch.save`` dict ``{"format": "prednav-unet/1", "state_dict": ...,
"meta": {...}}`` holding only tensors and plain values, so it loads with
``torch.load(weights_only=True)`` (no pickled code runs). ``meta["model"]`` is the architecture
(width, filters, window sizes, canvas, resolution) that rebuilds the network; ``meta["train"]``
the training settings (loss, beta, epochs, seed, ...); ``meta["data"]`` the dataset hash and
summary. Every way a file can be wrong raises ``ModelError`` with the path and the reason.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch

from stack.core import ConfigError, ModelError
from stack.core.config import PredictionConfig, SubmapConfig
from stack.prediction.dataset import file_sha256
from stack.prediction.unet import CANVAS, UNet

FORMAT = "prednav-unet/1"


def model_meta(config: PredictionConfig, submap: SubmapConfig, resolution_m: float = 0.05) -> dict[str, Any]:
    """The architecture part of a checkpoint's metadata."""
    return {"width": config.width, "encoder_filters": list(config.encoder_filters),
            "decoder_filters": list(config.decoder_filters), "input_cells": submap.input_cells,
            "output_cells": submap.output_cells, "canvas": CANVAS, "resolution_m": resolution_m,
            "input_prior": config.input_prior}


def prediction_config(model: dict[str, Any], base: PredictionConfig | None = None) -> PredictionConfig:
    """``base`` (default PredictionConfig()) with a checkpoint's width, filters and input prior
    (checkpoints from before the input prior existed have none)."""
    return dataclasses.replace(base or PredictionConfig(), width=float(model["width"]),
                               encoder_filters=tuple(int(c) for c in model["encoder_filters"]),
                               decoder_filters=tuple(int(c) for c in model["decoder_filters"]),
                               input_prior=str(model.get("input_prior", "none")))


def save_checkpoint(path: Path, net: UNet, meta: dict[str, Any]) -> str:
    """Write ``net`` and ``meta`` to ``path`` (atomically); returns the file's sha256."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    torch.save({"format": FORMAT, "state_dict": state, "meta": meta}, tmp)
    tmp.replace(path)
    return file_sha256(path)


def load_checkpoint(path: Path) -> tuple[UNet, dict[str, Any]]:
    """The network (eval mode) and metadata stored at ``path``; ModelError says what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file {path} is missing")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a damaged file
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"model file {path} is corrupt or not a prednav checkpoint: {first}") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise ModelError(f"model file {path}: format {got!r}, expected {FORMAT!r}")
    meta = blob.get("meta")
    if not isinstance(meta, dict) or not isinstance(meta.get("model"), dict):
        raise ModelError(f"model file {path}: no architecture metadata ('meta.model')")
    try:
        net = UNet(prediction_config(meta["model"]))
    except (ConfigError, KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"model file {path}: its config does not describe a valid U-Net: {exc}") from None
    if int(meta["model"].get("canvas", -1)) != CANVAS:
        raise ModelError(f"model file {path}: canvas {meta['model'].get('canvas')} != {CANVAS}")
    try:
        net.load_state_dict(blob["state_dict"], strict=True)
    except (RuntimeError, KeyError) as exc:
        raise ModelError(f"model file {path}: weights do not match its config "
                         f"(width {meta['model'].get('width')}): {str(exc).splitlines()[0]}") from None
    net.eval()
    return net, meta
