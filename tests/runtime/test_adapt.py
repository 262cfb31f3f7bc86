"""``prednav adapt``: collect in new worlds, fine-tune the shipped model, score it on held-out worlds."""

import json
from pathlib import Path

import pytest

from stack.cli import main
from stack.core import ConfigError
from stack.prediction.registry import resolve
from stack.runtime.tools.adapt import adapt


def test_adapt_collects_finetunes_registers_and_scores(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["adapt", "--worlds", "straight:1", "--eval-worlds", "straight:2", "--id", "straight-ft",
               "--max-steps", "3", "--home", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "| adapted |" in out and "| base |" in out and "| wall_extension |" in out
    info = resolve("straight-ft", tmp_path)
    assert info.path.is_file() and info.meta["train"]["base"]["id"] == "unet-w0125-shipped"
    report = json.loads((tmp_path / "datasets" / "adapt-straight-ft" / "report.json").read_text())
    assert report["train_samples"] > 0 and report["eval_samples"] > 0
    assert set(report["scores"]) == {"base", "adapted", "wall_extension", "keep_unknown"}
    assert report["worlds"] == ["straight:1"] and report["eval_worlds"] == ["straight:2"]
    # fine-tuning keeps the base's augmentation (the shipped model's is not the default)
    shipped_rotation = resolve("zero-shot").meta["train"]["rotation"]
    assert shipped_rotation != "continuous" and info.meta["train"]["rotation"] == shipped_rotation
    data = str(tmp_path / "datasets" / "adapt-straight-ft" / "train")
    for extra, rotation in (([], shipped_rotation), (["--rotation", "continuous"], "continuous")):
        assert main(["finetune", "--base", "zero-shot", "--data", data, "--id", "ft-cli", "--max-steps", "1",
                     "--home", str(tmp_path), *extra]) == 0
        assert resolve("ft-cli", tmp_path).meta["train"]["rotation"] == rotation


def test_adapt_refuses_evaluating_on_its_training_worlds(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="straight:1"):
        adapt(["straight:1"], ["straight:1"], "x", home=tmp_path)
    assert not (tmp_path / "datasets").exists()
