"""PredictionConfig.rate_hz: the network runs at most at this rate; a map in between is merged with
the latest predicted window (stack/runtime/loop.py, AutonomyLoop._predict)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stack.core import ConfigError, OccupancyGrid, Pose2D
from stack.core.config import PredictionConfig, StackConfig
from stack.core.interfaces import Prediction
from stack.prediction.postprocess import merge
from stack.runtime.loop import MapUpdate
from stack.runtime.predictors import make_predictor
from stack.runtime.simulated import simulated_loop
from stack.world.spec import load_world


class _Counting:
    """The oracle, recording each map it predicted on and the window it gave."""

    def __init__(self, inner: object) -> None:
        self.inner, self.calls = inner, []  # type: ignore[var-annotated]
        self.name = "oracle"

    def predict(self, observed: OccupancyGrid, pose: Pose2D) -> Prediction:
        out = self.inner.predict(observed, pose)  # type: ignore[attr-defined]
        self.calls.append((observed, out.predicted_window))
        return out


def _drive(rate_hz: float) -> tuple[_Counting, list[MapUpdate]]:
    """Two seconds of a trial (maps at 15 Hz) with the oracle predicting at most at ``rate_hz``."""
    cfg = StackConfig()
    cfg = replace(cfg, prediction=replace(cfg.prediction, rate_hz=rate_hz),
                  loop=replace(cfg.loop, latency="budget"))
    world = load_world("straight:1")
    predictor = _Counting(make_predictor("oracle", world.grid, cfg))
    loop = simulated_loop(world, v_max=2.0, predictor=predictor, config=cfg, seed=0, timeout_s=2.0)
    updates: list[MapUpdate] = []
    record = loop.recorder.map

    def keep(t: float, update: MapUpdate) -> None:
        updates.append(update)
        record(t, update)

    loop.recorder.map = keep  # type: ignore[method-assign]
    loop.run()
    return predictor, updates


def test_the_network_runs_at_its_rate_and_the_maps_between_take_its_latest_window() -> None:
    predictor, updates = _drive(3.0)
    assert len(updates) >= 28  # 15 Hz maps over 2 s
    predicted = {id(observed) for observed, _ in predictor.calls}
    stamps = [u.stamp_s for u in updates if id(u.observed) in predicted]
    assert len(stamps) == pytest.approx(len(updates) / 5, abs=1)
    # every fifth map (stamps on the 200 Hz physics steps: 0.33-0.335 s apart)
    assert np.all(np.abs(np.diff(stamps) - 1 / 3) < 0.01)
    window = None
    merged = 0
    for update in updates:
        if id(update.observed) in predicted:
            window = next(w for o, w in predictor.calls if o is update.observed)
            continue
        assert window is not None  # the first map is always predicted on
        expected = merge(update.observed, window)
        np.testing.assert_array_equal(update.planning.data, expected.data)
        # the newest observation wins over the older prediction
        known = update.observed.data != -1
        np.testing.assert_array_equal(update.planning.data[known], update.observed.data[known])
        merged += 1
    assert merged >= 4 * len(stamps) - 4


def test_a_rate_at_the_maps_rate_predicts_on_every_map() -> None:
    predictor, updates = _drive(15.0)
    predicted = {id(observed) for observed, _ in predictor.calls}
    assert updates and all(id(u.observed) in predicted for u in updates)


def test_a_nonpositive_rate_is_refused() -> None:
    with pytest.raises(ConfigError, match="rate_hz"):
        PredictionConfig(rate_hz=0.0)
