"""One trial history: ``prednav trial`` / ``prednav experiment`` with the server's data dir record
into its database (server/history.py), so GET /api/trials of a running server lists them; the
supervisor leaves those rows alone; GET /api/trials.csv filters like GET /api/trials."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from netwait import free_port
from server_helpers import AUTH, TOKEN, wait_for, write_missions

from server.history import History
from stack.runtime.missions import MissionWorld, TrialSpec
from stack.runtime.provenance import TrialProvenance

TRIAL_ARGS = ["--world", "straight:1", "--timeout", "1", "--latency", "budget"]




def env() -> dict[str, str]:
    """No PREDNAV_HOME: the data dir reaches every process as --home only."""
    return {**{k: v for k, v in os.environ.items() if k != "PREDNAV_HOME"}, "PREDNAV_TOKEN": TOKEN}


def prednav(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    out = subprocess.run([sys.executable, "-m", "stack.cli", *args], capture_output=True, text=True, env=env(),
                         cwd=cwd, timeout=300, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    return out


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    """``prednav serve --home HOME`` on loopback (a real uvicorn and worker): (url, home)."""
    home, port = tmp_path / "home", free_port()
    log = (tmp_path / "server.log").open("ab")
    proc = subprocess.Popen([sys.executable, "-m", "stack.cli", "serve", "--home", str(home), "--port", str(port),
                             "--missions", str(write_missions(tmp_path / "missions"))],
                            env=env(), cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=log)
    url = f"http://127.0.0.1:{port}"

    def ready() -> bool:
        if proc.poll() is not None:
            raise AssertionError((tmp_path / "server.log").read_text()[-3000:])
        try:
            return bool(httpx.get(f"{url}/api/health", timeout=1).json()["worker"]["ready"])
        except httpx.HTTPError:
            return False

    try:
        wait_for(ready, 60, "the server and its worker")
        yield url, home
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def test_cli_trial_with_the_servers_home_appears_in_get_api_trials(served: tuple[str, Path], tmp_path: Path) -> None:
    url, home = served
    out = prednav("trial", *TRIAL_ARGS, "--seed", "7", "--home", str(home), "--json", cwd=tmp_path)
    summary = json.loads(out.stdout)
    assert summary["world"] == "straight:1" and summary["seed"] == 7 and summary["mission"] is None
    assert summary["code_version"].startswith("0.") and summary["overrides"] == {}
    tid = summary["trial_id"]
    assert isinstance(tid, int)

    with httpx.Client(base_url=url, timeout=10) as c:
        page = c.get("/api/trials", params={"source": "cli"}).json()
        assert [t["id"] for t in page["items"]] == [tid]
        t = page["items"][0]
        assert (t["state"], t["source"], t["world"], t["seed"]) == ("done", "cli", "straight:1", 7)
        assert t["outcome"] == summary["outcome"] and t["model"] == "none"
        assert t["code_version"] == summary["code_version"] and t["has_log"]
        assert t["metrics"]["replans"] == summary["replans"]
        assert c.get(f"/api/trials/{tid}/log").status_code == 200

        # the server's own trial runs next to it; the supervisor never picks the CLI row up
        sid = c.post("/api/trials", json={"world": "straight:1", "timeout_s": 0.5, "realtime": False},
                     headers=AUTH).json()["id"]
        wait_for(lambda: c.get(f"/api/trials/{sid}").json()["state"] == "done", 60, "the server trial")
        assert c.get(f"/api/trials/{sid}").json()["source"] == "server"
        assert c.get(f"/api/trials/{tid}").json() == t
        assert c.get("/api/trials").json()["total"] == 2


def test_cli_experiment_records_the_experiment_and_its_trials(served: tuple[str, Path], tmp_path: Path) -> None:
    url, home = served
    (tmp_path / "exp.toml").write_text('name = "cli_tiny"\ntrials = 1\ntimeout_s = 0.5\nworlds = ["straight"]\n'
                                       '[[cells]]\nprediction = "none"\nv_max = 2.0\nlatency = "budget"\n'
                                       'config = { depth_filter = { enabled = false } }\n')
    prednav("experiment", str(tmp_path / "exp.toml"), "--home", str(home), "--out", str(tmp_path / "out"),
            cwd=tmp_path)
    with httpx.Client(base_url=url, timeout=10) as c:
        (exp,) = c.get("/api/experiments").json()
        assert (exp["source"], exp["state"], exp["n_trials"]) == ("cli:exp.toml", "done", 1)
        assert exp["progress"]["done"] == 1 and exp["cells"][0]["n"] == 1
        assert exp["spec"]["cells"][0]["config"] == {"depth_filter.enabled": False}
        (t,) = c.get("/api/trials", params={"experiment_id": exp["id"]}).json()["items"]
        assert (t["source"], t["cell"], t["trial_index"]) == ("cli", 0, 0)
        assert t["overrides"] == {"depth_filter.enabled": False} and t["has_log"]


def test_recording_is_auto_on_and_off(tmp_path: Path) -> None:
    home = tmp_path / "home"
    out = prednav("trial", *TRIAL_ARGS, "--home", str(home), "--json", cwd=tmp_path)
    assert json.loads(out.stdout)["trial_id"] is None and not (home / "prednav.sqlite").exists()  # auto, no db
    out = prednav("trial", *TRIAL_ARGS, "--home", str(home), "--record", "--json", cwd=tmp_path)
    assert json.loads(out.stdout)["trial_id"] == 1  # --record creates it
    assert json.loads(prednav("trial", *TRIAL_ARGS, "--home", str(home), "--json", cwd=tmp_path).stdout)[
        "trial_id"] == 2  # auto, the db exists now
    assert json.loads(prednav("trial", *TRIAL_ARGS, "--home", str(home), "--no-record", "--json",
                              cwd=tmp_path).stdout)["trial_id"] is None


def _record(history: History, outcome: str, v_max: float, seed: int) -> int:
    spec = TrialSpec(world=MissionWorld(generator="straight", seed=1), v_max=v_max, seed=seed)
    summary = {"outcome": outcome, "time_to_goal_s": 1.0 if outcome == "success" else None, "path_length_m": 2.0,
               "max_speed_mps": v_max, "mean_speed_mps": 1.0, "min_clearance_m": 0.5, "duration_s": 2.0,
               "replans": 10, "plan_failures": 0, "recoveries": 0, "unknown_share": 0.1, "predicted_share": 0.0,
               "realtime_factor": 5.0, "mean_tracking_error_m": 0.01, "max_tracking_error_m": 0.02,
               "model": "none", "log_path": None, "message": "", "stage_latency_ms": {}}
    return history.record_trial(spec, summary, TrialProvenance.of(spec), started_at=datetime.now(UTC).replace(
        tzinfo=None))


def test_trials_csv_has_the_rows_get_api_trials_lists_for_the_same_filters(api: TestClient) -> None:
    home = api.app.state.settings.home  # type: ignore[attr-defined]
    with History(home) as h:  # written while the app holds the same database open
        ids = [_record(h, o, v, i) for i, (o, v) in enumerate([("success", 2.0), ("collision", 3.0),
                                                              ("success", 3.0), ("timeout", 4.0)])]
    api.post("/api/trials", json={"world": "straight:1"}, headers=AUTH)  # a queued server trial
    for params in ({}, {"outcome": "success"}, {"v_max_min": 3.0, "sort": "v_max"}, {"source": "cli"},
                   {"source": "server"}, {"state": "queued"}):
        page = api.get("/api/trials", params={**params, "limit": 500}).json()
        r = api.get("/api/trials.csv", params=params)
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
        rows = list(csv.DictReader(io.StringIO(r.text)))
        assert [int(row["id"]) for row in rows] == [t["id"] for t in page["items"]], params
        assert len(rows) == page["total"]
    rows = list(csv.DictReader(io.StringIO(api.get("/api/trials.csv", params={"outcome": "success"}).text)))
    assert {int(r["id"]) for r in rows} == {ids[0], ids[2]}
    assert {r["source"] for r in rows} == {"cli"} and rows[0]["replans"] == "10" and rows[0]["world"] == "straight:1"
    assert api.get("/api/trials.csv", params={"outcome": "nonsense"}).status_code == 422
