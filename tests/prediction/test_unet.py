"""U-Net architecture: the paper's layer counts and channel numbers (Sec. IV-A-2), at width 1.0 and small."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torch import nn

from stack.core import ConfigError
from stack.core.config import PredictionConfig
from stack.prediction.training import crop_logits
from stack.prediction.unet import CANVAS, UNet, center_logits, parameter_count


def _convs(net: UNet) -> tuple[list[nn.Conv2d], list[nn.ConvTranspose2d]]:
    down = [m for m in net.down.modules() if isinstance(m, nn.Conv2d)]
    up = [m for m in net.up.modules() if isinstance(m, nn.ConvTranspose2d)]
    return down, up


def test_full_width_matches_the_paper() -> None:
    net = UNet(PredictionConfig(width=1.0))
    down, up = _convs(net)
    assert len(down) == 7 and len(up) == 7
    assert [c.out_channels for c in down] == [64, 128, 256, 512, 512, 512, 512]
    assert all(c.kernel_size == (4, 4) and c.stride == (2, 2) for c in down + up)
    # the paper's decoder numbers are the channels entering each upsampling layer (after the skip)
    assert [c.in_channels for c in up] == [512, 1024, 1024, 1024, 512, 256, 128]
    assert up[-1].out_channels == 3
    assert sum(isinstance(m, nn.BatchNorm2d) for m in net.down.modules()) == 7
    assert sum(isinstance(m, nn.ReLU) for m in net.down.modules()) == 7


def test_small_width_scales_every_layer() -> None:
    net = UNet(PredictionConfig(width=0.125))
    down, up = _convs(net)
    assert [c.out_channels for c in down] == [8, 16, 32, 64, 64, 64, 64]
    assert [c.in_channels for c in up] == [64, 128, 128, 128, 64, 32, 16]
    assert parameter_count(net) < parameter_count(UNet(PredictionConfig(width=0.25)))


def test_forward_shapes_full_width_and_one_training_step() -> None:
    torch.manual_seed(0)
    net = UNet(PredictionConfig(width=1.0))
    x = torch.zeros(2, 3, CANVAS, CANVAS)
    x[:, 2] = 1.0
    out = net(x)
    assert out.shape == (2, 3, CANVAS, CANVAS)
    opt = torch.optim.SGD(net.parameters(), lr=1e-3)
    loss = nn.functional.cross_entropy(out, torch.full((2, CANVAS, CANVAS), 1))
    loss.backward()
    opt.step()
    assert net.down[0][0].weight.grad is not None
    net.eval()
    with torch.inference_mode():
        assert net(x[:1]).shape == (1, 3, CANVAS, CANVAS)


def test_skip_wiring_joins_layer_i_with_n_minus_i() -> None:
    net = UNet(PredictionConfig(width=0.0625))
    seen: list[tuple[int, int]] = []
    for layer in net.up:
        conv = layer if isinstance(layer, nn.ConvTranspose2d) else layer[0]
        conv.register_forward_hook(lambda m, i, o: seen.append((i[0].shape[1], i[0].shape[-1])))
    net(torch.zeros(1, 3, CANVAS, CANVAS))
    # up-layer k receives 2 ** k spatial cells (bottleneck 2x2 at k=1) and the channels of the paper
    assert [s for _, s in seen] == [2, 4, 8, 16, 32, 64, 128]
    assert [c for c, _ in seen] == list(net.decoder_in_channels)


def test_bad_input_and_inconsistent_filters_raise() -> None:
    net = UNet(PredictionConfig(width=0.0625))
    with pytest.raises(ConfigError):
        net(torch.zeros(1, 3, 150, 150))
    bad = dataclasses.replace(PredictionConfig(), decoder_filters=(512, 1024, 1024, 1024, 512, 256, 64))
    with pytest.raises(ConfigError, match="skips"):
        UNet(bad)


def test_center_logits_equal_the_cropped_full_output() -> None:
    torch.manual_seed(0)
    net = UNet(PredictionConfig(width=0.0625)).eval()
    for m in net.modules():  # non-trivial statistics, so a band error would show
        if isinstance(m, nn.BatchNorm2d):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    x = torch.randn(2, 3, CANVAS, CANVAS)
    with torch.inference_mode():
        full = net(x)
        for cells in (150, 149, 7, CANVAS):
            got = center_logits(net, x, cells)
            assert got.shape == (2, 3, cells, cells)
            torch.testing.assert_close(got, crop_logits(full, cells), rtol=1e-5, atol=1e-5)
    with pytest.raises(ConfigError, match="eval-mode"):
        center_logits(net.train(), x, 150)
