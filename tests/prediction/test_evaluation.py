"""Held-out evaluation: per-world counts and the world-bootstrap margin over a baseline."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stack.cli import main
from stack.core import ConfigError
from stack.prediction.dataset import WindowDataset
from stack.prediction.encoding import FRE, OCC, UNK
from stack.prediction.evaluation import evaluate
from stack.prediction.metrics import Confusion, f1_margin, occupied_counts
from stack.prediction.predictor import WindowModel
from stack.prediction.registry import ModelInfo, load_model
from stack.runtime.tools.collect import CollectSummary


def test_occupied_counts_agree_with_the_confusion() -> None:
    target = np.array([[[OCC, OCC, FRE], [FRE, OCC, UNK]], [[OCC, FRE, FRE], [FRE, FRE, FRE]]], np.uint8)
    pred = np.array([[[OCC, FRE, OCC], [UNK, OCC, OCC]], [[UNK, OCC, FRE], [FRE, FRE, FRE]]], np.uint8)
    mask = target != UNK
    counts = occupied_counts(pred, target, mask)
    np.testing.assert_array_equal(counts, [[2, 1, 1], [0, 1, 1]])  # the OCC on an UNK target is not scored
    c = Confusion()
    c.add(pred, target, mask)
    assert (c.tp["occupied"], c.fp["occupied"], c.fn["occupied"]) == tuple(counts.sum(axis=0))


def test_margin_is_zero_for_equal_methods_and_positive_when_one_wins_everywhere() -> None:
    rng = np.random.default_rng(4)
    b = rng.integers(5, 50, size=(12, 3))
    same = f1_margin(b, b)
    assert (same.difference, same.low, same.high, same.worlds) == (0.0, 0.0, 0.0, 12)
    better = b.copy()
    better[:, 0] += 10  # ten more true positives in every world
    m = f1_margin(better, b)
    assert 0 < m.low <= m.difference <= m.high
    one = f1_margin(better[:1], b[:1])  # a single world: every resample is that world
    assert one.low == one.difference == one.high > 0
    with pytest.raises(ConfigError, match="worlds, 3"):
        f1_margin(b, b[:, :2])


def test_world_counts_add_up_to_the_reported_f1(tiny_model: ModelInfo, tiny_data: CollectSummary,
                                                tiny_home: Path) -> None:
    net, info = load_model(tiny_model.id, tiny_home)
    data = WindowDataset([tiny_data.out_dir])
    result = evaluate(data, WindowModel.of(net, info))
    for name in ("model", "model_raw", "wall_extension", "keep_unknown"):
        by_world = result[name]["occupied_by_world"]
        assert set(by_world) == {r.world for r in data.records}
        tp, fp, fn = np.sum(list(by_world.values()), axis=0)
        assert tp + fn == result[name]["occupied"]["support"]
        assert round(2 * tp / (2 * tp + fp + fn), 4) == result[name]["occupied"]["f1"]


def test_report_writes_the_margin_table(tiny_model: ModelInfo, tiny_data: CollectSummary, tiny_home: Path,
                                        tmp_path: Path) -> None:
    out = tmp_path / "report"
    assert main(["predictor-report", "--models", tiny_model.id, "--sets", f"tiny={tiny_data.out_dir}",
                 "--out", str(out), "--figures", "--home", str(tiny_home)]) == 0
    doc = json.loads((out / "eval.json").read_text())
    mg = doc["tiny"]["margin_vs_wall_extension"][tiny_model.id]
    f1 = doc["tiny"][tiny_model.id]["occupied"]["f1"] - doc["tiny"]["wall_extension"]["occupied"]["f1"]
    assert mg["difference"] == pytest.approx(f1, abs=2e-4) and mg["low"] <= mg["difference"] <= mg["high"]
    assert mg["worlds"] == 1
    assert f"| tiny | {tiny_model.id} | 1 | {mg['difference']:+.3f} |" in (out / "eval.md").read_text()
