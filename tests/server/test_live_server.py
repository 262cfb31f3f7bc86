"""A real uvicorn server on loopback (``prednav serve`` in a subprocess): health, the live stream
(SSE and WebSocket), a chunked oversized body, kill -9 during a trial (after a restart the trial
is ``interrupted`` and its record and log so far are intact), and one data dir: ``--home D``
alone (no PREDNAV_HOME, a cwd whose ./prednav-data is empty) lists and runs D's models."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from netwait import free_port, stop_gracefully
from server_helpers import AUTH, TOKEN, wait_for, write_missions

from stack.runtime.telemetry import read_records


def server_env() -> dict[str, str]:
    """The test's environment without PREDNAV_HOME: the data dir reaches the server as --home only."""
    env = {k: v for k, v in os.environ.items() if k != "PREDNAV_HOME"}
    return {**env, "PREDNAV_TOKEN": TOKEN}


def install_tiny_model(home: Path, model_id: str) -> Path:
    """An untrained small U-Net registered as ``model_id`` in ``home``'s registry (as training would)."""
    from stack.core.config import PredictionConfig, SubmapConfig
    from stack.prediction.checkpoint import model_meta, save_checkpoint
    from stack.prediction.registry import models_dir, register
    from stack.prediction.unet import UNet

    config = PredictionConfig(width=0.0625)
    path = models_dir(home) / f"{model_id}.pt"
    meta = {"model": model_meta(config, SubmapConfig()), "train": {"loss": "class_balanced"}}
    save_checkpoint(path, UNet(config), meta)
    register(path, model_id, meta, home)
    return path


class Server:
    def __init__(self, home: Path, missions: Path) -> None:
        self.home, self.missions, self.port = home, missions, free_port()
        self.cwd = home.parent / "cwd"  # ./prednav-data there is not the data dir
        self.cwd.mkdir(exist_ok=True)
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "stack.cli", "serve", "--home", str(self.home),
                                      "--port", str(self.port), "--missions", str(self.missions)],
                                     env=server_env(), cwd=self.cwd, stdout=subprocess.DEVNULL,
                                     stderr=(self.home.parent / "server.log").open("ab"))
        wait_for(self._ready, 60, "the server and its worker")

    def _ready(self) -> bool:
        try:
            return httpx.get(f"{self.url}/api/health", timeout=1).json()["worker"]["ready"]
        except httpx.HTTPError:
            if self.proc is not None and self.proc.poll() is not None:
                raise AssertionError((self.home.parent / "server.log").read_text()[-3000:]) from None
            return False

    def stop(self) -> None:
        stop_gracefully(self.proc, 15.0)


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Server]:
    srv = Server(tmp_path / "home", write_missions(tmp_path / "missions"))
    srv.home.mkdir()
    srv.start()
    yield srv
    srv.stop()


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_health_stream_and_body_limit_over_loopback(server: Server) -> None:
    with httpx.Client(base_url=server.url, timeout=10) as c:
        assert c.get("/api/health").json()["status"] == "ok"
        with c.stream("GET", "/api/stream") as r:
            assert r.headers["content-type"].startswith("text/event-stream")
            lines = r.iter_lines()
            assert next(lines) == "event: status"
            assert json.loads(next(lines).removeprefix("data: "))["state"] == "idle"

        def chunks() -> Iterator[bytes]:
            yield b'{"world": "straight:1", "name": "'
            for _ in range(20):
                yield b"x" * 8192
            yield b'"}'

        r = c.post("/api/trials", content=chunks(), headers={**AUTH, "Content-Type": "application/json"})
        assert r.status_code == 413 and "larger than" in r.json()["detail"]
        assert c.get("/api/trials").json()["total"] == 0

    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{server.port}/api/stream") as ws:
        assert json.loads(ws.recv(timeout=5))["type"] == "status"
        tid = httpx.post(f"{server.url}/api/trials", json={"world": "straight:1", "timeout_s": 1.0, "realtime": False},
                         headers=AUTH).json()["id"]
        seen: set[str] = set()
        deadline = time.monotonic() + 30
        while "done" not in seen and time.monotonic() < deadline:
            msg = json.loads(ws.recv(timeout=30))
            if msg["type"] == "status" and msg.get("trial_id") == tid and "pose" in msg:
                seen.add("status")
            if msg["type"] == "trial" and msg["trial_id"] == tid:
                seen.add(msg["state"])
        assert seen >= {"running", "status", "done"}


def test_kill9_during_a_trial_leaves_it_interrupted_with_its_log(server: Server) -> None:
    c = httpx.Client(base_url=server.url, timeout=10)
    tid = c.post("/api/trials", json={"world": "straight:1", "timeout_s": 60.0}, headers=AUTH).json()["id"]
    wait_for(lambda: (c.get("/api/status").json().get("t_s") or 0) > 1.5, 60, "the trial to run 1.5 s")
    worker = c.get("/api/health").json()["worker"]["pid"]
    before = c.get(f"/api/trials/{tid}").json()
    assert server.proc is not None
    os.kill(server.proc.pid, signal.SIGKILL)
    server.proc.wait(5)
    wait_for(lambda: not alive(worker), 10, "the orphaned worker to exit")
    log_path = server.home / "logs" / f"trial-{tid:06d}.jsonl"
    kept = log_path.read_bytes()
    records = list(read_records(log_path))
    assert records[0]["kind"] == "header" and any(r["kind"] == "plan" for r in records)
    assert all(r["kind"] != "result" for r in records)

    server.start()
    t = c.get(f"/api/trials/{tid}").json()
    assert t["state"] == "done" and t["outcome"] == "interrupted" and t["automatic_outcome"] == "interrupted"
    assert t["has_log"] and "server stopped" in t["message"]
    assert {k: t[k] for k in ("world", "v_max", "config", "created_at", "started_at")} == \
        {k: before[k] for k in ("world", "v_max", "config", "created_at", "started_at")}
    assert c.get(f"/api/trials/{tid}/log").content == kept
    assert c.get("/api/status").json()["state"] == "idle"
    c.close()


def test_home_flag_alone_lists_and_runs_the_models_of_its_data_dir(tmp_path: Path) -> None:
    srv = Server(tmp_path / "home", write_missions(tmp_path / "missions"))
    checkpoint = install_tiny_model(srv.home, "home-only")
    assert not (srv.cwd / "prednav-data" / "models" / "home-only.json").exists()
    srv.start()
    try:
        with httpx.Client(base_url=srv.url, timeout=10) as c:
            models = {m["id"]: m for m in c.get("/api/models").json()}
            assert models["home-only"]["kind"] == "learned"
            # the checkpoint of --home's data dir, shown relative to it (no absolute server paths)
            assert models["home-only"]["path"] == str(checkpoint.resolve().relative_to(srv.home.resolve()))
            r = c.post("/api/trials", json={"world": "straight:1", "prediction": "home-only", "timeout_s": 1.0,
                                            "realtime": False}, headers=AUTH)
            assert r.status_code == 201, r.text
            tid = r.json()["id"]
            t = wait_for(lambda: (t := c.get(f"/api/trials/{tid}").json())["state"] == "done" and t, 60,
                         "the trial with the data dir's model to finish")
            assert t["model"] == "home-only" and t["automatic_outcome"] not in (None, "error"), t
            bad = c.post("/api/trials", json={"world": "straight:1", "prediction": "not-in-home"}, headers=AUTH)
            assert bad.status_code == 422 and "home-only" in bad.json()["valid"]
        assert (srv.home / "prednav.sqlite").is_file()
        assert (srv.home / "logs" / f"trial-{tid:06d}.jsonl").is_file()
        assert not (srv.cwd / "prednav-data").exists()  # nothing went to the default data dir
    finally:
        srv.stop()


def test_a_failing_trial_says_why_in_its_rest_row_and_the_csv(server: Server) -> None:
    """A trial that times out (0.5 s of sim time: far from its goal) is recorded with the worker's
    machine-readable reason, the same in GET /api/trials/{id}, the list and the CSV export."""
    with httpx.Client(base_url=server.url, timeout=10) as c:
        tid = c.post("/api/trials", json={"world": "straight:1", "timeout_s": 0.5, "realtime": False},
                     headers=AUTH).json()["id"]
        t = wait_for(lambda: (r := c.get(f"/api/trials/{tid}").json())["state"] == "done" and r, 60, "the trial done")
        assert t["automatic_outcome"] == "timeout", t
        assert t["reason"] in ("slow_timeout", "stuck_timeout"), t
        listed = {row["id"]: row for row in c.get("/api/trials").json()["items"]}
        assert listed[tid]["reason"] == t["reason"]
        header, *rows = [line.split(",") for line in c.get("/api/trials.csv").text.splitlines()]
        assert rows[0][header.index("reason")] == t["reason"]
        reasons = [term["name"] for term in c.get("/api/vocabulary").json()["failure_reasons"]]
        assert t["reason"] in reasons
