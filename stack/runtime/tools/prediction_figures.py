"""Figures for map prediction (docs/prediction/): side-by-side windows and a metric chart.

Side by side (the paper's Figs. 4 and 5): per held-out sample, the observed input, the target
(the robot's final map), each model's post-processed prediction and the wall-extension
baseline. Colours: free white, occupied black, unknown grey; the red square is the 120 x 120
input window inside the 150 x 150 output window.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stack.core.config import PredictionConfig
from stack.prediction.baselines import keep_unknown, wall_extension
from stack.prediction.dataset import WindowDataset
from stack.prediction.encoding import OCC, classes_to_codes, codes_to_classes
from stack.prediction.metrics import hidden_mask
from stack.prediction.postprocess import close_occupied
from stack.prediction.predictor import WindowModel


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_RGB = np.array([[0, 0, 0], [255, 255, 255], [150, 150, 150]], np.uint8)  # occupied, free, unknown


def pick_samples(data: WindowDataset, count: int) -> list[int]:
    """Up to ``count`` samples, one per world family (the part of the world spec before ':'), each
    the window of its family with the most hidden occupied cells."""
    best: dict[str, tuple[int, int]] = {}
    for start in range(0, len(data), 64):
        ins, tgs = data.inputs[start:start + 64], data.targets[start:start + 64]
        score = ((tgs == OCC) & hidden_mask(ins, tgs)).sum(axis=(1, 2))
        for k, s in enumerate(score):
            i = start + k
            family = data.records[i].world.split(":")[0].split("@")[0]
            if family not in best or s > best[family][1]:
                best[family] = (i, int(s))
    return [i for i, _ in list(best.values())[:count]]


def _predict(model: WindowModel, inputs: NDArray[np.uint8], cfg: PredictionConfig) -> NDArray[np.uint8]:
    codes = model.predict_codes(classes_to_codes(inputs))
    if cfg.closing_enabled:
        codes = np.stack([close_occupied(c, cfg.closing_kernel) for c in codes])
    return codes_to_classes(codes)


def side_by_side(data: WindowDataset, models: Mapping[str, WindowModel], out: Path, count: int = 8,
                 cfg: PredictionConfig | None = None) -> Path:
    """Write a PNG: rows = samples, columns = input, target, each model, wall extension."""
    plt = _pyplot()
    cfg = cfg or PredictionConfig()
    idx = pick_samples(data, count)
    ins, tgs = data.inputs[idx], data.targets[idx]
    n = tgs.shape[-1]
    cols: dict[str, NDArray[np.uint8]] = {"observed input": keep_unknown(ins, n), "target (final map)": tgs}
    cols.update({name: _predict(m, ins, cfg) for name, m in models.items()})
    cols["wall extension"] = wall_extension(ins, n)
    fig, axes = plt.subplots(len(idx), len(cols), figsize=(2.2 * len(cols), 2.3 * len(idx)), squeeze=False)
    off = (n - ins.shape[-1]) / 2 - 0.5
    for r, i in enumerate(idx):
        for c, (title, arr) in enumerate(cols.items()):
            ax = axes[r][c]
            ax.imshow(_RGB[arr[r]], origin="lower", interpolation="nearest")
            ax.add_patch(plt.Rectangle((off, off), ins.shape[-1], ins.shape[-1], fill=False, ec="red", lw=0.8))
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(title, fontsize=8)
            if c == 0:
                ax.set_ylabel(data.records[i].world, fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def metric_chart(results: Mapping[str, Mapping[str, Mapping[str, object]]], out: Path,
                 methods: Sequence[str]) -> Path:
    """Bar chart of occupied F1 / IoU and free F1 per dataset (``results[dataset][method]``)."""
    plt = _pyplot()
    sets = list(results)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, (cls, key) in zip(axes, (("occupied", "f1"), ("occupied", "iou"), ("free", "f1")), strict=True):
        width = 0.8 / len(methods)
        for k, m in enumerate(methods):
            vals = [float(results[s][m][cls][key]) if m in results[s] else 0.0 for s in sets]  # type: ignore[index]
            ax.bar(np.arange(len(sets)) + k * width, vals, width, label=m)
        ax.set_xticks(np.arange(len(sets)) + 0.4 - width / 2, sets, fontsize=8)
        ax.set_title(f"{cls} {key.upper() if key == 'iou' else 'F1'} (hidden cells)", fontsize=9)
        ax.set_ylim(0, 1)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
