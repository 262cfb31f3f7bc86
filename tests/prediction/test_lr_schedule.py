"""The learning-rate schedule of training (PredictionTrainConfig.lr_schedule)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from stack.core import ConfigError
from stack.core.config import PredictionConfig, PredictionTrainConfig
from stack.prediction.training import learning_rate, train_model
from stack.runtime.tools.collect import CollectSummary


def test_cosine_falls_from_lr_to_zero_and_constant_stays() -> None:
    cos = PredictionTrainConfig(lr=1e-3, lr_schedule="cosine")
    rates = [learning_rate(cos, s, 100) for s in range(100)]
    assert rates[0] == pytest.approx(1e-3) and rates[50] == pytest.approx(5e-4)
    assert all(a > b for a, b in zip(rates, rates[1:], strict=False)) and 0 < rates[-1] < 1e-6
    const = PredictionTrainConfig(lr=1e-3)
    assert {learning_rate(const, s, 100) for s in range(100)} == {1e-3}
    with pytest.raises(ConfigError, match="lr_schedule"):
        PredictionTrainConfig(lr_schedule="step")


def test_training_steps_with_the_scheduled_rate(tiny_data: CollectSummary, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[float] = []
    step = torch.optim.Adam.step

    def spy(self: torch.optim.Adam, *args: object, **kwargs: object) -> object:
        seen.append(self.param_groups[0]["lr"])
        return step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", spy)
    train = PredictionTrainConfig(epochs=1, batch_size=4, max_steps=4, rotate=False, lr=1e-3,
                                  lr_schedule="cosine", bn_recalibration_batches=0)
    info = train_model([tiny_data.out_dir], "tiny-cos", prediction=PredictionConfig(width=0.0625), train=train,
                       home=tmp_path)
    assert seen == pytest.approx([learning_rate(train, s, 4) for s in range(4)])
    assert info.meta["train"]["lr_schedule"] == "cosine"
