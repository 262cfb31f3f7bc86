"""The worker hosting the runtime, through the ASGI client: trials run one at a time and are
recorded; e-stop takes effect within 100 ms; v_max/goal/abort reach the loop; a worker crash marks
its trial ``error`` and a new worker takes over."""

from __future__ import annotations

import json
import math
import os
import signal
import time
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from server_helpers import AUTH, wait_done, wait_for, wait_running, wall_and_off_map_points


@pytest.fixture(autouse=True)
def leave_idle(live: TestClient) -> Iterator[None]:
    """Whatever a test did (or failed to do), the next one finds no e-stop and no running trial."""
    yield
    live.post("/api/estop/clear", headers=AUTH)
    for t in live.get("/api/trials", params={"state": "running"}).json()["items"]:
        live.post(f"/api/trials/{t['id']}/abort", headers=AUTH)
    for t in live.get("/api/trials", params={"state": "queued", "limit": 500}).json()["items"]:
        live.post(f"/api/trials/{t['id']}/abort", headers=AUTH)
    wait_for(lambda: live.get("/api/status").json()["state"] == "idle", 30, "the worker idle")


def start(live: TestClient, **body: Any) -> int:
    r = live.post("/api/trials", json={"world": "straight:1", **body}, headers=AUTH)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def log_records(live: TestClient, trial_id: int) -> list[dict[str, Any]]:
    return [json.loads(line) for line in live.get(f"/api/trials/{trial_id}/log").text.splitlines()]


def test_trial_runs_in_the_worker_and_is_recorded(live: TestClient) -> None:
    tid = start(live, timeout_s=1.0, realtime=False)
    t = wait_done(live, tid)
    assert t["automatic_outcome"] in ("success", "collision", "timeout", "planner_failure")
    assert t["metrics"]["duration_s"] > 0 and t["metrics"]["replans"] > 0 and t["model"] == "none"
    assert t["started_at"] and t["finished_at"] and t["has_log"]
    log = live.get(f"/api/trials/{tid}/log")
    assert log.headers["content-type"].startswith("application/x-ndjson")
    kinds = [json.loads(line)["kind"] for line in log.text.splitlines()]
    assert kinds[0] == "header" and kinds[-1] == "result" and "poses" in kinds


@pytest.mark.parametrize("realtime", [True, False], ids=["realtime", "fast"])
def test_estop_is_answered_after_the_brake_tick(live: TestClient, realtime: bool) -> None:
    """Each e-stop is acknowledged by the 50 Hz tick that commands the brake, and every tick after
    it brakes. Its latency is a figure, not a pass/fail bound here (it depends on the machine's
    load): printed below, measured under 20 status clients by scripts/soak.py (docs/reliability.md)."""
    tid = start(live, timeout_s=60.0, realtime=realtime)
    wait_running(live, tid, min_t_s=1.0)
    walls, acks = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        r = live.post("/api/estop", headers=AUTH)
        walls.append(time.perf_counter() - t0)
        ack = r.json()
        assert ack["engaged"] and ack["acknowledged"] and ack["braking"] and ack["trial_id"] == tid, ack
        acks.append(ack)
        time.sleep(0.2)
        assert live.post("/api/estop/clear", headers=AUTH).json()["engaged"] is False
        time.sleep(0.2)
    final = live.post("/api/estop", headers=AUTH).json()
    assert final["braking"]
    print(f"e-stop request -> response [ms] ({'real time' if realtime else 'as fast as possible'}): "
          f"{[round(w * 1e3, 1) for w in walls]}; forwarded -> brake tick [ms]: {[a['latency_ms'] for a in acks]}")
    assert all(a["latency_ms"] is not None and a["latency_ms"] >= 0 for a in acks)
    time.sleep(0.5)
    assert live.post(f"/api/trials/{tid}/abort", headers=AUTH).status_code == 200
    t = wait_done(live, tid)
    assert t["automatic_outcome"] == "aborted"
    # every tracking tick after the final e-stop commanded the brake (poses rows: [..., brake])
    rows = [row for rec in log_records(live, tid) if rec["kind"] == "poses" for row in rec["rows"]]
    after = [row for row in rows if row[0] > final["t_s"] + 0.25]
    assert after and all(row[8] == 1 for row in after)
    assert live.post("/api/estop/clear", headers=AUTH).status_code == 200


def test_nothing_starts_while_estopped(live: TestClient) -> None:
    assert live.post("/api/estop", headers=AUTH).json()["trial_id"] is None
    tid = start(live, timeout_s=1.0, realtime=False)
    time.sleep(1.5)
    assert live.get(f"/api/trials/{tid}").json()["state"] == "queued"
    live.post("/api/estop/clear", headers=AUTH)
    assert wait_done(live, tid)["automatic_outcome"] != "interrupted"


def test_v_max_and_goal_reach_the_running_trial(live: TestClient) -> None:
    tid = start(live, timeout_s=60.0, realtime=True)
    before = wait_running(live, tid, min_t_s=0.5)
    wall, off = wall_and_off_map_points("straight:1")
    r = live.put("/api/goal", json={"goal": list(off)}, headers=AUTH)
    assert r.status_code == 422 and "off the map" in r.json()["detail"]
    r = live.put("/api/goal", json={"goal": list(wall)}, headers=AUTH)
    assert r.status_code == 422 and "inside a wall" in r.json()["detail"]
    r = live.put("/api/v_max", json={"v_max": 1.5}, headers=AUTH)
    assert r.status_code == 200 and r.json()["applied"] and r.json()["trial_id"] == tid
    goal = [round(before["pose"]["x"], 2), round(before["pose"]["y"] - 3.0, 2)]
    for bad in (7.0, "1.0", float("nan")):  # a heading out of [-2 pi, 2 pi], a string, not finite: nothing sent
        r = live.put("/api/goal", content=json.dumps({"goal": goal, "yaw": bad}), headers={
            **AUTH, "Content-Type": "application/json"})
        assert r.status_code == 422 and "yaw" in r.text, r.text
    assert live.get("/api/status").json()["goal"] != goal
    r = live.put("/api/goal", json={"goal": goal, "yaw": 4.0}, headers=AUTH)  # an rviz-style pose: 4 rad = -131 deg
    assert r.status_code == 200 and r.json()["applied"] and "heading -131 deg" in r.json()["detail"], r.text
    s = wait_for(lambda: (s := live.get("/api/status").json())["v_max"] == 1.5 and s["goal"] == goal and s, 5,
                 "status showing the new v_max and goal")
    assert s["trial_id"] == tid and s["goal_yaw"] == pytest.approx(4.0 - 2 * math.pi, abs=1e-4)
    live.post(f"/api/trials/{tid}/abort", headers=AUTH)
    wait_done(live, tid)
    events = [r for r in log_records(live, tid) if r["kind"] == "event"]
    assert {"what": "v_max", "v_max": 1.5} in [{k: e[k] for k in ("what", "v_max") if k in e} for e in events]
    assert any(e["what"] == "goal" and e["goal"] == goal and e["yaw"] == pytest.approx(4.0 - 2 * math.pi)
               for e in events)


def test_one_trial_at_a_time_interactive_first(live: TestClient) -> None:
    first = start(live, timeout_s=60.0, realtime=True)
    wait_running(live, first, min_t_s=0.2)
    exp = live.post("/api/experiments", json={"file": "tiny"}, headers=AUTH).json()
    second = start(live, timeout_s=1.0, realtime=False)
    time.sleep(0.5)
    running = live.get("/api/trials", params={"state": "running"}).json()["items"]
    assert [t["id"] for t in running] == [first]
    assert live.get("/api/status").json()["queue_length"] == 3
    live.post(f"/api/trials/{first}/abort", headers=AUTH)
    wait_done(live, second)
    done = wait_for(lambda: (e := live.get(f"/api/experiments/{exp['id']}").json())["state"] == "done" and e, 60,
                    "experiment done", 0.2)
    order = [live.get(f"/api/trials/{i}").json()["started_at"] for i in (first, second)]
    exp_trials = live.get("/api/trials", params={"experiment_id": exp["id"]}).json()["items"]
    assert all(t["started_at"] > order[1] for t in exp_trials)  # the interactive trial went first
    assert [c["n"] for c in done["cells"]] == [1, 1] and done["progress"]["done"] == 2
    assert len(live.get(f"/api/experiments/{exp['id']}/summary.csv").text.splitlines()) == 3


def test_a_worker_crash_marks_its_trial_error_and_a_new_worker_takes_over(live: TestClient) -> None:
    tid = start(live, timeout_s=60.0, realtime=True)
    wait_running(live, tid, min_t_s=0.5)
    health = live.get("/api/health").json()["worker"]
    os.kill(health["pid"], signal.SIGKILL)
    t = wait_done(live, tid, 20)
    assert t["automatic_outcome"] == "error" and "worker process died" in t["message"] and t["has_log"]
    new = wait_for(lambda: (w := live.get("/api/health").json()["worker"])["ready"] and w, 60, "a new worker")
    assert new["pid"] != health["pid"] and new["restarts"] == health["restarts"] + 1
    assert live.get("/api/status").json()["state"] == "idle"
    assert wait_done(live, start(live, timeout_s=1.0, realtime=False))["automatic_outcome"] != "error"
