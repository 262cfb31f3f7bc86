"""Prediction metrics on the hidden region (what the network adds beyond the sensor).

Hidden cells of a sample: unknown in the input (the 120 x 120 observed window embedded in the
150 x 150 output window, so the 15-cell ring beyond the input counts as unknown) and known
(occupied or free) in the target, the robot's final map. On those cells, for each class c of
occupied and free, micro-averaged over all samples:

    IoU_c = TP / (TP + FP + FN)   precision_c = TP / (TP + FP)   recall_c = TP / (TP + FN)
    F1_c  = 2 TP / (2 TP + FP + FN)

A predicted "unknown" on a hidden cell is a miss (FN) of the true class and no false positive.
Accuracy = share of hidden cells whose predicted class equals the target's; coverage = share of
hidden cells predicted as known. A ratio whose denominator is 0 is reported as 0.

Supplementary, ``occupied_within_1``: the same precision/recall/F1 of the occupied class with a
tolerance of one cell (5 cm, 8-neighbourhood): a predicted wall cell counts as right when a
target wall cell lies within one cell of it, a target wall cell as found when a predicted one
does (the boundary-F1 of segmentation benchmarks). The mapper's walls are one or two cells
thick, so a wall predicted one cell off scores zero in the exact metric although a planner with
a 0.4 m obstacle radius cannot tell the difference.

Margins between two methods (``f1_margin``): windows of one world are strongly correlated (the
same walls seen from neighbouring poses), so the interval of an occupied-F1 difference comes from
a paired bootstrap over worlds (clusters), not over windows or cells.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from stack.core import ConfigError
from stack.prediction.encoding import FRE, IGNORE, OCC, UNK, embed_center

SCORED = (("occupied", OCC), ("free", FRE))


def hidden_mask(inputs: NDArray[np.uint8], targets: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """(B, 150, 150) cells unknown in the embedded input and known in the target."""
    n = targets.shape[-1]
    canv = np.stack([embed_center(a, n, UNK) for a in inputs])
    return (canv == UNK) & (targets != UNK) & (targets != IGNORE)


@dataclass
class Confusion:
    """Counts accumulated over samples: per scored class TP, FP, FN, plus hidden/correct/known."""

    tp: dict[str, int] = field(default_factory=lambda: {n: 0 for n, _ in SCORED})
    fp: dict[str, int] = field(default_factory=lambda: {n: 0 for n, _ in SCORED})
    fn: dict[str, int] = field(default_factory=lambda: {n: 0 for n, _ in SCORED})
    hidden: int = 0
    correct: int = 0
    known: int = 0
    tol: dict[str, int] = field(default_factory=lambda: {"pred": 0, "pred_hit": 0, "true": 0, "true_hit": 0})

    def add(self, pred: NDArray[np.uint8], target: NDArray[np.uint8], mask: NDArray[np.bool_]) -> None:
        """Accumulate predicted vs target classes on ``mask`` (arrays of the same shape)."""
        if pred.shape != target.shape or mask.shape != target.shape:
            raise ConfigError(f"Confusion.add: shapes differ {pred.shape}, {target.shape}, {mask.shape}")
        p, t = pred[mask], target[mask]
        for name, c in SCORED:
            self.tp[name] += int(np.count_nonzero((p == c) & (t == c)))
            self.fp[name] += int(np.count_nonzero((p == c) & (t != c)))
            self.fn[name] += int(np.count_nonzero((p != c) & (t == c)))
        self._add_tolerant(pred, target, mask)
        self.hidden += int(p.size)
        self.correct += int(np.count_nonzero(p == t))
        self.known += int(np.count_nonzero(p != UNK))

    def _add_tolerant(self, pred: NDArray[np.uint8], target: NDArray[np.uint8], mask: NDArray[np.bool_]) -> None:
        kernel = np.ones((3, 3), np.uint8)
        for p, t, m in zip(pred.reshape(-1, *pred.shape[-2:]), target.reshape(-1, *target.shape[-2:]),
                           mask.reshape(-1, *mask.shape[-2:]), strict=True):
            po, to = (p == OCC).astype(np.uint8), (t == OCC).astype(np.uint8)
            near_t, near_p = cv2.dilate(to, kernel).astype(bool), cv2.dilate(po, kernel).astype(bool)
            ph, th = po.astype(bool) & m, to.astype(bool) & m
            self.tol["pred"] += int(ph.sum())
            self.tol["pred_hit"] += int((ph & near_t).sum())
            self.tol["true"] += int(th.sum())
            self.tol["true_hit"] += int((th & near_p).sum())

    def report(self) -> dict[str, object]:
        """Per-class IoU/precision/recall/F1, accuracy, coverage and the hidden cell count."""
        out: dict[str, object] = {}
        for name, _ in SCORED:
            tp, fp, fn = self.tp[name], self.fp[name], self.fn[name]
            out[name] = {"iou": _ratio(tp, tp + fp + fn), "precision": _ratio(tp, tp + fp),
                         "recall": _ratio(tp, tp + fn), "f1": _ratio(2 * tp, 2 * tp + fp + fn),
                         "support": tp + fn}
        prec, rec = _ratio(self.tol["pred_hit"], self.tol["pred"]), _ratio(self.tol["true_hit"], self.tol["true"])
        out["occupied_within_1"] = {"precision": prec, "recall": rec,
                                    "f1": round(2 * prec * rec / (prec + rec), 4) if prec + rec else 0.0}
        out["accuracy"] = _ratio(self.correct, self.hidden)
        out["coverage"] = _ratio(self.known, self.hidden)
        out["hidden_cells"] = self.hidden
        return out


def occupied_counts(pred: NDArray[np.uint8], target: NDArray[np.uint8],
                    mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """(B, 3) occupied-class TP, FP, FN of each sample on its ``mask`` cells."""
    p, t = (pred == OCC) & mask, (target == OCC) & mask
    axes = (-2, -1)
    return np.stack([(p & t).sum(axes), (p & ~t).sum(axes), (~p & t).sum(axes)], axis=-1).astype(np.int64)


@dataclass(frozen=True, slots=True)
class Margin:
    """Occupied F1 of method a minus method b, with a percentile bootstrap interval over worlds."""

    difference: float
    low: float
    high: float
    level: float
    worlds: int


def f1_margin(a: NDArray[np.int64], b: NDArray[np.int64], *, resamples: int = 2000, level: float = 0.95,
              seed: int = 0) -> Margin:
    """Micro-F1(a) - micro-F1(b) from (worlds, 3) TP/FP/FN counts of the same worlds, and its interval.

    Each resample draws worlds with replacement and scores both methods on the same draw (paired)."""
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 3 or len(a) == 0:
        raise ConfigError(f"f1_margin wants two (worlds, 3) count arrays of one shape, got {a.shape}, {b.shape}")

    def f1(c: NDArray[np.int64]) -> NDArray[np.float64]:
        tp, fp, fn = c[..., 0], c[..., 1], c[..., 2]
        den = 2 * tp + fp + fn
        return np.where(den > 0, 2 * tp / np.maximum(den, 1), 0.0)

    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(a), size=(resamples, len(a)))
    diffs = f1(a[pick].sum(axis=1)) - f1(b[pick].sum(axis=1))
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(diffs, [tail, 100 - tail])
    point = float(f1(a.sum(axis=0)) - f1(b.sum(axis=0)))
    return Margin(round(point, 4), round(float(lo), 4), round(float(hi), 4), level, len(a))


def _ratio(a: int, b: int) -> float:
    return round(a / b, 4) if b else 0.0
