"""Soak benchmark: many back-to-back short trials through a real server, with status pollers and
random e-stops; reports memory and descriptors over time, trials lost (must be 0) and e-stop
latencies. A figure, not a test (docs/reliability.md):

    python scripts/soak.py [--trials 500] [--pollers 4] [--poll-hz 0] [--estop-every-s 2.0] [--json FILE]

Starts its own ``prednav serve`` on a free loopback port with a temporary data dir (or uses
``--url`` and ``--token`` of a running one). Trials (``straight:1``, 0.5 s of sim time, as fast as
possible) are kept ``--ahead`` deep in the queue; ``--pollers`` clients GET /api/status back to
back (or ``--poll-hz`` each), each from its own loopback address (127.0.0.2, ...: 20 clients, as 20
machines would be, each under the server's per-client status limit; a 429 is counted, not
retried sooner); an e-stop client in its own process (an operator's browser is not one of the
pollers: in their process its timings would include waiting for their GIL) engages the e-stop at
random (exponential, mean ``--estop-every-s``) and clears it 0.1-0.3 s later. Every
``--sample-s`` it records the RSS and open descriptors of the server and of its worker. At the end
every trial must be ``done`` exactly once: ``lost`` counts the ones that are not (or are
``interrupted``); the exit status is 1 when any is lost.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # scripts/ is not a package
from bench_server import free_port as _free_port  # noqa: E402
from bench_server import wait as _wait  # noqa: E402

from server.supervisor import NOT_DRIVING  # noqa: E402  (the e-stop answer's detail before the first tick)

TOKEN = "soak-token-0123456789"
TRIAL = {"world": "straight:1", "timeout_s": 0.5, "realtime": False, "name": "soak"}


def _proc_stats(pid: int | None) -> tuple[float | None, int | None]:
    """(RSS [MB], open descriptors) of a process, None where it is gone."""
    if pid is None:
        return None, None
    try:
        rss_kb = next(int(line.split()[1]) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                      if line.startswith("VmRSS:"))
        return round(rss_kb / 1024, 1), len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, StopIteration):
        return None, None


def _pct(xs: list[float]) -> dict[str, float | int | None]:
    if not xs:
        return {"n": 0, "p50": None, "p99": None, "max": None}
    a = np.asarray(xs) * 1e3
    return {"n": len(xs), "p50": round(float(np.percentile(a, 50)), 2), "p99": round(float(np.percentile(a, 99)), 2),
            "max": round(float(a.max()), 2)}


def _estopper(url: str, auth: dict[str, str], every_s: float, seed: int, stop: Any, box: Any) -> None:
    """The e-stop client, in its own process: engage at random, clear 0.1-0.3 s later, until told
    to stop through ``stop`` (an event), then put what it measured into ``box`` (a queue)."""
    rng = random.Random(seed)
    http_s: list[float] = []
    by_kind: dict[str, list[float]] = {}
    ack_s: list[float] = []
    kinds: Counter[str] = Counter()
    errors: Counter[str] = Counter()

    def stopped(wait_s: float) -> bool:
        return bool(stop.wait(wait_s))

    with httpx.Client(base_url=url, timeout=10) as c:
        while not stopped(rng.expovariate(1.0 / every_s)):
            t = time.perf_counter()
            try:
                r = c.post("/api/estop", headers=auth)
                http_s.append(time.perf_counter() - t)
                body = r.json()
                kind = ("not driving yet" if body.get("detail") == NOT_DRIVING else "acknowledged" if
                        body.get("acknowledged") else "no trial running" if body.get("trial_id") is None else
                        "not acknowledged")
                kinds[kind] += 1
                by_kind.setdefault(kind, []).append(http_s[-1])
                if body.get("latency_ms") is not None and body.get("detail") != NOT_DRIVING:
                    ack_s.append(body["latency_ms"] / 1e3)
                time.sleep(rng.uniform(0.1, 0.3))
                c.post("/api/estop/clear", headers=auth).raise_for_status()
            except httpx.HTTPError as exc:
                errors[f"estop: {type(exc).__name__}"] += 1
    box.put({"http_s": http_s, "by_kind": by_kind, "ack_s": ack_s, "kinds": dict(kinds), "errors": dict(errors)})


class Soak:
    def __init__(self, url: str, token: str, server_pid: int | None, args: argparse.Namespace) -> None:
        self.url, self.auth, self.server_pid, self.args = url, {"Authorization": f"Bearer {token}"}, server_pid, args
        self.stop = threading.Event()
        self.status_s: list[float] = []
        self.status_codes = Counter[int]()
        self.estop_http_s: list[float] = []
        self.estop_http_by_kind: dict[str, list[float]] = {}
        self.estop_ack_s: list[float] = []
        self.estops = Counter[str]()
        self.samples: list[dict[str, Any]] = []
        self.errors = Counter[str]()
        self.t0 = time.monotonic()
        self.done = 0

    def poller(self, i: int) -> None:
        period = 1.0 / self.args.poll_hz if self.args.poll_hz > 0 else 0.0
        transport = httpx.HTTPTransport(local_address=f"127.0.0.{2 + i}")
        with httpx.Client(base_url=self.url, timeout=10, transport=transport) as c:
            while not self.stop.is_set():
                t = time.perf_counter()
                try:
                    code = c.get("/api/status").status_code
                    self.status_codes[code] += 1
                    if code == 200:
                        self.status_s.append(time.perf_counter() - t)
                except httpx.HTTPError as exc:
                    self.errors[f"status: {type(exc).__name__}"] += 1
                if period:
                    self.stop.wait(max(0.0, period - (time.perf_counter() - t)))

    def sample(self, c: httpx.Client) -> None:
        try:
            worker = c.get("/api/health").json()["worker"]
        except (httpx.HTTPError, KeyError, ValueError):
            worker = {}
        srss, sfd = _proc_stats(self.server_pid)
        wrss, wfd = _proc_stats(worker.get("pid"))
        self.samples.append({"t_s": round(time.monotonic() - self.t0, 1), "done": self.done,
                             "server_rss_mb": srss, "server_fds": sfd, "worker_rss_mb": wrss, "worker_fds": wfd,
                             "worker_restarts": worker.get("restarts"), "worker_hangs": worker.get("hangs")})

    def run(self) -> dict[str, Any]:
        threads = [threading.Thread(target=self.poller, args=(i,), daemon=True) for i in range(self.args.pollers)]
        for t in threads:
            t.start()
        ctx = mp.get_context("spawn")
        estops: Any = ctx.Queue()
        estops_stop: Any = ctx.Event()
        estopper = ctx.Process(target=_estopper, args=(self.url, self.auth, self.args.estop_every_s,
                                                       self.args.seed, estops_stop, estops),
                                 daemon=True)
        estopper.start()
        submitted: list[int] = []
        pending: set[int] = set()
        last_sample = -1e9
        with httpx.Client(base_url=self.url, timeout=30) as c:
            while self.done < self.args.trials:
                while len(pending) < self.args.ahead and len(submitted) < self.args.trials:
                    r = c.post("/api/trials", json=TRIAL, headers=self.auth)
                    if r.status_code != 201:
                        self.errors[f"create: {r.status_code}"] += 1
                        time.sleep(0.2)
                        break
                    tid = int(r.json()["id"])
                    submitted.append(tid)
                    pending.add(tid)
                for tid in sorted(pending):
                    if c.get(f"/api/trials/{tid}").json()["state"] == "done":
                        pending.discard(tid)
                        self.done += 1
                if time.monotonic() - last_sample >= self.args.sample_s:
                    last_sample = time.monotonic()
                    self.sample(c)
                    sys.stderr.write(json.dumps(self.samples[-1]) + "\n")
                if time.monotonic() - self.t0 > self.args.max_wall_s:
                    break
                time.sleep(0.05)
            self.stop.set()
            for t in threads:
                t.join(5)
            estops_stop.set()  # the e-stop client stops; it answers with what it measured
            got = estops.get(timeout=30)
            estopper.join(5)
            self.estop_http_s, self.estop_ack_s = got["http_s"], got["ack_s"]
            self.estop_http_by_kind = got["by_kind"]
            self.estops.update(got["kinds"])
            self.errors.update(got["errors"])
            c.post("/api/estop/clear", headers=self.auth)
            self.sample(c)
            outcomes: Counter[str] = Counter()
            lost: list[int] = []
            for tid in submitted:
                t = c.get(f"/api/trials/{tid}").json()
                outcomes[str(t.get("automatic_outcome"))] += 1
                if t.get("state") != "done" or t.get("automatic_outcome") == "interrupted":
                    lost.append(tid)
            lost += list(range(len(submitted), self.args.trials))  # never accepted
        wall = time.monotonic() - self.t0
        rss = [s["server_rss_mb"] for s in self.samples if s["server_rss_mb"] is not None]
        fds = [s["server_fds"] for s in self.samples if s["server_fds"] is not None]
        return {"trials": self.args.trials, "submitted": len(submitted), "done": self.done, "lost": len(lost),
                "lost_ids": lost[:20], "outcomes": dict(outcomes), "wall_s": round(wall, 1),
                "trials_per_s": round(self.done / wall, 2), "pollers": self.args.pollers,
                "poll_hz": self.args.poll_hz, "status_codes": {str(k): v for k, v in self.status_codes.items()},
                "status_ms": _pct(self.status_s), "estop_http_ms": _pct(self.estop_http_s),
                "estop_http_ms_by_kind": {k: _pct(v) for k, v in sorted(self.estop_http_by_kind.items())},
                "estop_ack_ms": _pct(self.estop_ack_s), "estops": dict(self.estops), "errors": dict(self.errors),
                "server_rss_mb": {"first": rss[0] if rss else None, "last": rss[-1] if rss else None,
                                  "max": max(rss) if rss else None},
                "server_fds": {"first": fds[0] if fds else None, "last": fds[-1] if fds else None,
                               "max": max(fds) if fds else None},
                "samples": self.samples}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trials", type=int, default=500)
    p.add_argument("--pollers", type=int, default=4, help="status clients (each from its own loopback address)")
    p.add_argument("--poll-hz", type=float, default=0.0, help="each poller's rate (0: back to back)")
    p.add_argument("--estop-every-s", type=float, default=2.0, help="mean time between random e-stops [s]")
    p.add_argument("--ahead", type=int, default=3, help="trials kept queued ahead")
    p.add_argument("--sample-s", type=float, default=10.0, help="RSS/descriptor sampling period [s]")
    p.add_argument("--max-wall-s", type=float, default=3600.0, help="give up after this long [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--url", help="a running server (default: start one)")
    p.add_argument("--token", default=TOKEN)
    p.add_argument("--json", type=Path, help="also write the report here")
    args = p.parse_args()

    proc = None
    tmp = tempfile.TemporaryDirectory(prefix="prednav-soak-")
    url = args.url
    if url is None:
        port = _free_port()
        env = {**os.environ, "PREDNAV_TOKEN": args.token}
        env.pop("PREDNAV_HOME", None)
        proc = subprocess.Popen([sys.executable, "-m", "stack.cli", "serve", "--home", str(Path(tmp.name) / "home"),
                                 "--port", str(port), "--viser-port", str(_free_port())], env=env,
                                stdout=subprocess.DEVNULL, stderr=(Path(tmp.name) / "server.log").open("wb"))
        url = f"http://127.0.0.1:{port}"
    try:
        _wait(lambda: httpx.get(f"{url}/api/health", timeout=2).json()["worker"]["ready"], 120, "the server")
        report = Soak(url, args.token, proc.pid if proc else None, args).run()
    finally:
        if proc is not None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
        tmp.cleanup()
    text = json.dumps(report, indent=2)
    sys.stdout.write(text + "\n")
    if args.json:
        args.json.write_text(text + "\n")
    return 1 if report["lost"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
