"""Training and fine-tuning of the U-Net (paper Sec. IV-A-3/4).

Each step draws a batch of recorded pairs, rotates input and target together by a random angle
(stack/prediction/augment.py), encodes the input as a one-hot 256 x 256 canvas, and minimises
the class-balanced cross-entropy (stack/prediction/loss.py) of the central 150 x 150 logits
against the final-map window, with Adam (PredictionTrainConfig). Deterministic for a seed on
one thread: numpy drives the batch order and angles, torch.manual_seed the initial weights.
The checkpoint (written at the end of each epoch) carries architecture, training settings,
class weights, loss history, elapsed time and the dataset hash and summary.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from stack.core import ConfigError
from stack.core.config import PredictionConfig, PredictionTrainConfig, SubmapConfig
from stack.prediction.augment import mirror_pair, random_rotation, rotate_pair
from stack.prediction.baselines import extend_walls
from stack.prediction.checkpoint import model_meta, prediction_config, save_checkpoint
from stack.prediction.dataset import WindowDataset
from stack.prediction.encoding import OCC, UNK, embed_center
from stack.prediction.loss import loss_weights, weighted_cross_entropy
from stack.prediction.registry import ModelInfo, check_id, load_model, models_dir, register
from stack.prediction.unet import CANVAS, N_CLASSES, UNet, input_channels, parameter_count

log = logging.getLogger(__name__)

Progress = Callable[[int, int, float], None]  # (step, total steps, loss)


def encode_inputs(inputs: np.ndarray, output_cells: int, input_prior: str = "none") -> torch.Tensor:
    """(B, n_in, n_in) class indices -> (B, 3, 256, 256) one-hot canvases (channels-last), with a
    fourth channel for ``input_prior`` "wall_extension" (stack/prediction/unet.py).

    Built directly in (B, H, W, C) memory, which is the channels-last layout the network runs in,
    so no copy is needed to hand it over."""
    windows = [embed_center(a, output_cells, UNK) for a in inputs]
    canvases = np.stack([embed_center(w, CANVAS, UNK) for w in windows])
    x = np.zeros((*canvases.shape, input_channels(input_prior)), dtype=np.float32)
    for c in range(N_CLASSES):  # a compare per class: a third of put_along_axis's time
        x[..., c] = canvases == c
    if input_prior != "none":
        for k, w in enumerate(windows):
            x[k, ..., N_CLASSES] = embed_center(((extend_walls(w) == OCC) & (w == UNK)).astype(np.uint8), CANVAS, 0)
    return torch.from_numpy(x).permute(0, 3, 1, 2)


def make_batch(data: WindowDataset, idx: np.ndarray, rng: np.random.Generator, rotate: bool,
               output_cells: int, rotation: str = "continuous",
               input_prior: str = "none") -> tuple[torch.Tensor, torch.Tensor]:
    """Network inputs (B, 3 or 4, 256, 256) and labels (B, 150, 150) of samples ``idx``."""
    ins, tgs = [], []
    for i in idx:
        a, t = data.inputs[i], data.targets[i]
        if rotate:
            a, t = rotate_pair(a, t, random_rotation(rng, rotation))
            if rotation == "dihedral" and rng.integers(2):
                a, t = mirror_pair(a, t)
        ins.append(a)
        tgs.append(t)
    return (encode_inputs(np.stack(ins), output_cells, input_prior),
            torch.from_numpy(np.stack(tgs).astype(np.int64)))


def crop_logits(logits: torch.Tensor, cells: int) -> torch.Tensor:
    """The central ``cells`` x ``cells`` of (B, C, 256, 256) logits."""
    o = (logits.shape[-1] - cells) // 2
    return logits[..., o:o + cells, o:o + cells]


def recalibrate_batch_norm(net: UNet, data: WindowDataset, train: PredictionTrainConfig, output_cells: int,
                           seed: int) -> None:
    """Set every batch norm's running statistics to their average over ``train.bn_recalibration_batches``
    augmented training batches, computed with the current weights.

    The moving averages (momentum 0.1) trail weights that change every step, and the network
    learns to lean on the statistics of each batch; at inference (batch 1, eval mode) a model
    evaluated with them scored occupied F1 0.66 on its own training windows against 0.79 with
    batch statistics (the wall-extension-prior model after 4 epochs, 600 windows). Re-estimated
    population statistics gave 0.79 in eval mode. Training itself is unchanged (own rng)."""
    bns = [m for m in net.modules() if isinstance(m, nn.BatchNorm2d)]
    momenta = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over the batches below
    rng = np.random.default_rng(seed)
    was_training = net.training
    net.train()
    with torch.no_grad():
        for _ in range(train.bn_recalibration_batches):
            idx = rng.choice(len(data), min(train.batch_size, len(data)), replace=False)
            x, _ = make_batch(data, idx, rng, train.rotate, output_cells, train.rotation, net.input_prior)
            net(x)
    for m, momentum in zip(bns, momenta, strict=True):
        m.momentum = momentum
    net.train(was_training)


def learning_rate(train: PredictionTrainConfig, step: int, total: int) -> float:
    """Learning rate of optimiser step ``step`` (0-based) of ``total`` under ``train.lr_schedule``."""
    if train.lr_schedule == "cosine":
        return train.lr * 0.5 * (1.0 + math.cos(math.pi * step / total))
    return train.lr


def fit(net: UNet, data: WindowDataset, weights: np.ndarray, train: PredictionTrainConfig,
        output_cells: int, progress: Progress | None = None,
        on_epoch: Callable[[int, list[float]], None] | None = None) -> list[float]:
    """Optimise ``net`` on ``data``; returns the mean loss of each epoch."""
    torch.set_num_threads(train.threads)
    rng = np.random.default_rng(train.seed)
    opt = torch.optim.Adam(net.parameters(), lr=train.lr, betas=(train.adam_beta1, 0.999))
    w = torch.as_tensor(weights, dtype=torch.float32)
    n = len(data)
    per_epoch = max(1, int(np.ceil(n / train.batch_size)))
    total = per_epoch * train.epochs
    if train.max_steps:
        total = min(total, train.max_steps)
    history: list[float] = []
    step = 0
    net.train()
    for epoch in range(train.epochs):
        order = rng.permutation(n)
        losses = []
        for b in range(per_epoch):
            if step >= total:
                break
            idx = order[b * train.batch_size:(b + 1) * train.batch_size]
            x, y = make_batch(data, idx, rng, train.rotate, output_cells, train.rotation, net.input_prior)
            for group in opt.param_groups:
                group["lr"] = learning_rate(train, step, total)
            loss = weighted_cross_entropy(crop_logits(net(x), output_cells), y, w)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            step += 1
            losses.append(loss.item())
            if progress is not None:
                progress(step, total, losses[-1])
        if losses:
            history.append(float(np.mean(losses)))
            if train.bn_recalibration_batches:
                recalibrate_batch_norm(net, data, train, output_cells, train.seed + 7919 * (epoch + 1))
            if on_epoch is not None:
                on_epoch(epoch, history)
        if step >= total:
            break
    net.eval()
    return history


def train_model(data_dirs: Sequence[Path], model_id: str, *, prediction: PredictionConfig | None = None,
                train: PredictionTrainConfig | None = None, submap: SubmapConfig | None = None,
                home: Path | None = None, base: str | None = None,
                progress: Progress | None = None) -> ModelInfo:
    """Train (or, with ``base``, fine-tune) a U-Net on ``data_dirs`` and register it as ``model_id``.

    Fine-tuning starts from the weights of registered model ``base`` and keeps its architecture.
    """
    check_id(model_id)
    train = train or PredictionTrainConfig()
    submap = submap or SubmapConfig()
    pcfg = prediction or PredictionConfig()
    data = WindowDataset(data_dirs)
    if len(data) == 0:
        raise ConfigError(f"no samples in {', '.join(map(str, data_dirs))}")
    torch.manual_seed(train.seed)
    base_meta: dict[str, Any] = {}
    if base is not None:
        net, base_info = load_model(base, home, submap)
        # the lineage's training worlds travel with the model, so the held-out check
        # (stack/runtime/batch/holdout.py) still works where the base is not installed
        lineage = {*base_info.meta.get("data", {}).get("worlds", []),
                   *(base_info.train.get("base") or {}).get("worlds", [])}
        base_meta = {"id": base_info.id, "sha256": base_info.meta.get("sha256"), "worlds": sorted(lineage)}
        pcfg = prediction_config(base_info.meta["model"], pcfg)
    else:
        net = UNet(pcfg)
    # torch's stubs lack Module.to's memory_format overload (it is supported at runtime)
    net = net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    counts = data.class_counts()
    weights = loss_weights(train.loss, counts, pcfg.cb_beta, pcfg.occupied_weight)
    out = models_dir(home) / f"{model_id}.pt"
    meta: dict[str, Any] = {
        "model": model_meta(pcfg, submap),
        "train": {**dataclasses.asdict(train), "cb_beta": pcfg.cb_beta, "occupied_weight": pcfg.occupied_weight,
                  "optimizer": "adam", "base": base_meta or None},
        "class_counts_per_window": [round(float(c), 2) for c in counts],
        "class_weights": [round(float(c), 6) for c in weights],
        "data": {"dirs": [str(d) for d in data_dirs], **data.summary()},
        "parameters": parameter_count(net),
        "torch": str(torch.__version__),
    }
    if base is not None and base_info.meta.get("decision"):
        # a fine-tuned model keeps its base's calibrated decision rule until recalibrated
        meta["decision"] = {**base_info.meta["decision"], "inherited_from": base_info.id}
    t0 = time.perf_counter()

    def checkpoint(epoch: int, history: list[float]) -> None:
        meta.update(history=[round(h, 5) for h in history], epochs_done=epoch + 1,
                    train_time_s=round(time.perf_counter() - t0, 1),
                    created=datetime.now(UTC).isoformat(timespec="seconds"))
        save_checkpoint(out, net, meta)

    history = fit(net, data, weights, train, submap.output_cells, progress, on_epoch=checkpoint)
    checkpoint(meta.get("epochs_done", 1) - 1, history)
    log.info("trained %s in %.0f s: loss %s", model_id, meta["train_time_s"], history)
    return register(out, model_id, meta, home)
