"""The U-Net of the paper's Sec. IV-A-2 (pix2pix's U-Net generator, Isola et al. 2017), in PyTorch.

Encoder: 7 x (conv 4x4 stride 2 padding 1, batch norm, ReLU) with filters
64, 128, 256, 512, 512, 512, 512. Decoder: 7 upsampling layers (transposed conv 4x4 stride 2
padding 1); the first six are followed by batch norm and ReLU, the last one outputs the 3 class
logits (occupied, free, unknown).

Reading of the paper's decoder numbers (512, 1024, 1024, 1024, 512, 256, 128): as in pix2pix's
``UnetGenerator`` they are the channels *entering* each upsampling layer, i.e. after the skip
concatenation. Upsampling layer k (k = 1..7) receives the bottleneck (k = 1: 512 channels) or
``cat(up_{k-1}, enc_{7-k+1})`` and the skip joins encoder layer i with decoder layer n - i:
up_1 (512) + enc_6 (512) = 1024, up_2 + enc_5 = 1024, up_3 + enc_4 = 1024, up_4 (256) + enc_3 = 512,
up_5 (128) + enc_2 = 256, up_6 (64) + enc_1 = 128 -> up_7 -> 3 logits. Hence every up-layer
k < 7 outputs as many channels as the encoder layer it is concatenated with, and
``decoder_filters[k] == 2 * encoder_filters[6 - k]`` for k >= 1 (checked).

Width multiplier: every channel count is ``max(1, round(c * width))``; width 1.0 is the paper's
network (41.8 M parameters at 7 levels).

Fitting 120 -> 150 into seven stride-2 layers (a deviation the paper leaves open; DESIGN.md allows
it when written down): the 120 x 120 observed window is placed at the centre of the 150 x 150
output window (15 unknown cells each side: exactly the geometry of stack.core.window, where the
input window sits 15 cells inside the output window), and that canvas is padded with unknown to
256 x 256 (53 cells each side). The network maps 256 -> 2 x 2 at the bottleneck -> 256 and the
central 150 x 150 of its output are the prediction. Resolution stays 0.05 m/cell, so a wall is
as thick and a corridor as wide as the mapper draws them, and the 7.5 m output keeps its full
extent. The alternatives are worse: resizing 150 -> 128 changes the resolution to 0.059 m/cell
(walls of 3-6 cells alias and the nearest-neighbour round trip moves them by a cell), cropping to
128 throws away 11 of the 15 cells of the ring beyond the input window, and a 128 input has a
1 x 1 bottleneck. The padding costs compute (measured in docs/prediction/README.md: the shipped
width runs within the 10 ms budget at 256 on this CPU).

Input prior (a second deviation, off by default: ``PredictionConfig.input_prior``): with
"wall_extension" the one-hot canvas gets a fourth channel, 1 on the hidden cells the
wall-extension baseline (stack/prediction/baselines.py) fills. The paper's network has to
rediscover from a 6 m window that a straight wall goes on; on indoor maps that rule alone is a
strong predictor. With the rule as an input the network learns where it is wrong and what it
cannot say (free space, corners). Measured against a matched control without it
(docs/prediction/README.md): small on axis-aligned worlds (+0.007 validation occupied F1),
large on the unseen 45-degree family (+0.14 held out). The rule costs ~0.65 ms per window.
"""

from __future__ import annotations

import copy

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from stack.core import ConfigError, ModelError
from stack.core.config import PredictionConfig

N_CLASSES = 3  # channel / class index: 0 occupied, 1 free, 2 unknown
CANVAS = 256  # network input side [cells]; 2**7 for seven stride-2 layers


def input_channels(input_prior: str) -> int:
    """Channels of the network input: the one-hot classes, plus one for an input prior."""
    return N_CLASSES + (input_prior != "none")


def scaled(channels: int, width: float) -> int:
    """``channels`` times the width multiplier, at least 1."""
    return max(1, round(channels * width))


def check_filters(config: PredictionConfig) -> None:
    """ConfigError unless the decoder numbers follow the skip reading of the module docstring."""
    enc, dec = config.encoder_filters, config.decoder_filters
    expected = (enc[6], *(2 * enc[6 - k] for k in range(1, 7)))
    if tuple(dec) != expected:
        raise ConfigError(
            f"PredictionConfig.decoder_filters {tuple(dec)} do not match the U-Net skips i <-> n-i for "
            f"encoder_filters {tuple(enc)}: expected {expected}")


class UNet(nn.Module):
    """pix2pix U-Net with 7 down and 7 up layers; input (B, 3 or 4, 256, 256) one-hot (+ prior),
    output (B, 3, 256, 256) class logits."""

    def __init__(self, config: PredictionConfig | None = None) -> None:
        super().__init__()
        config = config or PredictionConfig()
        check_filters(config)
        enc = [scaled(c, config.width) for c in config.encoder_filters]
        self.encoder_channels = tuple(enc)
        self.input_prior = config.input_prior
        self.in_channels = input_channels(config.input_prior)
        self.down = nn.ModuleList()
        c_in = self.in_channels
        for c_out in enc:
            self.down.append(nn.Sequential(
                nn.Conv2d(c_in, c_out, 4, stride=2, padding=1, bias=False),
                nn.BatchNorm2d(c_out),
                nn.ReLU(inplace=True),
            ))
            c_in = c_out
        self.up = nn.ModuleList()
        dec_in: list[int] = []
        for k in range(7):
            c_in = enc[6] if k == 0 else 2 * enc[6 - k]
            dec_in.append(c_in)
            if k < 6:
                c_out = enc[5 - k]
                self.up.append(nn.Sequential(
                    nn.ConvTranspose2d(c_in, c_out, 4, stride=2, padding=1, bias=False),
                    nn.BatchNorm2d(c_out),
                    nn.ReLU(inplace=True),
                ))
            else:
                self.up.append(nn.ConvTranspose2d(c_in, N_CLASSES, 4, stride=2, padding=1))
        self.decoder_in_channels = tuple(dec_in)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) one-hot (+ prior) with H, W multiples of 128 -> (B, 3, H, W) class logits."""
        c = self.in_channels
        if x.ndim != 4 or x.shape[1] != c or x.shape[2] % 128 or x.shape[3] % 128:
            raise ConfigError(f"UNet input must be (B, {c}, 128k, 128k), got {tuple(x.shape)}")
        return self.decode(self.encode(x))

    def encode(self, x: torch.Tensor) -> list[torch.Tensor]:
        """The output of every encoder layer, the bottleneck last."""
        skips: list[torch.Tensor] = []
        for layer in self.down:
            x = layer(x)
            skips.append(x)
        return skips

    def decode(self, skips: list[torch.Tensor],
               bands: list[tuple[int, int, int, int]] | None = None) -> torch.Tensor:
        """Logits from the encoder outputs (consumed). With ``bands`` (``center_bands``), up-layer k
        runs on rows and columns [i0, i1) of its input only and keeps its outputs [o0, o1)."""
        x = skips.pop()  # the bottleneck feeds up-layer 1 without a skip
        for k, layer in enumerate(self.up):
            i0, i1, o0, o1 = bands[k] if bands else (0, None, 0, None)
            x = x[:, :, i0:i1, i0:i1] if k == 0 else torch.cat([x, skips.pop()[:, :, i0:i1, i0:i1]], dim=1)
            x = layer(x)
            if o1 is not None:  # a band (o1 is None only without bands)
                x = x[:, :, o0 - 2 * i0:o1 - 2 * i0, o0 - 2 * i0:o1 - 2 * i0]
        return x


def center_logits(net: UNet, x: torch.Tensor, cells: int) -> torch.Tensor:
    """The central ``cells`` x ``cells`` of ``net(x)``, each up-layer run only where that crop needs it.

    A 4x4 stride-2 transposed convolution with padding 1 gives output o from inputs
    floor((o - 1) / 2) and floor((o + 1) / 2), so a band of outputs needs a band of inputs one
    cell wider each side at half the size; the extra border outputs are cut off again. Per-cell
    layers (batch norm in eval mode, ReLU) do not widen the band, so in eval mode the result is
    that of ``net(x)`` cropped. The 150-cell window is 59 % of the 256 canvas per side, and the
    last two up-layers cost most: the shipped network's 4.7 ms p50 fall to 3.4 ms on this CPU.
    """
    side = x.shape[-1]
    if net.training or x.ndim != 4 or x.shape[-2] != side or not 0 < cells <= side:
        raise ConfigError(f"center_logits wants an eval-mode net and a square (B, C, N, N) input with "
                          f"0 < cells <= N, got {tuple(x.shape)} and cells={cells}")
    return net.decode(net.encode(x), center_bands(side, cells, len(net.up)))


def center_bands(side: int, cells: int, layers: int) -> list[tuple[int, int, int, int]]:
    """Per up-layer, first to last: the input band [i0, i1) it needs and the output band [o0, o1)
    it keeps, for the central ``cells`` of a ``side`` canvas (see ``center_logits``)."""
    bands = []
    o0 = (side - cells) // 2
    o1, size = o0 + cells, side
    for _ in range(layers):
        size //= 2
        i0, i1 = max(0, (o0 - 1) // 2), min(size, o1 // 2 + 1)
        bands.append((i0, i1, o0, o1))
        o0, o1 = i0, i1
    return bands[::-1]


def fold_batch_norm(net: UNet) -> UNet:
    """An inference copy of ``net`` with each batch norm folded into the convolution before it.

    In eval mode batch norm is an affine map per channel, so it becomes the convolution's scale
    and bias (one pass over the activations fewer per layer; ~0.4 ms per window for the shipped
    model on this CPU). The copy is for inference only: it no longer has batch-norm statistics.
    """
    folded = copy.deepcopy(net).eval()
    for layer in (*folded.down, *folded.up):
        if isinstance(layer, nn.Sequential) and isinstance(layer[1], nn.BatchNorm2d):
            conv = layer[0]
            if not isinstance(conv, (nn.Conv2d, nn.ConvTranspose2d)):
                raise ModelError(f"fold_batch_norm: a batch norm follows a {type(conv).__name__}, not a convolution")
            layer[0] = fuse_conv_bn_eval(conv, layer[1], transpose=isinstance(conv, nn.ConvTranspose2d))
            layer[1] = nn.Identity()
    return folded


def parameter_count(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
