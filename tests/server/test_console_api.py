"""The endpoints the operator console adds: worlds (list, geometry, preview PNG), console limits,
trial list sorting, and the console itself served at / with its static files under /ui."""

from __future__ import annotations

import io

import numpy as np
from fastapi.testclient import TestClient
from PIL import Image
from server_helpers import AUTH

from server.schemas import METRIC_FIELDS as METRICS
from server.tables import Trial


def test_worlds_list_geometry_and_preview(api: TestClient) -> None:
    worlds = api.get("/api/worlds").json()
    assert "straight" in worlds["generators"] and "small_house" in worlds["maps"]
    info = api.get("/api/worlds/straight:3").json()
    assert info["spec"] == "straight:3" and info["kind"] == "generator"
    assert info["width"] > 0 and info["height"] > 0 and info["resolution"] == 0.05
    r = api.get("/api/worlds/straight:3/preview.png")
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    img = np.asarray(Image.open(io.BytesIO(r.content)))
    assert img.shape[:2] == (info["height"] * info["preview_scale"], info["width"] * info["preview_scale"])
    assert api.get("/api/worlds/small_house@2").json()["kind"] == "map"


def test_worlds_refuse_paths_and_unknown_names(api: TestClient) -> None:
    assert api.get("/api/worlds/nope:1").status_code == 422
    assert "valid" in api.get("/api/worlds/nope:1").json()
    assert api.get("/api/worlds/..%2Fetc%2Fpasswd").status_code in (404, 422)


def test_console_limits(api: TestClient) -> None:
    c = api.get("/api/console").json()
    assert c["v_max_ceiling"] == 6.0 and "sim" in c["vehicles"]


def test_trials_sort_by_v_max(api: TestClient) -> None:
    for v in (2.0, 4.0, 3.0):
        assert api.post("/api/trials", json={"world": "straight:1", "v_max": v}, headers=AUTH).status_code == 201
    up = [t["v_max"] for t in api.get("/api/trials?sort=v_max").json()["items"]]
    down = [t["v_max"] for t in api.get("/api/trials?sort=-v_max").json()["items"]]
    assert up == [2.0, 3.0, 4.0] and down == [4.0, 3.0, 2.0]
    assert api.get("/api/trials?sort=secret").status_code == 422


def _done(api: TestClient, world: str, outcome: str, metrics: dict[str, float] | None) -> int:
    """A finished trial written straight into the app's database (no worker runs here)."""
    full = None if metrics is None else {**dict.fromkeys(METRICS, 0.0), **metrics}
    with api.app.state.sessions() as session:  # type: ignore[attr-defined]
        t = Trial(state="done", world=world, v_max=3.0, prediction="none", seed=0, outcome=outcome,
                  config={"v_max": 3.0, "prediction": "none", "timeout_s": 60.0}, metrics=full, notes="", message="",
                  reason=None if outcome == "success" else "no_path")
        session.add(t)
        session.commit()
        return int(t.id)


def test_trials_filter_by_a_part_of_the_world_name_and_sort_on_metrics(api: TestClient) -> None:
    a = _done(api, "building_31@1", "success", {"time_to_goal_s": 20.0, "max_speed_mps": 2.5})
    b = _done(api, "building_31@2", "success", {"time_to_goal_s": 10.0, "max_speed_mps": 3.5})
    c = _done(api, "Building_31@3", "collision", None)  # no metrics: last whichever way
    _done(api, "straight:1", "success", {"time_to_goal_s": 5.0, "max_speed_mps": 3.0})
    ids = lambda q: [t["id"] for t in api.get(f"/api/trials?{q}").json()["items"]]  # noqa: E731
    assert ids("world=building_31") == []  # exact, as before
    assert ids("world_contains=building_31&sort=time_to_goal_s") == [b, a, c]  # case-insensitive substring
    assert ids("world_contains=building_31&sort=-time_to_goal_s") == [a, b, c]
    assert ids("world_contains=building_31&sort=-max_speed_mps") == [b, a, c]
    assert ids("world_contains=building_31&sort=reason") == [c, b, a]  # no reason (a success) last; ties newest first
    assert ids("world_contains=%25") == [] and ids("world_contains=_31%40") == [c, b, a]  # % and _ are characters


def test_contradictory_ranges_are_refused_and_say_why(api: TestClient) -> None:
    r = api.get("/api/trials?v_max_min=4&v_max_max=2")
    assert r.status_code == 422 and "v_max_min (4) is above v_max_max (2)" in r.json()["detail"]
    r = api.get("/api/trials?created_after=2026-02-01T00:00:00&created_before=2026-01-01T00:00:00")
    assert r.status_code == 422 and "created_after" in r.json()["detail"]
    assert api.get("/api/trials?v_max_min=2&v_max_max=2").status_code == 200


def test_a_token_is_checked_without_changing_anything(api: TestClient) -> None:
    assert api.get("/api/auth", headers=AUTH).json()["ok"] is True
    r = api.get("/api/auth", headers={"Authorization": "Bearer wrong-token"})
    assert r.status_code == 401 and "wrong bearer token" in r.json()["detail"]
    assert api.get("/api/auth").status_code == 401


def test_console_served_at_root(api: TestClient) -> None:
    home = api.get("/")
    assert home.status_code == 200 and '<script type="module" src="/ui/js/app.js">' in home.text
    js = api.get("/ui/js/app.js")
    assert js.status_code == 200 and "javascript" in js.headers["content-type"]
