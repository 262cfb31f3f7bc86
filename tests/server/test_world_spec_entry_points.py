"""One world-spec grammar: the stack's parser, ``prednav trial --world``, a mission file's
``world = "..."``, ``POST /api/trials`` and ``GET /api/worlds/{spec}`` accept the same specs as the
same world and refuse the same specs with the same error (type and message). The server alone
refuses map paths (names only), with its own message."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient
from server_helpers import AUTH

from stack.cli import _build_parser
from stack.commands.trial import _spec
from stack.core import ConfigError, PrednavError, UnknownNameError
from stack.runtime.missions import parse_mission
from stack.world.spec import WorldSpec, parse_spec

GOOD = [
    ("straight:1", WorldSpec("generator", "straight", 1)),
    ("generator:l_turn:2", WorldSpec("generator", "l_turn", 2)),
    ("small_house", WorldSpec("map", "small_house", 0)),
    ("small_house@3", WorldSpec("map", "small_house", 3)),
]
BAD = [
    ("l_turn", ConfigError, "generator 'l_turn' needs a seed; expected NAME:SEED"),
    ("atlantis", UnknownNameError, "unknown world 'atlantis'; valid:"),
    ("atlantis@3", UnknownNameError, "unknown shipped map 'atlantis'; valid: building_31"),
    ("nowhere:3", UnknownNameError, "unknown world generator 'nowhere'; valid: clutter, l_turn"),
    ("straight:x", ConfigError, "seed 'x' is not an integer"),
    ("straight:-1", ConfigError, "seed must be >= 0, got -1"),
    ("straight:99999999999", ConfigError, "seed must be <= 2147483647"),
    ("straight:1@2", ConfigError, "seed '1@2' is not an integer"),
    ("small_house@x", ConfigError, "seed 'x' is not an integer"),
    ("a:b:c", ConfigError, "expected NAME:SEED"),
]


def via_cli(text: str) -> WorldSpec:
    return _spec(_build_parser().parse_args(["trial", "--world", text])).world.world_spec


def via_mission(text: str) -> WorldSpec:
    return parse_mission({"world": text}).world.world_spec


STACK_ENTRY_POINTS: dict[str, Callable[[str], WorldSpec]] = {
    "parse_spec": parse_spec, "prednav trial --world": via_cli, "mission file": via_mission}


def server_trial(api: TestClient, text: str) -> tuple[int, Any]:
    r = api.post("/api/trials", json={"world": text, "timeout_s": 3.0}, headers=AUTH)
    return r.status_code, r.json()


def server_world(api: TestClient, text: str) -> tuple[int, Any]:
    r = api.get(f"/api/worlds/{text}")
    return r.status_code, r.json()


@pytest.mark.parametrize(("text", "expected"), GOOD, ids=[g[0] for g in GOOD])
def test_every_entry_point_accepts_a_good_spec_as_the_same_world(api: TestClient, text: str,
                                                                 expected: WorldSpec) -> None:
    for where, parse in STACK_ENTRY_POINTS.items():
        assert parse(text) == expected, where
    code, body = server_trial(api, text)
    assert code == 201, body
    assert body["world"] == expected.label and body["config"]["world"]["seed"] == expected.seed
    assert (body["config"]["world"]["generator"] or body["config"]["world"]["map"]) == expected.name
    code, body = server_world(api, text)
    assert code == 200, body
    assert (body["spec"], body["kind"]) == (expected.label, expected.kind)


@pytest.mark.parametrize(("text", "error", "message"), BAD, ids=[b[0] for b in BAD])
def test_every_entry_point_refuses_a_bad_spec_with_the_same_error(api: TestClient, text: str,
                                                                  error: type[Exception], message: str) -> None:
    with pytest.raises(error) as reference:
        parse_spec(text)
    wording = str(reference.value)
    assert message in wording
    for where, parse in STACK_ENTRY_POINTS.items():
        with pytest.raises(PrednavError) as info:
            parse(text)
        assert (type(info.value), str(info.value)) == (error, wording), where
    for where, call in (("POST /api/trials", server_trial), ("GET /api/worlds", server_world)):
        code, body = call(api, text)
        assert (code, body["detail"]) == (422, wording), where
        if error is UnknownNameError:
            assert body["valid"] == reference.value.valid, where  # type: ignore[attr-defined]
    assert api.get("/api/trials").json()["total"] == 0


def test_map_paths_parse_in_the_stack_and_are_refused_by_the_server(api: TestClient) -> None:
    for parse in STACK_ENTRY_POINTS.values():
        assert parse("lab.yaml@1") == WorldSpec("map", "lab.yaml", 1)
    with pytest.raises(ConfigError) as info:
        parse_spec("lab.yaml@1", paths=False)
    assert "map paths are not accepted here" in str(info.value)
    for call in (server_trial, server_world):
        assert call(api, "lab.yaml@1") == (422, {"detail": str(info.value)})


def test_cli_map_option_takes_a_map_in_the_same_grammar() -> None:
    def cli_map(*argv: str) -> WorldSpec:
        return _spec(_build_parser().parse_args(["trial", "--map", *argv])).world.world_spec

    assert cli_map("small_house", "--seed", "5") == WorldSpec("map", "small_house", 5)
    assert cli_map("small_house@2") == WorldSpec("map", "small_house", 2)
    with pytest.raises(UnknownNameError, match="unknown world 'atlantis'"):
        cli_map("atlantis")
    with pytest.raises(ConfigError, match="is a generator world; give it as --world straight:1"):
        cli_map("straight:1")


def test_experiment_world_lists_share_the_names_and_errors(api: TestClient) -> None:
    from stack.runtime.missions import parse_experiment

    cells = {"matrix": {"prediction": ["none"], "v_max": [2.0]}}
    spec = parse_experiment({"worlds": ["straight", "small_house"], "trials": 2, "world_seed_offset": 7, **cells})
    assert [t.world.world_spec for _, _, t in spec.trial_specs()] == [
        WorldSpec("generator", "straight", 7), WorldSpec("map", "small_house", 8)]
    for entry, match in (("atlantis", "unknown world 'atlantis'"), ("straight:3", "without a seed")):
        with pytest.raises(PrednavError) as info:
            parse_experiment({"worlds": [entry], **cells})
        assert match in str(info.value)
        r = api.post("/api/experiments", json={"worlds": [entry], **cells}, headers=AUTH)
        assert (r.status_code, r.json()["detail"]) == (422, str(info.value))
