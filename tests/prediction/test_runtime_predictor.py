"""The learned predictor in the loop: zero-shot trial, model recorded, bad models stop the trial."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from stack.core import UNKNOWN, ModelError, UnknownNameError
from stack.core.config import StackConfig
from stack.prediction.registry import SHIPPED_ID, ModelInfo, list_models, models_dir
from stack.runtime.missions import MissionWorld, TrialSpec
from stack.runtime.outcome import Outcome
from stack.runtime.predictors import make_predictor
from stack.runtime.tools.scripted_drive import drive_route
from stack.runtime.trial import run_trial
from stack.world.spec import load_world


def test_shipped_model_is_registered() -> None:
    shipped = [m for m in list_models() if m.shipped]
    assert [m.id for m in shipped] == [SHIPPED_ID]
    assert shipped[0].path.stat().st_size < 20e6 and shipped[0].meta["model"]["width"] < 1.0


def test_zero_shot_predictor_fills_only_unknown_cells() -> None:
    world = load_world("l_turn:10003")
    drive = drive_route(world.grid, world.route[:40], speed_mps=1.0, rng=np.random.default_rng(0))
    predictor = make_predictor("zero-shot", world.grid, StackConfig())
    assert predictor.name == SHIPPED_ID
    pose = drive.poses[-1]
    out = predictor.predict(drive.observed, pose)
    obs, plan = drive.observed.data, out.planning_map.data
    known = obs != UNKNOWN
    np.testing.assert_array_equal(plan[known], obs[known])
    assert np.count_nonzero(plan != UNKNOWN) > np.count_nonzero(known)  # it predicted something
    assert out.predicted_window is not None and out.predicted_window.data.shape == (150, 150)


def test_zero_shot_trial_records_the_model() -> None:
    spec = TrialSpec(world=MissionWorld(generator="straight", seed=0), v_max=2.0, prediction="zero-shot",
                     timeout_s=2.0, latency="budget")
    result = run_trial(spec)
    assert result.model == SHIPPED_ID
    assert result.outcome is not Outcome.ERROR, result.message


def test_bad_models_stop_the_trial_before_it_starts(tiny_model: ModelInfo, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PREDNAV_HOME", raising=False)  # the data dir is passed, never read from the env
    d = models_dir(tmp_path)
    d.mkdir(parents=True)
    shutil.copy(tiny_model.path, d / "site.pt")
    doc = json.loads(tiny_model.path.with_suffix(".json").read_text())
    (d / "site.json").write_text(json.dumps({**doc, "id": "site", "file": "site.pt"}))
    world = load_world("straight:0")
    assert make_predictor("site", world.grid, StackConfig(), home=tmp_path).name == "site"
    with pytest.raises(UnknownNameError, match="site"):  # without the data dir only the shipped model exists
        make_predictor("site", world.grid, StackConfig())
    (d / "site.pt").write_bytes(b"\x00" * 64)
    spec = TrialSpec(world=MissionWorld(generator="straight", seed=0), prediction="site", timeout_s=2.0)
    log = tmp_path / "trial.log"
    with pytest.raises(ModelError, match="site"):
        run_trial(spec, log_path=log, home=tmp_path)
    assert not log.exists()  # nothing ran, nothing was logged
    with pytest.raises(UnknownNameError, match="zero-shot"):
        make_predictor("no-such-model", world.grid, StackConfig(), home=tmp_path)
