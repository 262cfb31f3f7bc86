"""One outcome vocabulary: GET /api/vocabulary serves the Python enums, the OpenAPI schema shows the
same enum, and the console's JavaScript keeps no copy of the list."""

from __future__ import annotations

import re
import typing
from pathlib import Path

from fastapi.testclient import TestClient

from server.schemas import LatencyMode
from server.tables import ExperimentState, TrialState
from stack.runtime.missions import MissionWorld, TrialSpec
from stack.runtime.outcome import FailureReason, Outcome
from stack.runtime.predictors import BUILTIN_MODES

WEBUI_JS = Path(__file__).resolve().parents[2] / "server" / "webui" / "js"


def test_vocabulary_is_the_python_enums_with_descriptions(api: TestClient) -> None:
    r = api.get("/api/vocabulary")  # no token: a GET
    assert r.status_code == 200, r.text
    v = r.json()
    assert [t["name"] for t in v["outcomes"]] == [o.value for o in Outcome]
    assert [t["name"] for t in v["failure_reasons"]] == [r.value for r in FailureReason]
    assert [t["name"] for t in v["trial_states"]] == [s.value for s in TrialState]
    assert [t["name"] for t in v["experiment_states"]] == [s.value for s in ExperimentState]
    assert [t["name"] for t in v["prediction_modes"]] == list(BUILTIN_MODES)
    assert [t["name"] for t in v["latency_modes"]] == list(typing.get_args(LatencyMode))
    for key, terms in v.items():
        for t in terms:
            assert t["description"].strip(), f"{key}: {t['name']} has no description"
    assert "interrupted" in [t["name"] for t in v["outcomes"]]


def test_every_latency_mode_served_is_one_a_trial_accepts() -> None:
    for mode in typing.get_args(LatencyMode):
        assert TrialSpec(world=MissionWorld(generator="straight", seed=0), latency=mode).latency == mode


def test_openapi_shows_the_outcome_enum(api: TestClient) -> None:
    schema = api.get("/openapi.json").json()
    assert schema["components"]["schemas"]["Outcome"]["enum"] == [o.value for o in Outcome]
    assert "/api/vocabulary" in schema["paths"]
    update = schema["components"]["schemas"]["OutcomeUpdate"]["properties"]["outcome"]
    assert {"$ref": "#/components/schemas/Outcome"} in update["anyOf"]
    params = {p["name"]: p for p in schema["paths"]["/api/trials"]["get"]["parameters"]}
    assert {"$ref": "#/components/schemas/Outcome"} in params["outcome"]["schema"]["anyOf"]


def test_an_unknown_outcome_is_refused_with_the_valid_ones(api: TestClient) -> None:
    r = api.get("/api/trials", params={"outcome": "crashed"})
    assert r.status_code == 422
    assert all(o.value in r.text for o in Outcome)


def _quoted_outcomes(text: str) -> list[str]:
    return [m.group(2) for m in re.finditer(r"([\"'`])([a-z_]+)\1", text) if m.group(2) in set(Outcome)]


def test_no_console_script_hard_codes_the_outcome_list() -> None:
    scripts = sorted(WEBUI_JS.rglob("*.js"))
    assert len(scripts) >= 5, scripts
    for path in scripts:
        text = path.read_text()
        assert not re.search(r"[\"'`]planner_failure[\"'`]", text), f"{path.name} names planner_failure"
        for array in re.findall(r"\[[^\[\]]*\]", text):
            assert len(_quoted_outcomes(array)) < 2, f"{path.name} lists outcomes: {array}"


def test_the_check_above_would_catch_the_old_list() -> None:
    old = 'export const OUTCOMES = ["success", "collision", "timeout", "planner_failure", "aborted", "error"];'
    arrays = re.findall(r"\[[^\[\]]*\]", old)
    assert len(_quoted_outcomes(arrays[0])) == 6
