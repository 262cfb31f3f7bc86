"""Shared fixtures: one tiny collected dataset and one tiny trained model per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from stack.core.config import PredictionConfig, PredictionTrainConfig
from stack.prediction.registry import ModelInfo
from stack.runtime.tools.collect import CollectSummary, collect

TINY_WORLD = "straight:0"


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory: pytest.TempPathFactory) -> CollectSummary:
    return collect([TINY_WORLD], tmp_path_factory.mktemp("data"), speed_mps=2.0, seed=1)


@pytest.fixture(scope="session")
def tiny_home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("home")


@pytest.fixture(scope="session")
def tiny_model(tiny_data: CollectSummary, tiny_home: Path) -> ModelInfo:
    from stack.prediction.training import train_model

    train = PredictionTrainConfig(epochs=4, batch_size=8, max_steps=0, rotate=False, seed=3, lr=2e-3)
    return train_model([tiny_data.out_dir], "tiny", prediction=PredictionConfig(width=0.0625), train=train,
                       home=tiny_home)
