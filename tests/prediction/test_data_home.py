"""One data dir: ``--home`` / ``PREDNAV_HOME`` is resolved once at the CLI's edge and passed down
explicitly to the registry, the predictors, trials and the experiment's worker processes; nothing
deeper reads the environment."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from stack.cli import main
from stack.commands._home import dataset_path, resolve_home
from stack.core import ConfigError, UnknownNameError
from stack.prediction.registry import SHIPPED_ID, ModelInfo, list_models, models_dir, resolve
from stack.runtime.batch.experiment import run_experiment
from stack.runtime.missions import parse_experiment
from stack.runtime.predictors import available_predictors


def _install(model: ModelInfo, home: Path, new_id: str) -> None:
    """Copy ``model`` into ``home``'s registry as ``new_id`` (checkpoint + metadata)."""
    d = models_dir(home)
    d.mkdir(parents=True, exist_ok=True)
    shutil.copy(model.path, d / f"{new_id}.pt")
    doc = json.loads(model.path.with_suffix(".json").read_text())
    (d / f"{new_id}.json").write_text(json.dumps({**doc, "id": new_id, "file": f"{new_id}.pt"}))


@pytest.fixture
def homes(tiny_model: ModelInfo, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """(explicit home holding model "here", the PREDNAV_HOME of the environment holding "env-only")."""
    here, env = tmp_path / "here", tmp_path / "env"
    _install(tiny_model, here, "here")
    _install(tiny_model, env, "env-only")
    monkeypatch.setenv("PREDNAV_HOME", str(env))
    return here, env


def test_resolve_home_prefers_the_flag_then_the_environment_then_the_default(tmp_path: Path) -> None:
    assert resolve_home(tmp_path / "flag", {"PREDNAV_HOME": str(tmp_path / "env")}) == tmp_path / "flag"
    assert resolve_home(None, {"PREDNAV_HOME": str(tmp_path / "env")}) == tmp_path / "env"
    assert resolve_home(None, {"PREDNAV_HOME": "  "}) == Path("prednav-data").resolve()
    assert resolve_home(None, {}) == Path("prednav-data").resolve()


def test_bare_dataset_names_live_in_the_data_dir(tmp_path: Path) -> None:
    assert dataset_path("site", tmp_path) == tmp_path / "datasets" / "site"
    assert dataset_path("./site", tmp_path) == Path("./site")
    assert dataset_path(str(tmp_path / "x"), tmp_path) == tmp_path / "x"


def test_the_registry_reads_only_the_home_it_is_given(homes: tuple[Path, Path]) -> None:
    here, _ = homes
    ids = {m.id for m in list_models(here)}
    assert "here" in ids and SHIPPED_ID in ids and "env-only" not in ids
    assert [m.id for m in list_models(None)] == [SHIPPED_ID]  # no data dir: the shipped model only
    with pytest.raises(UnknownNameError, match="here"):
        resolve("env-only", here)
    with pytest.raises(ConfigError, match="no data dir"):
        models_dir(None)


def test_available_predictors_are_typed_and_list_the_homes_models(homes: tuple[Path, Path]) -> None:
    here, _ = homes
    entries = {e.id: e for e in available_predictors(here)}
    assert [e.id for e in available_predictors(here)][:3] == ["none", "oracle", "known-map"]
    assert entries["none"].kind == "builtin" and entries["none"].path is None
    mine = entries["here"]
    assert mine.kind == "learned" and not mine.shipped and mine.path == here / "models" / "here.pt"
    assert mine.info["width"] == 0.0625 and "U-Net" in mine.description
    assert entries[SHIPPED_ID].shipped and "env-only" not in entries


def test_cli_home_flag_beats_the_environment(homes: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    here, _ = homes
    assert main(["models", "--json", "--home", str(here)]) == 0
    ids = {m["id"] for m in json.loads(capsys.readouterr().out)}
    assert "here" in ids and "env-only" not in ids
    assert main(["models", "--json"]) == 0  # no flag: PREDNAV_HOME, read by the CLI's edge helper
    assert "env-only" in {m["id"] for m in json.loads(capsys.readouterr().out)}


def test_cli_trial_runs_a_model_of_its_home(homes: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    here, _ = homes
    rc = main(["trial", "--world", "straight:0", "--prediction", "here", "--v-max", "2", "--timeout", "1",
               "--latency", "budget", "--json", "--home", str(here)])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"] == "here" and summary["outcome"] != "error", summary
    assert main(["trial", "--world", "straight:0", "--prediction", "here", "--timeout", "1",
                 "--home", str(here.parent / "empty")]) == 2  # another data dir does not have it


def test_experiment_workers_get_the_home(homes: tuple[Path, Path], tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    here, _ = homes
    monkeypatch.delenv("PREDNAV_HOME")  # the worker processes must not need it
    spec = parse_experiment({"name": "home", "trials": 1, "worlds": ["straight"], "timeout_s": 1.0,
                             "cells": [{"prediction": "here", "v_max": 2.0, "latency": "budget"}]})
    run_experiment(spec, tmp_path / "out", workers=2, keep_logs=False, home=here)
    with (tmp_path / "out" / "trials.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert row["model"] == "here" and row["outcome"] != "error", row
