"""Helpers of the browser tests: the real server in a subprocess (``prednav serve`` with a temp
data dir passed as --home, a known token, tiny missions and its own ports), waits, the browser's launch options."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
import netwait
from netwait import free_port as _free_port

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
TOKEN = "browser-test-token-42"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
MISSION = """
name = "short"
description = "a short straight corridor"
v_max = 2.0
prediction = "none"
timeout_s = 5.0
[world]
generator = "straight"
seed = 3
"""
EXPERIMENT = """
name = "tiny"
description = "two cells, one short trial each"
trials = 1
timeout_s = 1.5
worlds = ["straight"]
[matrix]
prediction = ["none"]
v_max = [2.0, 3.0]
"""






class Server:
    """``prednav serve`` in a subprocess, with its own data dir, missions and ports."""

    def __init__(self, root: Path) -> None:
        self.home = root / "home"
        self.missions = root / "missions"
        self.missions.mkdir(parents=True)
        (self.missions / "short.toml").write_text(MISSION)
        (self.missions / "tiny.toml").write_text(EXPERIMENT)
        self.log = root / "server.log"
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        # the data dir reaches the server as --home only (no PREDNAV_HOME), as a user would start it
        env = {**{k: v for k, v in os.environ.items() if k != "PREDNAV_HOME"}, "PREDNAV_TOKEN": TOKEN,
               "PREDNAV_VISER_PORT": str(_free_port())}
        self.proc = subprocess.Popen([sys.executable, "-m", "stack.cli", "serve", "--home", str(self.home),
                                      "--port", str(self.port), "--missions", str(self.missions)], env=env,
                                     stdout=subprocess.DEVNULL, stderr=self.log.open("ab"))
        self.api = httpx.Client(base_url=self.url, timeout=10)
        wait_for(self._ready, 90, "the server and its worker", 0.2)

    def _ready(self) -> bool:
        try:
            return bool(self.api.get("/api/health").json()["worker"]["ready"])
        except (httpx.HTTPError, KeyError, TypeError, ValueError):
            if self.proc.poll() is not None:
                raise AssertionError(self.log.read_text()[-3000:]) from None
            return False

    def trial(self, **body: Any) -> dict[str, Any]:
        r = self.api.post("/api/trials", json=body, headers=AUTH)
        if r.status_code != 201:
            raise AssertionError(r.text)
        return r.json()

    def wait_done(self, trial_id: int, timeout_s: float = 60) -> dict[str, Any]:
        return wait_for(lambda: (t := self.api.get(f"/api/trials/{trial_id}").json())["state"] == "done" and t,
                        timeout_s, f"trial {trial_id} done")

    def idle(self) -> None:
        """Clear the e-stop and abort whatever runs, so that the next test starts from idle."""
        self.api.post("/api/estop/clear", headers=AUTH)
        s = self.api.get("/api/status").json()
        if s["trial_id"] is not None:
            self.api.post(f"/api/trials/{s['trial_id']}/abort", headers=AUTH)
        wait_for(lambda: self.api.get("/api/status").json()["state"] == "idle", 30, "the server idle")

    def stop(self) -> None:
        self.api.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


def wait_for(cond: Any, timeout_s: float, what: str, period_s: float = 0.1) -> Any:
    return netwait.wait_for(cond, timeout_s, what, period_s)
