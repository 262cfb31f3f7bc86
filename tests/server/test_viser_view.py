"""The 3D view (server/viser_view.py) with a real viser websocket client (tests/server/viser_client.py)
connected during a trial: the scene holds every layer and they update; a click on the ground sets
the goal only with the token and only where PUT /api/goal would accept it; a logged trial replays."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from netwait import free_port
from server_helpers import AUTH, TOKEN, make_settings, wait_done, wait_for, wall_and_off_map_points
from viser_client import ViserClient

from server.app import create_app
from server.viser_scene import LAYERS
from stack.world.spec import load_world

WORLD = "straight:3"




@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, Any]]:
    app = create_app(make_settings(tmp_path_factory.mktemp("view") / "home", start_viewer=True,
                                   viser_port=free_port()))
    with TestClient(app) as client:
        wait_for(lambda: client.get("/api/health").json()["worker"]["ready"], 60, "worker ready")
        yield client, app.state.viewer


def start(client: TestClient, **body: Any) -> int:
    r = client.post("/api/trials", json={"world": WORLD, "prediction": "oracle", **body}, headers=AUTH)
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def car_positions(vc: ViserClient) -> list[tuple[float, ...]]:
    return [tuple(m["position"]) for m in vc.snapshot()
            if m.get("type") == "SetPositionMessage" and m.get("name") == "/car"]


def test_a_connected_client_sees_every_layer_update_during_a_trial(served: tuple[TestClient, Any]) -> None:
    client, view = served
    info = client.get("/api/viewer").json()
    assert info["enabled"] and info["url"].endswith(f":{view.port}/")
    vc = ViserClient(view.port)
    try:
        tid = start(client, timeout_s=4.0, realtime=True)
        wait_for(lambda: len(car_positions(vc)) >= 5, 30, "the car moving in the client's scene")
        wait_for(lambda: vc.count("ImageMessage", "/map/observed") >= 2, 30, "a second observed map")
        nodes = vc.scene_nodes()
        for name, (_, layer_nodes, _) in LAYERS.items():
            for node in layer_nodes:
                assert node in nodes, f"layer {name}: {node} not in the client's scene {sorted(nodes)}"
        assert nodes["/map/observed"] == "ImageMessage" and nodes["/map/boundary"] == "LineSegmentsMessage"
        assert nodes["/plan/smoothed"] == "LineSegmentsMessage" and nodes["/plan/trajectory"] == "LineSegmentsMessage"
        assert vc.count("LineSegmentsMessage", "/plan/smoothed") >= 2  # replans reached the client
        assert len(set(car_positions(vc))) >= 3  # the car moved
        boundary = [m for m in vc.snapshot() if m.get("name") == "/map/boundary" and "props" in m][-1]
        assert tuple(boundary["props"]["colors"]) != () and view.received.get("scene") == 1
        wait_done(client, tid)
        assert view.received["view"] >= 5 and view.received["maps"] >= 2
    finally:
        vc.close()


def _labelled(vc: ViserClient, label: str) -> str:
    return wait_for(lambda: vc.gui_uuid(label), 10, f"the GUI field {label!r}")


def test_clicking_the_ground_sets_the_goal_only_with_the_token(served: tuple[TestClient, Any]) -> None:
    client, view = served
    wall, off = wall_and_off_map_points(WORLD)
    vc = ViserClient(view.port)
    try:
        tid = start(client, timeout_s=30.0, realtime=True)
        wait_for(lambda: view.info()["live_trial_id"] == tid and view._live["truth"] is not None, 30, "the scene")
        start_pose = load_world(WORLD).start  # free and clear of walls: a valid goal
        token, arm = _labelled(vc, "API token"), _labelled(vc, "click on the ground sets the goal")
        down = (0.0, 0.0, -1.0)
        vc.set_gui(token, "not-the-token")
        vc.set_gui(arm, True)
        time.sleep(0.5)
        vc.click((wall[0], wall[1], 10.0), down)
        time.sleep(0.5)
        assert not view.views[max(view.views)].armed  # a wrong token arms nothing
        vc.set_gui(token, TOKEN)
        vc.set_gui(arm, True)
        wait_for(lambda: view.views[max(view.views)].armed, 5, "the click armed by the token")
        before = view._live["goal"]
        for bad in (wall, off):
            vc.click((bad[0], bad[1], 10.0), down)
            time.sleep(0.5)
            assert view._live["goal"] == before
        goal = (round(start_pose.x, 2), round(start_pose.y, 2))
        vc.click((goal[0] + 1.0, goal[1], 10.0), (-0.1, 0.0, -1.0))  # a slanted ray meets z = 0 at goal
        wait_for(lambda: view._live["goal"] is not None and abs(view._live["goal"][0] - goal[0]) < 0.02
                 and abs(view._live["goal"][1] - goal[1]) < 0.02, 10, "the new goal in the trial")
        client.post(f"/api/trials/{tid}/abort", headers=AUTH)
        wait_done(client, tid)
        events = [json.loads(line) for line in client.get(f"/api/trials/{tid}/log").text.splitlines()]
        goals = [e["goal"] for e in events if e["kind"] == "event" and e.get("what") == "goal"]
        assert goals and abs(goals[-1][0] - goal[0]) < 0.02 and abs(goals[-1][1] - goal[1]) < 0.02
        assert len(goals) == 1  # the wall, the off-map point and the unarmed click were refused
    finally:
        vc.close()


def test_a_logged_trial_replays_with_play_pause_seek_and_speed(served: tuple[TestClient, Any]) -> None:
    client, view = served
    tid = start(client, timeout_s=2.0, realtime=False)
    wait_done(client, tid)
    assert client.get("/api/trials/999999/replay", params={"redirect": False}).status_code == 404
    r = client.get(f"/api/trials/{tid}/replay", follow_redirects=False)
    assert r.status_code == 303
    key = r.headers["location"].rsplit("/view/", 1)[1]  # a new view of its own
    info = client.get("/api/viewer", params={"view": key}).json()
    assert r.headers["location"] == info["url"] and info["view"] == key
    assert info["mode"] == "replay" and info["replay_trial_id"] == tid
    vc = ViserClient(view.port, view=key)
    try:
        wait_for(lambda: "/truth" in vc.scene_nodes() and view.players(key), 10,
                 "the replayed trial in the client of that view")
        player = view.players(key)[0]
        player.seek(0.0)
        n0 = len(car_positions(vc))
        player.set_speed(4.0)
        player.play()
        wait_for(lambda: not player.playing, 10, "the replay to reach its end")
        assert player.t_s == pytest.approx(player.log.duration_s)
        wait_for(lambda: len(car_positions(vc)) > n0 + 2, 5, "the replayed car moving in the client")
        nodes = vc.scene_nodes()
        assert all(n in nodes for n in ("/map/observed", "/map/boundary", "/plan/smoothed", "/plan/trajectory"))
        player.seek(0.5 * player.log.duration_s)
        row = player.pose_at_now()
        assert row is not None and row[0] <= 0.5 * player.log.duration_s + 1e-6
        with pytest.raises(ValueError):
            player.set_speed(0.0)
    finally:
        vc.close()
    assert client.post(f"/api/viewer/views/{key}/live").json()["mode"] == "live"
    assert client.get("/api/viewer", params={"view": key}).json()["mode"] == "live"


def _status(vc: ViserClient) -> str:
    return vc.markdown(("**LIVE**", "**REPLAY**")) or ""  # the Status field: the view's mode first


def test_each_browser_has_its_own_view_and_a_replay_in_one_leaves_the_others_live(
        served: tuple[TestClient, Any]) -> None:
    client, view = served
    done = start(client, timeout_s=2.0, realtime=False)
    wait_done(client, done)
    a, b = ViserClient(view.port, view="tab-a"), ViserClient(view.port, view="tab-b")
    try:
        wait_for(lambda: _status(a) and _status(b), 10, "both browsers' Status fields")
        r = client.get(f"/api/trials/{done}/replay", params={"view": "tab-a", "redirect": False})
        assert r.status_code == 200 and r.json()["mode"] == "replay" and r.json()["view"] == "tab-a"
        wait_for(lambda: _status(a).startswith(f"**REPLAY** trial {done}"), 10, "tab-a replaying")
        time.sleep(0.5)  # what the replay drew has arrived
        n_a = len(car_positions(a))
        tid = start(client, timeout_s=6.0, realtime=True)
        n_b = len(car_positions(b))
        wait_for(lambda: len(car_positions(b)) >= n_b + 5, 30, "the live car moving in tab-b")
        wait_for(lambda: _status(b).startswith(f"**LIVE** trial {tid}"), 10, "tab-b on the live trial")
        assert _status(a).startswith(f"**REPLAY** trial {done}"), _status(a)
        assert len(car_positions(a)) == n_a, "the live car was drawn into the replaying browser"
        assert client.get("/api/viewer", params={"view": "tab-b"}).json()["mode"] == "live"
        assert client.get("/api/viewer", params={"view": "tab-a"}).json()["mode"] == "replay"
        a.close()  # a reload comes back to its replay
        a = ViserClient(view.port, view="tab-a")
        wait_for(lambda: _status(a).startswith(f"**REPLAY** trial {done}"), 10, "tab-a's replay after a reconnect")
        assert client.post("/api/viewer/views/tab-a/live").json()["mode"] == "live"
        wait_for(lambda: _status(a).startswith(f"**LIVE** trial {tid}"), 10, "tab-a back on the live trial")
        assert _status(b).startswith(f"**LIVE** trial {tid}")
        wait_done(client, tid)
    finally:
        a.close()
        b.close()
    for bad in ("a b", "x" * 65, "../etc"):
        assert client.get("/api/viewer", params={"view": bad}).status_code == 422
        assert client.get(f"/api/trials/{done}/replay", params={"view": bad}).status_code == 422


def test_a_building_is_framed_at_the_car_s_start_not_whole(served: tuple[TestClient, Any]) -> None:
    client, view = served
    vc = ViserClient(view.port, view="building")
    try:
        x, y, _ = client.get("/api/worlds/building_31@1").json()["start"]
        wait_done(client, start(client, world="building_31@1", prediction="none", timeout_s=1.0, realtime=False))
        look = wait_for(lambda: [m["look_at"] for m in vc.snapshot() if m.get("type") == "SetCameraLookAtMessage"
                                 and abs(m["look_at"][0] - x) < 3 and abs(m["look_at"][1] - y) < 3], 10,
                        "the camera looking at the start")
        assert look[-1][2] == pytest.approx(0.0)
        pos = [m["position"] for m in vc.snapshot() if m.get("type") == "SetCameraPositionMessage"][-1]
        assert math.hypot(pos[0] - x, pos[1] - y) < 8 and pos[2] < 12  # near the car, not 1.05 x the building
    finally:
        vc.close()


def test_without_the_view_the_api_says_so(api: TestClient) -> None:
    info = api.get("/api/viewer").json()
    assert info["enabled"] is False and info["url"] is None
    assert api.get("/api/trials/1/replay").status_code == 409
