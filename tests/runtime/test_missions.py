"""Mission and experiment files: parsing, strictness, paired trial design."""

from pathlib import Path

import pytest

from stack.core import ConfigError, UnknownNameError
from stack.runtime.missions import (
    MissionWorld,
    cell_label,
    load_experiment,
    load_mission,
    parse_experiment,
    parse_mission,
)

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def test_parse_generator_mission() -> None:
    spec = parse_mission({"name": "m", "world": {"generator": "l_turn", "seed": 3}, "v_max": 4.0,
                          "prediction": "oracle", "timeout_s": 30})
    assert spec.world.spec == "l_turn:3" and spec.v_max == 4.0 and spec.prediction == "oracle"
    assert spec.timeout_s == 30.0 and spec.name == "m"


def test_map_mission_with_start_goal() -> None:
    spec = parse_mission({"world": {"map": "building_31", "start": [1, 2, 0.5], "goal": [3, 4]}})
    assert spec.world.start == (1.0, 2.0, 0.5) and spec.world.goal == (3.0, 4.0)
    assert spec.world.spec == "building_31@0"


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"world": {"generator": "l_turn"}, "vmax": 3}, "unknown key.*vmax"),
        ({"world": {"generator": "l_turn", "sed": 1}}, r"world\.sed"),
        ({"world": {"generator": "l_turn"}, "v_max": -1}, "v_max must be in"),
        ({"world": {"generator": "l_turn"}, "v_max": "fast"}, "v_max must be a number"),
        ({"world": {}}, "exactly one of 'generator' or 'map'"),
        ({"world": {"map": "x.yaml", "start": [1, 2]}}, r"start must be \[x, y, yaw\]"),
        ({"world": {"map": "x.yaml", "start": [1, 2, 0]}}, "both 'start' and 'goal'"),
        ({"world": {"generator": "l_turn"}, "latency": "fast"}, "latency must be"),
    ],
)
def test_bad_missions_name_the_field(data: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_mission(data)


def test_mission_world_as_a_spec_string_is_the_same_world_as_the_table(tmp_path: Path) -> None:
    for text, table in (("l_turn:3", {"generator": "l_turn", "seed": 3}),
                        ("building_31@4", {"map": "building_31", "seed": 4}),
                        ("building_31", {"map": "building_31"})):
        assert parse_mission({"world": text}).world == parse_mission({"world": table}).world
    (tmp_path / "lab.yaml").write_text("image: lab.png\n")
    by_text = parse_mission({"world": "lab.yaml@2"}, base=tmp_path).world
    by_table = parse_mission({"world": {"map": "lab.yaml", "seed": 2}}, base=tmp_path).world
    assert by_text == by_table and by_text.map == str((tmp_path / "lab.yaml").resolve())
    assert by_text.label == "lab@2"


@pytest.mark.parametrize(
    ("world", "error", "message"),
    [
        ({"generator": "mazee"}, UnknownNameError, "unknown world generator 'mazee'; valid: clutter"),
        ({"map": "atlantis"}, UnknownNameError, "unknown shipped map 'atlantis'"),
        ({"generator": "l_turn", "seed": -1}, ConfigError, "world: seed must be >= 0, got -1"),
        ("l_turn", ConfigError, "world spec 'l_turn': generator 'l_turn' needs a seed"),
        ("mazee:1", UnknownNameError, "unknown world generator 'mazee'"),
    ],
)
def test_bad_mission_worlds_fail_when_parsed(world: object, error: type[Exception], message: str) -> None:
    with pytest.raises(error, match=message):
        parse_mission({"world": world})


def test_experiment_worlds_are_checked_when_parsed() -> None:
    cells = [{"prediction": "none"}]
    with pytest.raises(UnknownNameError, match="unknown world 'atlantis'"):
        parse_experiment({"worlds": ["l_turn", "atlantis"], "cells": cells})
    with pytest.raises(ConfigError, match=r"worlds\[0\]: world 'l_turn:3': .* without a seed"):
        parse_experiment({"worlds": ["l_turn:3"], "cells": cells})
    with pytest.raises(ConfigError, match="seed must be <= 2147483647"):
        parse_experiment({"worlds": ["l_turn"], "cells": cells, "world_seed_offset": 2**31 - 1, "trials": 2})


def test_experiment_matrix_and_cells_pair_worlds() -> None:
    spec = parse_experiment({
        "name": "e", "trials": 3, "worlds": ["l_turn", "s_bend"], "world_seed_offset": 100,
        "cells": [{"prediction": "none", "v_max": 3.0, "label": "a"}],
        "matrix": {"prediction": ["none", "oracle"], "v_max": [4.0]},
    })
    assert len(spec.cells) == 3
    trials = spec.trial_specs()
    assert len(trials) == 9
    # Every cell runs the same world and seed at trial i: cells are paired.
    for i in range(3):
        specs = [t for c, j, t in trials if j == i]
        assert len({s.world for s in specs}) == 1 and len({s.seed for s in specs}) == 1
    assert trials[0][2].world == MissionWorld(generator="l_turn", seed=100)
    assert trials[1][2].world == MissionWorld(generator="s_bend", seed=101)


def test_experiment_rejects_unknown_keys_and_empty() -> None:
    with pytest.raises(ConfigError, match="unknown key.*trails"):
        parse_experiment({"trails": 3, "worlds": ["l_turn"], "cells": [{}]})
    with pytest.raises(ConfigError, match="at least one cell"):
        parse_experiment({"worlds": ["l_turn"]})
    with pytest.raises(ConfigError, match=r"cells\[0\]\.speed"):
        parse_experiment({"worlds": ["l_turn"], "cells": [{"speed": 3}]})


@pytest.mark.parametrize("path", sorted(MISSIONS.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_file_parses(path: Path) -> None:
    text = path.read_text()
    if "[[cells]]" in text or "[matrix]" in text:
        spec = load_experiment(path)
        assert spec.cells and (spec.worlds or spec.pairs)
    else:
        spec = load_mission(path)
        assert spec.v_max > 0


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_mission(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("v_max = = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_mission(bad)


def test_cell_config_overrides_reach_the_trial_config_and_bad_ones_name_the_field() -> None:
    from stack.runtime.trial import trial_config

    data = {"worlds": ["l_turn"], "trials": 2, "cells": [
        {"prediction": "none", "v_max": 3.0},
        {"prediction": "none", "v_max": 3.0, "config": {"depth_filter": {"enabled": False},
                                                        "recovery": {"distance_m": 0.5}}}]}
    spec = parse_experiment(data)
    (_, _, plain), (_, _, ablated) = spec.trial_specs()[0], spec.trial_specs()[2]
    assert trial_config(plain).depth_filter.enabled and not trial_config(ablated).depth_filter.enabled
    assert trial_config(ablated).recovery.distance_m == 0.5
    assert cell_label(spec.cells[1]) == "none @ 3 m/s (depth_filter.enabled=False, recovery.distance_m=0.5)"
    bad = {"worlds": ["l_turn"], "cells": [{"prediction": "none", "config": {"depth_filter": {"enabld": False}}}]}
    with pytest.raises(ConfigError, match=r"cells\[0\].*config\.depth_filter\.enabld"):
        parse_experiment(bad)
    with pytest.raises(ConfigError, match=r"median_factor"):
        parse_experiment({"worlds": ["l_turn"], "cells": [
            {"prediction": "none", "config": {"depth_filter": {"median_factor": -1.0}}}]})


def test_comparisons_name_cells_by_label_and_unknown_labels_are_refused() -> None:
    base = {"worlds": ["l_turn"], "trials": 2, "cells": [
        {"prediction": "none", "v_max": 4.0, "latency": "budget"},
        {"prediction": "known-map", "v_max": 4.0, "latency": "budget", "label": "known"}]}
    spec = parse_experiment({**base, "comparisons": [{"a": "none @ 4 m/s", "b": "known"}]})
    assert [(c.a, c.b) for c in spec.comparisons] == [("none @ 4 m/s", "known")]
    with pytest.raises(ConfigError, match=r"comparisons\[0\]: no cell is labelled 'none @ 3 m/s'.*'known'"):
        parse_experiment({**base, "comparisons": [{"a": "none @ 3 m/s", "b": "known"}]})
    with pytest.raises(ConfigError, match=r"comparisons\[0\]: a and b are the same cell"):
        parse_experiment({**base, "comparisons": [{"a": "known", "b": "known"}]})
    with pytest.raises(ConfigError, match=r"unknown key.*comparisons\[0\]\.c\b"):
        parse_experiment({**base, "comparisons": [{"a": "known", "b": "none @ 4 m/s", "c": "x"}]})


def test_experiment_config_reaches_every_cell_under_the_cells_own_and_keeps_labels() -> None:
    from stack.runtime.trial import trial_config

    spec = parse_experiment({"worlds": ["l_turn"], "trials": 1,
                             "config": {"recovery": {"distance_m": 0.7, "after_s": 0.9}},
                             "cells": [{"prediction": "none"},
                                       {"prediction": "none", "v_max": 4.0,
                                        "config": {"recovery": {"distance_m": 0.5}}}]})
    (_, _, first), (_, _, second) = spec.trial_specs()
    assert trial_config(first).recovery.distance_m == 0.7 and trial_config(first).recovery.after_s == 0.9
    assert trial_config(second).recovery.distance_m == 0.5 and trial_config(second).recovery.after_s == 0.9
    assert cell_label(spec.cells[0]) == "none @ 3 m/s"  # the experiment's overrides are not in the label
    with pytest.raises(ConfigError, match=r"config\.recovery\.distanse_m"):
        parse_experiment({"worlds": ["l_turn"], "config": {"recovery": {"distanse_m": 1.0}},
                          "cells": [{"prediction": "none"}]})


def test_set_assignments_parse_as_toml_values_into_nested_overrides() -> None:
    from stack.core.config import StackConfig, parse_assignments, with_overrides

    got = parse_assignments(["transcription.hold_on_failure=true", "recovery.distance_m=0.5",
                             "rrt.max_iterations = 400", "prediction.mode=zero-shot"])
    assert got == {"transcription": {"hold_on_failure": True}, "recovery": {"distance_m": 0.5},
                   "rrt": {"max_iterations": 400}, "prediction": {"mode": "zero-shot"}}
    cfg = with_overrides(StackConfig(), {k: v for k, v in got.items() if k != "prediction"})
    assert cfg.transcription.hold_on_failure is True and cfg.recovery.distance_m == 0.5
    for bad, message in (("recovery.distance_m", "expected SECTION.FIELD=VALUE"),
                         ("=3", "expected SECTION.FIELD=VALUE"),
                         ("recovery..distance_m=1", "dot-separated"),
                         ("recovery=1", None)):
        if message is None:  # a section set to a value: refused when checked against StackConfig
            with pytest.raises(ConfigError, match=r"recovery"):
                with_overrides(StackConfig(), parse_assignments([bad]))
        else:
            with pytest.raises(ConfigError, match=message):
                parse_assignments([bad])
    with pytest.raises(ConfigError, match="set twice"):
        parse_assignments(["recovery.distance_m=1", "recovery.distance_m=2"])
    with pytest.raises(ConfigError, match="also used as a section"):
        parse_assignments(["a.b=1", "a.b.c=2"])
