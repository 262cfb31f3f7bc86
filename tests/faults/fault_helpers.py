"""Helpers of the fault-injection suite: a real ``prednav serve`` on 127.0.0.1 (a subprocess with
``--home``), the worker's pid, and the checks every fault ends with (docs/reliability.md):
no committed row lost, no trial left ``running``, the e-stop latch as the operator last set it."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
from netwait import free_port, stop_gracefully, wait_for

TOKEN = "fault-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
HANG_TIMEOUT_S = 0.4  # Settings.worker_hang_timeout_s default
BRAKE_BOUND_S = 0.5  # the promise: a hung worker is detected and the car commanded to brake within this

SHORT = {"world": "straight:1", "timeout_s": 1.0, "realtime": False}  # a trial of ~1 s sim, fast
LONG = {"world": "straight:1", "timeout_s": 60.0, "realtime": True}  # runs until stopped






def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


class LiveServer:
    """``prednav serve --home HOME`` on a free loopback port; restartable on the same data dir."""

    def __init__(self, home: Path, env: dict[str, str] | None = None) -> None:
        self.home, self.port = home, free_port()
        self.home.mkdir(parents=True, exist_ok=True)
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = home.parent / "server.log"
        self.env = {**{k: v for k, v in os.environ.items() if k != "PREDNAV_HOME"}, "PREDNAV_TOKEN": TOKEN,
                    **(env or {})}
        self.proc: subprocess.Popen[bytes] | None = None
        self.client = httpx.Client(base_url=self.url, timeout=10)

    def launch(self) -> subprocess.Popen[bytes]:
        self.proc = subprocess.Popen([sys.executable, "-m", "stack.cli", "serve", "--home", str(self.home),
                                      "--port", str(self.port), "--viser-port", str(free_port())],
                                     env=self.env, cwd=self.home.parent, stdout=subprocess.DEVNULL,
                                     stderr=self.log.open("ab"))
        return self.proc

    def start(self) -> LiveServer:
        self.launch()
        wait_for(self._ready, 90, "the server and its worker")
        return self

    def _ready(self) -> bool:
        try:
            return bool(self.client.get("/api/health", timeout=1).json()["worker"]["ready"])
        except (httpx.HTTPError, KeyError, ValueError):
            if self.proc is not None and self.proc.poll() is not None:
                raise AssertionError(self.log.read_text()[-3000:]) from None
            return False

    def signal(self, sig: int) -> None:
        assert self.proc is not None
        os.kill(self.proc.pid, sig)

    def stop(self) -> None:
        stop_gracefully(self.proc, 20.0)

    def close(self) -> None:
        self.stop()
        self.client.close()

    # ------------------------------------------------------------------ the API, briefly

    def post_trial(self, **body: Any) -> int:
        r = self.client.post("/api/trials", json=body, headers=AUTH)
        assert r.status_code == 201, r.text
        return int(r.json()["id"])

    def trial(self, trial_id: int) -> dict[str, Any]:
        return dict(self.client.get(f"/api/trials/{trial_id}").json())

    def status(self) -> dict[str, Any]:
        return dict(self.client.get("/api/status").json())

    def worker(self) -> dict[str, Any]:
        return dict(self.client.get("/api/health").json()["worker"])

    def wait_done(self, trial_id: int, timeout_s: float = 60) -> dict[str, Any]:
        return wait_for(lambda: (t := self.trial(trial_id))["state"] == "done" and t, timeout_s,
                        f"trial {trial_id} done", 0.1)

    def wait_running(self, trial_id: int, min_t_s: float = 0.5, timeout_s: float = 60) -> dict[str, Any]:
        def ok() -> dict[str, Any] | None:
            s = self.status()
            return s if s["trial_id"] == trial_id and (s.get("t_s") or 0) >= min_t_s else None
        return wait_for(ok, timeout_s, f"trial {trial_id} running past {min_t_s} s")


# ---------------------------------------------------------------- the invariants


def committed_rows(db: Path) -> dict[int, tuple[Any, ...]]:
    """Every trial row as stored (read-only, beside the running server): id -> its fields."""
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    try:
        return {r[0]: tuple(r[1:]) for r in con.execute(
            "SELECT id, state, outcome, message, created_at, started_at, finished_at, config FROM trials")}
    finally:
        con.close()


def stored_latch(db: Path) -> bool:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    try:
        return bool(con.execute("SELECT estop FROM safety_state WHERE id = 1").fetchone()[0])
    finally:
        con.close()


def check_invariants(db: Path, before: dict[int, tuple[Any, ...]], estop: bool, api_estop: bool | None) -> None:
    """No row committed ``done`` before the fault is lost or changed; no trial is left ``running``;
    the latch (stored, and as the API says when it answers) is the operator's last setting."""
    after = committed_rows(db)
    done_before = {k: v for k, v in before.items() if v[0] == "done"}
    assert {k: after.get(k) for k in done_before} == done_before, "a committed row was lost or changed"
    assert set(before) <= set(after), f"rows lost: {sorted(set(before) - set(after))}"
    assert [k for k, v in after.items() if v[0] == "running"] == [], "a trial is left running"
    assert stored_latch(db) is estop
    if api_estop is not None:
        assert api_estop is estop
