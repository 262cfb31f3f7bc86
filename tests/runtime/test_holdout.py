"""Test worlds kept apart from training: the shipped missions against the shipped model."""

import json
from pathlib import Path

import pytest

from stack.runtime.batch.holdout import check_holdout, training_worlds, world_key
from stack.runtime.missions import MISSIONS_DIR, load_experiment, parse_experiment


def test_world_keys_name_generated_worlds_exactly_and_maps_by_building() -> None:
    assert world_key("l_turn:10000") == "l_turn:10000"
    assert world_key("building_31@4") == world_key("building_31@0") == "map:building_31"
    assert world_key("some/dir/lab.yaml@2") == "map:lab"


def test_shipped_model_training_worlds_are_its_manifest() -> None:
    seen = training_worlds("zero-shot")
    # 7 families x seeds 0-19 and 23-79 (20-22 are its validation worlds)
    assert len(seen) == 7 * 77 and "office:0" in seen and "office:79" in seen
    assert "office:20" not in seen and "office:10000" not in seen
    assert not any(k.startswith("zigzag45") for k in seen)  # the family held out entirely


@pytest.mark.parametrize("mission", ["table1.toml", "zero_shot_4mps.toml"])
def test_shipped_experiments_never_test_on_a_training_world(mission: str) -> None:
    spec = load_experiment(MISSIONS_DIR / mission)
    verdict = check_holdout(spec)
    assert "zero-shot" in verdict.seen
    assert verdict.held_out, verdict.line()


def test_an_experiment_on_training_seeds_is_flagged(tmp_path: Path) -> None:
    spec = parse_experiment({"worlds": ["office"], "trials": 3, "world_seed_offset": 0,
                             "cells": [{"prediction": "zero-shot", "v_max": 4.0}, {"prediction": "none"}]})
    verdict = check_holdout(spec)
    assert not verdict.held_out
    assert verdict.overlap["zero-shot"] == ("office:0", "office:1", "office:2")
    assert verdict.line().startswith("NOT held out") and "office:1" in verdict.line()


def test_a_fine_tuned_model_keeps_its_lineage_without_its_base(tmp_path: Path) -> None:
    models = tmp_path / "models"
    models.mkdir()

    def entry(model_id: str, worlds: list[str], base: dict[str, object] | None) -> None:
        doc = {"model": {}, "data": {"worlds": worlds}, "train": {"base": base}, "file": f"{model_id}.pt"}
        (models / f"{model_id}.json").write_text(json.dumps(doc))

    entry("site", ["office:20000"], {"id": "gone", "worlds": ["l_turn:3", "building_31@1"]})
    assert training_worlds("site", tmp_path) == {"office:20000", "l_turn:3", "map:building_31"}
    entry("older", ["office:20001"], {"id": "site"})  # no recorded lineage: followed through the registry
    assert training_worlds("older", tmp_path) == {"office:20001", "office:20000", "l_turn:3", "map:building_31"}
