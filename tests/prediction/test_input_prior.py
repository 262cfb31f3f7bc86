"""The wall-extension input prior: its channel, its network, its checkpoints, and the folded
batch norm of the inference copy (stack/prediction/unet.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from stack.core import ConfigError
from stack.core.config import PredictionConfig, PredictionTrainConfig
from stack.prediction.baselines import extend_walls
from stack.prediction.encoding import FRE, OCC, UNK, embed_center
from stack.prediction.registry import load_model
from stack.prediction.training import encode_inputs, train_model
from stack.prediction.unet import CANVAS, UNet, fold_batch_norm
from stack.runtime.tools.collect import CollectSummary


def _window() -> np.ndarray:
    """A 120 x 120 input: a room corner whose walls run out of the seen area."""
    w = np.full((120, 120), UNK, np.uint8)
    w[40:80, 40:80] = FRE
    w[40, 40:80] = OCC
    w[40:80, 40] = OCC
    return w


def test_prior_channel_marks_exactly_the_cells_wall_extension_fills() -> None:
    win = _window()
    plain = encode_inputs(win[None], 150)
    x = encode_inputs(win[None], 150, "wall_extension")
    assert plain.shape == (1, 3, CANVAS, CANVAS) and x.shape == (1, 4, CANVAS, CANVAS)
    assert torch.equal(x[:, :3], plain) and x.is_contiguous(memory_format=torch.channels_last)
    canvas = embed_center(embed_center(win, 150, UNK), CANVAS, UNK)
    assert torch.equal(plain.argmax(dim=1)[0], torch.from_numpy(canvas).long())
    assert (plain.sum(dim=1) == 1).all()  # one-hot
    w150 = embed_center(win, 150, UNK)
    filled = (extend_walls(w150) == OCC) & (w150 == UNK)
    expected = embed_center(filled.astype(np.uint8), CANVAS, 0)
    np.testing.assert_array_equal(x[0, 3].numpy(), expected)
    assert filled.sum() > 0 and filled[15 + 40, :15 + 40].all()  # the wall along x goes on to the edge


def test_a_prior_network_takes_four_channels_and_says_so() -> None:
    net = UNet(PredictionConfig(width=0.0625, input_prior="wall_extension"))
    assert net.down[0][0].in_channels == 4
    with pytest.raises(ConfigError, match=r"\(B, 4, 128k, 128k\)"):
        net(torch.zeros(1, 3, CANVAS, CANVAS))
    with pytest.raises(ConfigError, match="input_prior"):
        PredictionConfig(input_prior="walls")


def test_prior_model_trains_checkpoints_and_finetunes_with_its_prior(
        tiny_data: CollectSummary, tmp_path: Path) -> None:
    train = PredictionTrainConfig(epochs=1, batch_size=4, max_steps=2, rotation="right_angles", seed=1)
    info = train_model([tiny_data.out_dir], "tiny-prior", train=train, home=tmp_path,
                       prediction=PredictionConfig(width=0.0625, input_prior="wall_extension"))
    assert info.meta["model"]["input_prior"] == "wall_extension"
    net, _ = load_model("tiny-prior", tmp_path)
    assert net.input_prior == "wall_extension" and net.down[0][0].in_channels == 4
    tuned = train_model([tiny_data.out_dir], "tiny-prior-ft", train=train, home=tmp_path, base="tiny-prior")
    assert tuned.meta["model"]["input_prior"] == "wall_extension"


def test_checkpoints_without_a_prior_entry_load_as_the_papers_input(tmp_path: Path) -> None:
    """A checkpoint written before the input prior existed (no 'input_prior' in its metadata)."""
    from stack.core.config import SubmapConfig
    from stack.prediction.checkpoint import load_checkpoint, model_meta, save_checkpoint

    config = PredictionConfig(width=0.0625)
    old = {k: v for k, v in model_meta(config, SubmapConfig()).items() if k != "input_prior"}
    save_checkpoint(tmp_path / "old.pt", UNet(config), {"model": old})
    net, _ = load_checkpoint(tmp_path / "old.pt")
    assert net.input_prior == "none" and net.down[0][0].in_channels == 3


def test_folded_batch_norm_gives_the_same_logits_and_leaves_the_network_alone() -> None:
    torch.manual_seed(0)
    net = UNet(PredictionConfig(width=0.0625)).eval()
    for m in net.modules():
        if isinstance(m, nn.BatchNorm2d):
            m.running_mean.uniform_(-1, 1)
            m.running_var.uniform_(0.5, 2)
            m.weight.data.uniform_(0.5, 2)
            m.bias.data.uniform_(-1, 1)
    x = encode_inputs(_window()[None], 150)
    folded = fold_batch_norm(net)
    assert not any(isinstance(m, nn.BatchNorm2d) for m in folded.modules())
    assert sum(isinstance(m, nn.BatchNorm2d) for m in net.modules()) == 13
    with torch.inference_mode():
        torch.testing.assert_close(folded(x), net(x), rtol=1e-4, atol=1e-4)


def test_batch_norm_recalibration_sets_the_population_statistics(tiny_data: CollectSummary) -> None:
    """With one batch holding every pair (no rotation), the re-estimated statistics of the first
    batch norm are exactly the mean and variance of the first convolution over the data, and
    whatever the moving averages held before is gone."""
    from stack.prediction.dataset import WindowDataset
    from stack.prediction.training import recalibrate_batch_norm

    data = WindowDataset([tiny_data.out_dir])
    train = PredictionTrainConfig(batch_size=len(data), rotate=False, bn_recalibration_batches=3)
    net = UNet(PredictionConfig(width=0.0625)).eval()
    bn = net.down[0][1]
    bn.running_mean.fill_(50.0)
    bn.running_var.fill_(1e-3)
    recalibrate_batch_norm(net, data, train, 150, seed=0)
    assert not net.training and bn.momentum == 0.1
    with torch.no_grad():
        h = net.down[0][0](encode_inputs(data.inputs, 150))
    # torch's CPU batch norm sums 300 k float32 values per channel: equal to ~1e-3, not bit for bit
    torch.testing.assert_close(bn.running_mean, h.mean(dim=(0, 2, 3)), rtol=1e-2, atol=5e-3)
    torch.testing.assert_close(bn.running_var, h.var(dim=(0, 2, 3), unbiased=True), rtol=1e-2, atol=5e-3)


def test_recalibration_leaves_the_training_run_unchanged(tiny_data: CollectSummary, tmp_path: Path) -> None:
    histories = []
    for batches in (0, 4):
        train = PredictionTrainConfig(epochs=2, batch_size=8, rotation="right_angles", seed=2,
                                      bn_recalibration_batches=batches)
        info = train_model([tiny_data.out_dir], f"recal-{batches}", train=train, home=tmp_path,
                           prediction=PredictionConfig(width=0.0625))
        histories.append(info.meta["history"])
    assert histories[0] == histories[1]
