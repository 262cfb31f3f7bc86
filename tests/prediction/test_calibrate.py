"""The calibrated decision offset: chosen on validation data, stored with the model, applied at
inference, inherited by fine-tuning; the shipped model cannot be overwritten."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from stack.cli import main
from stack.core import OCCUPIED
from stack.prediction.dataset import WindowDataset
from stack.prediction.predictor import WindowModel
from stack.prediction.registry import ModelInfo, load_model, occupied_offset, resolve
from stack.runtime.tools.collect import CollectSummary


def _copy(info: ModelInfo, home: Path, new_id: str) -> None:
    models = home / "models"
    models.mkdir(parents=True, exist_ok=True)
    shutil.copy(info.path, models / f"{new_id}.pt")
    doc = info.path.with_suffix(".json").read_text().replace(f'"id": "{info.id}"', f'"id": "{new_id}"')
    (models / f"{new_id}.json").write_text(doc.replace(f'"file": "{info.id}.pt"', f'"file": "{new_id}.pt"'))


def test_offset_moves_the_occupied_decision(tiny_model: ModelInfo, tiny_data: CollectSummary, tiny_home: Path) -> None:
    net, info = load_model("tiny", tiny_home)
    inputs = WindowDataset([tiny_data.out_dir]).inputs[:4]
    from stack.prediction.encoding import classes_to_codes

    codes = classes_to_codes(inputs)
    plain = WindowModel(net).predict_codes(codes)
    never = WindowModel(net, occupied_offset=-1e6).predict_codes(codes)
    always = WindowModel(net, occupied_offset=1e6).predict_codes(codes)
    assert not (never == OCCUPIED).any() and (always == OCCUPIED).all()
    np.testing.assert_array_equal(WindowModel(net, occupied_offset=0.0).predict_codes(codes), plain)


def test_calibrate_stores_the_best_offset_and_finetune_inherits_it(
        tiny_model: ModelInfo, tiny_data: CollectSummary, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _copy(tiny_model, tmp_path, "cal")
    rc = main(["calibrate-predictor", "--model", "cal", "--data", str(tiny_data.out_dir), "--home", str(tmp_path),
               "--offsets", "-1", "0", "1"])
    assert rc == 0 and "(chosen)" in capsys.readouterr().out
    info = resolve("cal", tmp_path)
    decision = info.meta["decision"]
    assert decision["occupied_logit_offset"] in (-1.0, 0.0, 1.0)
    assert decision["occupied_f1"] == max(decision["scores"].values())
    assert occupied_offset(info) == decision["occupied_logit_offset"]
    load_model("cal", tmp_path)  # the checkpoint still matches its (edited) metadata
    rc = main(["finetune", "--base", "cal", "--data", str(tiny_data.out_dir), "--id", "cal-ft", "--max-steps", "1",
               "--home", str(tmp_path)])
    assert rc == 0
    ft = resolve("cal-ft", tmp_path).meta["decision"]
    assert ft["occupied_logit_offset"] == decision["occupied_logit_offset"] and ft["inherited_from"] == "cal"


def test_calibrating_the_shipped_model_is_refused(tiny_data: CollectSummary,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    before = resolve("zero-shot").path.with_suffix(".json").read_text()
    assert main(["calibrate-predictor", "--model", "zero-shot", "--data", str(tiny_data.out_dir)]) != 0
    assert "shipped" in capsys.readouterr().err
    assert resolve("zero-shot").path.with_suffix(".json").read_text() == before
