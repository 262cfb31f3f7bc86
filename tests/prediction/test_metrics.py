"""Hidden-region metrics (golden values on hand-made arrays) and the wall-extension baseline."""

from __future__ import annotations

import numpy as np

from stack.prediction.baselines import extend_walls, keep_unknown, wall_extension
from stack.prediction.encoding import FRE, OCC, UNK
from stack.prediction.metrics import Confusion, hidden_mask


def test_golden_counts() -> None:
    target = np.array([[OCC, OCC, FRE, FRE],
                       [FRE, FRE, FRE, UNK]], np.uint8)
    pred = np.array([[OCC, FRE, OCC, FRE],
                     [UNK, FRE, FRE, OCC]], np.uint8)
    mask = np.ones_like(target, bool)
    mask[target == UNK] = False  # only known target cells are scored
    c = Confusion()
    c.add(pred, target, mask)
    r = c.report()
    # occupied: TP 1 (0,0), FP 1 (0,2), FN 1 (0,1) -> IoU 1/3, P 1/2, R 1/2, F1 1/2
    assert r["occupied"] == {"iou": 0.3333, "precision": 0.5, "recall": 0.5, "f1": 0.5, "support": 2}
    # free: TP 3 (0,3),(1,1),(1,2); FP 1 (0,1); FN 2 (0,2),(1,0 predicted unknown)
    assert r["free"] == {"iou": 0.5, "precision": 0.75, "recall": 0.6, "f1": 0.6667, "support": 5}
    assert r["accuracy"] == round(4 / 7, 4) and r["coverage"] == round(6 / 7, 4) and r["hidden_cells"] == 7
    # within one cell, the stray wall cell (0, 2) touches the true wall and (0, 1) touches (0, 0)
    assert r["occupied_within_1"] == {"precision": 1.0, "recall": 1.0, "f1": 1.0}


def test_tolerant_wall_metric_forgives_one_cell_not_two() -> None:
    target = np.full((1, 9, 9), FRE, np.uint8)
    target[0, 4, :] = OCC
    mask = np.ones_like(target, bool)
    for offset, expected in ((1, 1.0), (2, 0.0)):
        pred = np.full_like(target, FRE)
        pred[0, 4 + offset, :] = OCC
        c = Confusion()
        c.add(pred, target, mask)
        r = c.report()
        assert r["occupied"]["f1"] == 0.0 and r["occupied_within_1"]["f1"] == expected


def test_empty_ratios_are_zero_and_hidden_mask_includes_the_ring() -> None:
    r = Confusion().report()
    assert r["occupied"]["f1"] == 0.0 and r["accuracy"] == 0.0
    inp = np.full((1, 120, 120), FRE, np.uint8)
    tgt = np.full((1, 150, 150), FRE, np.uint8)
    m = hidden_mask(inp, tgt)
    assert m.sum() == 150 * 150 - 120 * 120  # only the 15-cell ring beyond the input is hidden
    assert not m[0, 75, 75] and m[0, 0, 0]
    assert (keep_unknown(inp, 150)[0][m[0]] == UNK).all()


def test_wall_extension_continues_straight_walls_through_unknown_only() -> None:
    canvas = np.full((40, 40), UNK, np.uint8)
    canvas[10:30, 5:20] = FRE
    canvas[10, 5:20] = OCC  # a wall along x that leaves the seen area at col 19
    canvas[20, 5:8] = OCC  # too short to count as a straight wall
    canvas[10, 30] = FRE  # seen free space where the wall would continue: it stops there
    out = extend_walls(canvas, min_run=9)
    assert (out[10, 20:30] == OCC).all() and out[10, 30] == FRE and out[10, 31] == UNK
    assert (out[10, 0:5] == OCC).all()  # the other sense, to the window edge
    assert (out[20, 8:20] == canvas[20, 8:20]).all() and (out[21:30, 20] == UNK).all()
    known = canvas != UNK
    assert (out[known] == canvas[known]).all()
    batch = wall_extension(canvas[None, 5:35, 5:35], 40)
    assert batch.shape == (1, 40, 40)


def test_wall_extension_continues_diagonal_walls_both_ways() -> None:
    canvas = np.full((40, 40), UNK, np.uint8)
    for i in range(12, 24):
        canvas[i, i] = OCC  # a 45 degree wall (row = col)
        canvas[i, 39 - i] = OCC  # a 135 degree wall (row + col = 39)
    canvas[30, 30] = FRE  # seen free space on the 45 degree line: the wall stops before it
    out = extend_walls(canvas, min_run=9)
    diag = np.array([out[i, i] for i in range(40)])
    assert (diag[:30] == OCC).all() and diag[30] == FRE and (diag[31:] == UNK).all()
    anti = np.array([out[i, 39 - i] for i in range(40)])
    assert (anti == OCC).all()
    off = np.ones((40, 40), bool)
    for i in range(40):
        off[i, i] = off[i, 39 - i] = False
    assert (out[off] == canvas[off]).all()  # nothing off the two lines
