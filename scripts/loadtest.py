"""Status load benchmark: GET /api/status latency under concurrent clients while a trial runs.

    python scripts/loadtest.py [--clients 20] [--requests 200] [--json FILE]

Starts its own ``prednav serve`` on a free loopback port with a temporary data dir (or uses
``--url`` and ``--token`` of a running server), starts a real-time trial, waits until it runs,
then lets ``--clients`` concurrent clients (one keep-alive connection each) send ``--requests``
sequential GETs each; prints p50/p95/p99/max [ms] and the trial's state as JSON. A figure, not a test: it
depends on the machine and its load.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # scripts/ is not a package
from bench_server import free_port as _free_port  # noqa: E402
from bench_server import wait as _wait  # noqa: E402

TOKEN = "loadtest-token-0000"


async def _httpx_client(url: str, n: int, out: list[float]) -> None:
    async with httpx.AsyncClient(base_url=url, timeout=10) as c:
        for _ in range(n):
            t0 = time.perf_counter()
            r = await c.get("/api/status")
            out.append(time.perf_counter() - t0)
            r.raise_for_status()


async def _raw_client(url: str, n: int, out: list[float]) -> None:
    """A keep-alive HTTP/1.1 client on a bare socket: little client CPU on a machine it shares."""
    host, port = url.removeprefix("http://").split(":")
    reader, writer = await asyncio.open_connection(host, int(port))
    request = f"GET /api/status HTTP/1.1\r\nHost: {host}\r\n\r\n".encode()
    try:
        for _ in range(n):
            t0 = time.perf_counter()
            writer.write(request)
            head = await reader.readuntil(b"\r\n\r\n")
            if not head.startswith(b"HTTP/1.1 200"):
                raise RuntimeError(f"GET /api/status: {head[:40]!r}")
            length = next(int(line.split(b":")[1]) for line in head.split(b"\r\n")
                          if line.lower().startswith(b"content-length:"))
            await reader.readexactly(length)
            out.append(time.perf_counter() - t0)
    finally:
        writer.close()


async def _load(url: str, clients: int, requests: int, kind: str) -> list[float]:
    out: list[float] = []
    client = _raw_client if kind == "raw" else _httpx_client
    await asyncio.gather(*(client(url, requests, out) for _ in range(clients)))
    return out


def run(url: str, token: str, clients: int, requests: int, world: str, kind: str) -> dict[str, Any]:
    auth = {"Authorization": f"Bearer {token}"}
    _wait(lambda: httpx.get(f"{url}/api/health").json()["worker"]["ready"], 90, "the worker")
    trial = httpx.post(f"{url}/api/trials", json={"world": world, "timeout_s": 120.0, "realtime": True},
                       headers=auth).json()["id"]
    _wait(lambda: (httpx.get(f"{url}/api/status").json().get("t_s") or 0) > 1.0, 90, "the trial to run")
    t0 = time.perf_counter()
    lat = np.array(asyncio.run(_load(url, clients, requests, kind))) * 1e3
    wall = time.perf_counter() - t0
    status = httpx.get(f"{url}/api/status").json()
    httpx.post(f"{url}/api/trials/{trial}/abort", headers=auth)
    return {"endpoint": "GET /api/status", "client": kind, "clients": clients, "requests": int(lat.size),
            "p50_ms": round(float(np.percentile(lat, 50)), 2), "p95_ms": round(float(np.percentile(lat, 95)), 2),
            "p99_ms": round(float(np.percentile(lat, 99)), 2), "max_ms": round(float(lat.max()), 2),
            "throughput_rps": round(lat.size / wall, 1), "trial_running": status["state"] == "running",
            "trial_t_s": status.get("t_s"), "cpus": os.cpu_count(), "load_avg_1min": round(os.getloadavg()[0], 2)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python scripts/loadtest.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--url", help="a running server (default: start one)")
    p.add_argument("--token", default=os.environ.get("PREDNAV_TOKEN", TOKEN))
    p.add_argument("--clients", type=int, default=20)
    p.add_argument("--requests", type=int, default=200, help="sequential requests per client")
    p.add_argument("--world", default="l_turn:1", help="the world of the trial that runs meanwhile")
    p.add_argument("--client", choices=["raw", "httpx"], default="raw",
                   help="raw: keep-alive HTTP/1.1 on a bare socket (light); httpx: httpx.AsyncClient (heavier)")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the result here")
    args = p.parse_args(argv)
    proc = None
    if args.url is None:
        port = _free_port()
        home = Path(tempfile.mkdtemp(prefix="prednav-loadtest-"))
        env = {**os.environ, "PREDNAV_HOME": str(home), "PREDNAV_TOKEN": args.token}
        proc = subprocess.Popen([sys.executable, "-m", "stack.cli", "serve", "--port", str(port)], env=env,
                                stdout=subprocess.DEVNULL, stderr=(home / "server.log").open("w"))
        args.url = f"http://127.0.0.1:{port}"
    try:
        result = run(args.url, args.token, args.clients, args.requests, args.world, args.client)
    finally:
        if proc is not None:
            proc.send_signal(signal.SIGINT)
            proc.wait(20)
    text = json.dumps(result, indent=2)
    if args.json:
        args.json.write_text(text + "\n")
    sys.stdout.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
