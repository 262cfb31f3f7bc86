"""Every bad input gets a 4xx with a clear message and changes nothing (ASGI client, no worker);
the good ones queue, list, filter and record as the API says."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient
from server_helpers import AUTH, wall_and_off_map_points

GOOD_TRIAL = {"world": "straight:1", "timeout_s": 3.0}


def counts(api: TestClient) -> tuple[int, int]:
    trials = api.get("/api/trials").json()["total"]
    exps = len(api.get("/api/experiments").json())
    return trials, exps


def assert_refused(api: TestClient, method: str, url: str, code: int, match: str, **kw: Any) -> None:
    before = counts(api)
    r = api.request(method, url, **kw)
    assert r.status_code == code, r.text
    detail = r.json()["detail"]
    text = detail if isinstance(detail, str) else " ".join(f"{e['loc']} {e['msg']}" for e in detail)
    assert match.lower() in text.lower(), text
    assert counts(api) == before


MUTATING = [("POST", "/api/trials", GOOD_TRIAL), ("POST", "/api/estop", None), ("POST", "/api/estop/clear", None),
            ("PUT", "/api/v_max", {"v_max": 2.0}), ("PUT", "/api/goal", {"goal": [0, 0]}),
            ("POST", "/api/experiments", {"file": "tiny"}), ("POST", "/api/trials/1/abort", None),
            ("PUT", "/api/trials/1/outcome", {"outcome": "success"}), ("POST", "/api/experiments/1/abort", None)]


@pytest.mark.parametrize(("method", "url", "body"), MUTATING)
def test_mutating_calls_need_the_right_token(api: TestClient, method: str, url: str, body: Any) -> None:
    assert_refused(api, method, url, 401, "missing bearer token", json=body)
    assert_refused(api, method, url, 401, "wrong bearer token", json=body, headers={"Authorization": "Bearer nope"})
    assert_refused(api, method, url, 401, "missing bearer token", json=body, headers={"Authorization": "Basic x"})
    assert api.get("/api/status").json()["estop"] is False


@pytest.mark.parametrize(("body", "match"), [
    ({"world": "straight:1", "v_max": "fast"}, "v_max"),
    ({"world": 3}, "world"),
    ({"world": "straight:1", "seed": -1}, "seed"),
    ({"world": "straight:1", "seed": 1.5}, "seed"),
    ({"world": "straight:1", "start": [1, 2]}, "start"),
    ({"world": "straight:1", "realtime": "maybe"}, "realtime"),
    ({"world": "straight:1", "vmax": 3}, "extra"),
    ({"world": "straight:1", "mission": "short"}, "exactly one of"),
    ({}, "exactly one of"),
    ({"world": "straight:1", "v_max": 0}, "greater than 0"),
    ({"world": "straight:1", "v_max": -1}, "greater than 0"),
    ({"world": "straight:1", "v_max": 10}, "v_max must be in (0, 6]"),
    ({"world": "straight:1", "v_max": 50}, "v_max must be in (0, 20]"),
    ({"world": "straight:1", "timeout_s": 1e9}, "timeout_s"),
    ({"world": "straight:1", "prediction": "crystal-ball"}, "unknown prediction mode 'crystal-ball'; valid:"),
    ({"mission": "nope"}, "unknown mission 'nope'; valid: short, tiny"),
    ({"mission": "../../etc/passwd"}, "string should match pattern"),
    ({"mission": "tiny"}, "is an experiment file"),
    ({"world": "nowhere:3"}, "unknown world generator 'nowhere'"),
    ({"world": "atlantis"}, "unknown world 'atlantis'"),
    ({"world": "maps/lab.yaml"}, "string should match pattern"),
    ({"world": "straight:1", "start": [0, 0, 0], "goal": [1, 1]}, "apply to map worlds"),
    ({"mission": "short", "goal": [1, 1]}, "go with 'world'"),
])
def test_bad_trial_requests_are_refused(api: TestClient, body: dict[str, Any], match: str) -> None:
    code = 422
    assert_refused(api, "POST", "/api/trials", code, match, json=body, headers=AUTH)


def test_explicit_goal_outside_the_map_or_in_a_wall_is_refused(api: TestClient) -> None:
    from stack.runtime.missions import load_mission

    spec = load_mission(api.app.state.settings.missions_dir / "short.toml")
    assert spec.world.generator == "straight"
    wall, off = wall_and_off_map_points("small_house@0")
    start = [6.375, -0.725, -3.09]  # the shipped small_house_explicit mission's start
    base = {"world": "small_house", "start": start, "timeout_s": 3.0}
    assert_refused(api, "POST", "/api/trials", 422, "off the map", json={**base, "goal": list(off)}, headers=AUTH)
    assert_refused(api, "POST", "/api/trials", 422, "inside a wall", json={**base, "goal": list(wall)}, headers=AUTH)
    r = api.post("/api/trials", json={**base, "goal": [-7.675, 1.325]}, headers=AUTH)
    assert r.status_code == 201, r.text


def test_vesc_vehicle_is_not_configured(api: TestClient) -> None:
    assert_refused(api, "POST", "/api/trials", 422, "no VESC configured", json={**GOOD_TRIAL, "vehicle": "vesc"},
                   headers=AUTH)


def test_oversized_and_malformed_bodies(api: TestClient) -> None:
    big = b'{"world": "straight:1", "name": "' + b"x" * 70_000 + b'"}'
    assert_refused(api, "POST", "/api/trials", 413, "larger than 65536 bytes", content=big,
                   headers={**AUTH, "Content-Type": "application/json"})
    assert_refused(api, "POST", "/api/trials", 422, "json", content=b"{not json",
                   headers={**AUTH, "Content-Type": "application/json"})


def test_live_controls_validate_before_needing_a_trial(api: TestClient) -> None:
    assert_refused(api, "PUT", "/api/v_max", 422, "v_max must be in (0, 6]", json={"v_max": 7}, headers=AUTH)
    assert_refused(api, "PUT", "/api/v_max", 422, "greater than 0", json={"v_max": 0}, headers=AUTH)
    assert_refused(api, "PUT", "/api/v_max", 422, "v_max", json={"v_max": "x"}, headers=AUTH)
    assert_refused(api, "PUT", "/api/v_max", 409, "no trial is running", json={"v_max": 2}, headers=AUTH)
    assert_refused(api, "PUT", "/api/goal", 422, "goal", json={"goal": [1]}, headers=AUTH)
    assert_refused(api, "PUT", "/api/goal", 409, "no trial is running", json={"goal": [1, 2]}, headers=AUTH)


@pytest.mark.parametrize(("body", "match"), [
    ({"file": "nope"}, "unknown mission 'nope'"),
    ({"file": "short"}, "is a mission file"),
    ({"file": "tiny", "worlds": ["straight"]}, "not both"),
    ({"worlds": ["straight"]}, "needs 'worlds' and 'matrix'"),
    ({"worlds": ["../x"], "matrix": {"prediction": ["none"], "v_max": [2]}}, "string should match pattern"),
    ({"worlds": ["atlantis"], "matrix": {"prediction": ["none"], "v_max": [2]}}, "unknown world 'atlantis'"),
    ({"worlds": ["straight"], "matrix": {"prediction": ["fine-tuned"], "v_max": [2]}}, "unknown prediction mode"),
    ({"worlds": ["straight"], "matrix": {"prediction": ["none"], "v_max": [9]}}, "v_max must be in (0, 6]"),
    ({"worlds": ["straight"], "trials": 1000, "matrix": {"prediction": ["none"], "v_max": [1, 2, 3, 4, 5, 6]}},
     "at most 5000"),
    ({"worlds": ["straight"], "cells": [{"prediction": "none", "speed": 3}]}, "extra"),
])
def test_bad_experiments_are_refused(api: TestClient, body: dict[str, Any], match: str) -> None:
    assert_refused(api, "POST", "/api/experiments", 422, match, json=body, headers=AUTH)


def test_unknown_ids_are_404(api: TestClient) -> None:
    for url in ("/api/trials/99", "/api/trials/99/log", "/api/experiments/99", "/api/experiments/99/summary.csv"):
        r = api.get(url)
        assert r.status_code == 404 and "99" in r.json()["detail"]
    assert api.get("/api/trials/0").status_code == 422


def test_queue_list_filter_abort_and_record_outcome(api: TestClient) -> None:
    ids = []
    for v in (2.0, 3.0, 3.0):
        r = api.post("/api/trials", json={**GOOD_TRIAL, "v_max": v, "prediction": "oracle" if v == 2.0 else "none"},
                     headers=AUTH)
        assert r.status_code == 201 and r.json()["state"] == "queued" and r.json()["realtime"] is True
        ids.append(r.json()["id"])
    m = api.post("/api/trials", json={"mission": "short", "realtime": False}, headers=AUTH).json()
    assert m["mission"] == "short" and m["world"] == "straight:1" and m["v_max"] == 2.0 and m["realtime"] is False
    page = api.get("/api/trials", params={"limit": 2, "offset": 1}).json()
    assert page["total"] == 4 and [t["id"] for t in page["items"]] == [ids[2], ids[1]]
    assert {t["id"] for t in api.get("/api/trials", params={"v_max": 3.0}).json()["items"]} == {ids[1], ids[2]}
    assert [t["id"] for t in api.get("/api/trials", params={"prediction": "oracle"}).json()["items"]] == [ids[0]]
    assert api.get("/api/trials", params={"world": "straight:1", "state": "queued"}).json()["total"] == 4
    assert api.get("/api/trials", params={"created_after": "2999-01-01T00:00:00Z"}).json()["total"] == 0
    assert api.get("/api/trials", params={"created_before": "2999-01-01T00:00:00Z"}).json()["total"] == 4

    # an outcome is recorded only once a trial has ended
    assert_refused(api, "PUT", f"/api/trials/{ids[0]}/outcome", 409, "record its outcome when it ends",
                   json={"outcome": "success"}, headers=AUTH)
    r = api.post(f"/api/trials/{ids[0]}/abort", headers=AUTH)
    assert r.status_code == 200 and r.json()["trial"]["outcome"] == "aborted"
    assert api.post(f"/api/trials/{ids[0]}/abort", headers=AUTH).status_code == 409
    assert_refused(api, "PUT", f"/api/trials/{ids[0]}/outcome", 422, "outcome", json={"outcome": "great"},
                   headers=AUTH)
    r = api.put(f"/api/trials/{ids[0]}/outcome", json={"outcome": "success", "notes": "judged by eye"}, headers=AUTH)
    t = r.json()
    assert t["outcome"] == "success" and t["automatic_outcome"] == "aborted" and t["notes"] == "judged by eye"
    assert t["outcome_recorded_at"] is not None
    assert [x["id"] for x in api.get("/api/trials", params={"outcome": "success"}).json()["items"]] == [ids[0]]
    t = api.put(f"/api/trials/{ids[0]}/outcome", json={"outcome": None}, headers=AUTH).json()
    assert t["outcome"] == "aborted" and t["notes"] == "judged by eye"


def test_experiment_from_file_and_matrix_body(api: TestClient) -> None:
    r = api.post("/api/experiments", json={"file": "tiny.toml"}, headers=AUTH)
    assert r.status_code == 201, r.text
    e = r.json()
    assert e["n_trials"] == 2 and e["progress"]["queued"] == 2 and e["source"] == "tiny"
    assert [c["label"] for c in e["cells"]] == ["none @ 2 m/s", "none @ 3 m/s"] and e["cells"][0]["n"] == 0
    body = {"name": "sweep", "worlds": ["straight", "l_turn"], "trials": 3,
            "matrix": {"prediction": ["none", "oracle"], "v_max": [2.0]}}
    e2 = api.post("/api/experiments", json=body, headers=AUTH).json()
    assert e2["n_trials"] == 6 and e2["name"] == "sweep" and len(e2["cells"]) == 2
    trials = api.get("/api/trials", params={"experiment_id": e2["id"], "limit": 10}).json()["items"]
    assert sorted(t["world"] for t in trials) == sorted(["straight:10000", "l_turn:10001", "straight:10002"] * 2)
    assert all(t["realtime"] is False for t in trials)
    csv = api.get(f"/api/experiments/{e2['id']}/summary.csv")
    assert csv.headers["content-type"].startswith("text/csv")
    assert csv.text.splitlines()[0] == ("label,prediction,v_max,successes,n,rate,ci_low,ci_high,mean_time_to_goal_s,"
                                        "not_run")
    r = api.post(f"/api/experiments/{e2['id']}/abort", headers=AUTH).json()
    assert r["state"] == "aborted" and r["progress"]["done"] == 6 and r["progress"]["not_run"] == 6
    # aborted trials are no failures of the mode: out of n and the rate, counted apart
    assert (r["cells"][0]["n"], r["cells"][0]["outcomes"], r["cells"][0]["not_run"]) == (0, {}, 3)


def test_read_endpoints(api: TestClient) -> None:
    h = api.get("/api/health").json()
    assert h["status"] == "ok" and h["database"] == "ok" and h["worker"]["alive"] is False
    s = api.get("/api/status").json()
    assert s["state"] == "idle" and s["estop"] is False and s["trial_id"] is None
    missions = {m["name"]: m for m in api.get("/api/missions").json()}
    assert missions["short"]["kind"] == "mission" and missions["short"]["world"] == "straight:1"
    assert missions["tiny"]["kind"] == "experiment" and missions["tiny"]["cells"] == 2
    models = api.get("/api/models").json()
    assert [m["id"] for m in models][:3] == ["none", "oracle", "known-map"]
    assert all(m["kind"] == "builtin" for m in models[:3])
    assert "/api/trials/{trial_id}/outcome" in api.get("/openapi.json").json()["paths"]
    assert "/docs" in api.get("/").text


def test_estop_latches_without_a_trial(api: TestClient) -> None:
    r = api.post("/api/estop", headers=AUTH).json()
    assert r["engaged"] is True and r["trial_id"] is None and r["acknowledged"] is False
    assert api.get("/api/status").json()["estop"] is True
    assert api.post("/api/estop/clear", headers=AUTH).json()["engaged"] is False
    assert api.get("/api/status").json()["estop"] is False


def test_cors_is_closed_by_default(api: TestClient) -> None:
    r = api.options("/api/trials", headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"})
    assert "access-control-allow-origin" not in r.headers
    r = api.get("/api/status", headers={"Origin": "http://evil.example"})
    assert "access-control-allow-origin" not in r.headers


def test_trial_config_overrides_are_checked_and_kept(api: TestClient) -> None:
    """POST /api/trials ``config``: StackConfig overrides, flat, validated as --set and mission files are."""
    r = api.post("/api/trials", json={**GOOD_TRIAL, "config": {"recovery.distance_m": 0.5,
                                                               "transcription.hold_on_failure": True}}, headers=AUTH)
    assert r.status_code == 201, r.text
    assert r.json()["overrides"] == {"recovery.distance_m": 0.5, "transcription.hold_on_failure": True}
    for config, match in (({"recovery.distanse_m": 0.5}, "config.recovery.distanse_m"),
                          ({"recovery.distance_m": "far"}, "config.recovery.distance_m must be a number"),
                          ({"recovery": 0.5}, "string should match pattern"),
                          ({"Recovery.distance_m": 0.5}, "string should match pattern")):
        assert_refused(api, "POST", "/api/trials", 422, match, json={**GOOD_TRIAL, "config": config}, headers=AUTH)
    assert_refused(api, "POST", "/api/trials", 422, "overrides are for simulated trials",
                   json={"vehicle": "vesc", "goal": [1, 1], "config": {"recovery.distance_m": 0.5}}, headers=AUTH)
    before = counts(api)  # a non-finite number: a 422 that names the field, with a JSON body
    r = api.post("/api/trials", content='{"world": "straight:1", "config": {"recovery.distance_m": NaN}}',
                 headers={**AUTH, "Content-Type": "application/json"})
    assert r.status_code == 422 and "config" in r.text and counts(api) == before


def test_experiment_comparisons_from_a_body_are_checked_and_reported(api: TestClient) -> None:
    body = {"worlds": ["straight"], "trials": 1, "timeout_s": 3.0,
            "cells": [{"prediction": "none", "v_max": 2.0}, {"prediction": "oracle", "v_max": 2.0}],
            "comparisons": [{"a": "none @ 2 m/s", "b": "oracle @ 2 m/s"}]}
    r = api.post("/api/experiments", json=body, headers=AUTH)
    assert r.status_code == 201, r.text
    exp = r.json()
    assert exp["spec"]["comparisons"] == [{"a": "none @ 2 m/s", "b": "oracle @ 2 m/s"}]
    (comp,) = exp["comparisons"]  # nothing finished yet: an empty table
    assert (comp["a"], comp["pairs"], comp["mcnemar_p"]) == ("none @ 2 m/s", 0, 1.0)
    assert_refused(api, "POST", "/api/experiments", 422, "no cell is labelled 'none @ 3 m/s'",
                   json={**body, "comparisons": [{"a": "none @ 3 m/s", "b": "oracle @ 2 m/s"}]}, headers=AUTH)
    api.post(f"/api/experiments/{exp['id']}/abort", headers=AUTH)
