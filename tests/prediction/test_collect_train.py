"""Collection writes a valid manifest and shards; a short training run learns and checkpoints."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import torch

from stack.core import FREE, OCCUPIED, UNKNOWN
from stack.core.config import StackConfig
from stack.prediction.checkpoint import load_checkpoint
from stack.prediction.dataset import WindowDataset, dataset_hash, read_manifest
from stack.prediction.registry import ModelInfo
from stack.runtime.tools.collect import CollectSummary


def test_collect_writes_manifest_and_shards(tiny_data: CollectSummary) -> None:
    m = read_manifest(tiny_data.out_dir)
    assert m["input_cells"] == 120 and m["output_cells"] == 150 and m["resolution_m"] == 0.05
    assert [s["world"] for s in m["shards"]] == ["straight:0"]
    assert len(m["samples"]) == tiny_data.samples == m["shards"][0]["n"] > 5
    times = [s["time_s"] for s in m["samples"]]
    assert times == sorted(times) and all(len(s["pose"]) == 3 for s in m["samples"])
    with np.load(tiny_data.out_dir / m["shards"][0]["file"]) as z:
        inputs, targets = z["inputs"], z["targets"]
    assert inputs.dtype == np.int8 and inputs.shape == (tiny_data.samples, 120, 120)
    assert targets.shape == (tiny_data.samples, 150, 150)
    assert set(np.unique(targets)) <= {UNKNOWN, FREE, OCCUPIED}
    # self-supervision: the target (final map) knows at least what the input knew, around the same pose
    inner = targets[:, 15:135, 15:135]
    assert np.count_nonzero(inner != UNKNOWN) >= np.count_nonzero(inputs != UNKNOWN)
    assert (targets != UNKNOWN).sum() > (inputs != UNKNOWN).sum()
    assert len(dataset_hash(m)) == 64
    assert m["depth_filter"] == dataclasses.asdict(StackConfig().depth_filter)  # what shaped the inputs


def test_training_reduces_the_loss_and_checkpoint_carries_config_and_data(
        tiny_model: ModelInfo, tiny_data: CollectSummary) -> None:
    meta = tiny_model.meta
    history = meta["history"]
    assert len(history) == 4 and history[-1] < history[0]
    net, ck = load_checkpoint(tiny_model.path)
    assert ck["model"]["width"] == 0.0625 and ck["model"]["input_cells"] == 120
    assert ck["train"]["loss"] == "class_balanced" and ck["train"]["cb_beta"] == 0.9999
    assert ck["train"]["seed"] == 3 and ck["train"]["epochs"] == 4
    data = WindowDataset([tiny_data.out_dir])
    assert ck["data"]["hash"] == data.summary()["hash"] == dataset_hash(read_manifest(tiny_data.out_dir))
    assert ck["data"]["samples"] == tiny_data.samples
    assert len(ck["class_weights"]) == 3 and ck["class_weights"][0] > ck["class_weights"][1]
    assert json.loads(tiny_model.path.with_suffix(".json").read_text())["sha256"] == meta["sha256"]
    assert not net.training and isinstance(net.down[0][0].weight, torch.nn.Parameter)


def test_finetune_starts_from_the_base_weights(tiny_model: ModelInfo, tiny_data: CollectSummary) -> None:
    from stack.core.config import PredictionTrainConfig
    from stack.prediction.registry import load_model
    from stack.prediction.training import train_model

    home = tiny_model.path.parent.parent
    train = PredictionTrainConfig(epochs=1, batch_size=4, max_steps=1, rotate=True, seed=5, lr=1e-12)
    info = train_model([tiny_data.out_dir], "tiny-ft", train=train, home=home, base="tiny")
    assert info.meta["train"]["base"]["id"] == "tiny" and info.meta["model"] == tiny_model.meta["model"]
    assert info.meta["train"]["base"]["worlds"] == tiny_model.meta["data"]["worlds"]  # the lineage's worlds
    base, _ = load_model("tiny", home)
    tuned, _ = load_model("tiny-ft", home)
    w0, w1 = base.down[0][0].weight, tuned.down[0][0].weight
    assert torch.allclose(w0, w1, atol=1e-6)  # a negligible step from the base, not a fresh init


def test_collect_cli_records_with_the_chosen_gradient_filter(tmp_path: Path) -> None:
    from stack.cli import main

    assert main(["collect", "--worlds", "straight:0", "--out", str(tmp_path / "d"), "--speed", "3",
                 "--depth-filter", "depth"]) == 0
    assert read_manifest(tmp_path / "d")["depth_filter"]["domain"] == "depth"
