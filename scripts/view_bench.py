"""Real-time factor of the loop with and without the 3D view: ``python scripts/view_bench.py``.

The same trials (world, seed, prediction, v_max) run as fast as the CPU allows (pace 0) through
the full server twice: once with no view (the worker sends only status and maps), once with the
viser view and one websocket client attached (the tests' protocol client, tests/server/viser_client.py),
so the worker also sends ``scene``/``view`` events and the view decodes, draws and streams every
layer. The real-time factor of a trial is simulated time / wall time of its loop (its metrics'
``realtime_factor``).
"""

from __future__ import annotations

import argparse
import json
import logging
import socket
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

TOKEN = "view-bench-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait(cond: Any, timeout_s: float) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.1)
    raise TimeoutError("view bench: timed out")


def run_mode(view: bool, trials: list[dict[str, Any]]) -> list[dict[str, float]]:
    """Run ``trials`` (POST /api/trials bodies) one after the other; per trial: rtf, duration, wall."""
    from fastapi.testclient import TestClient

    from server.app import create_app
    from server.settings import Settings

    home = Path(tempfile.mkdtemp(prefix="prednav-viewbench-"))
    app = create_app(Settings(home=home, token=TOKEN, start_viewer=view, viser_port=_free_port()))
    out = []
    with TestClient(app) as client:
        _wait(lambda: client.get("/api/health").json()["worker"]["ready"], 120)
        probe = None
        if view:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "server"))
            from viser_client import ViserClient  # the tests' viser protocol client

            probe = ViserClient(app.state.viewer.port)
        try:
            for body in trials:
                tid = client.post("/api/trials", json={**body, "realtime": False}, headers=AUTH).json()["id"]
                t = _wait(lambda tid=tid: (r := client.get(f"/api/trials/{tid}").json())["state"] == "done" and r, 600)
                m = t["metrics"] or {}
                cycle = (m.get("stage_latency_ms") or {}).get("plan_cycle") or {}
                out.append({"rtf": m["realtime_factor"], "duration_s": m["duration_s"],
                            "plan_cycle_p50_ms": cycle.get("p50"), "outcome": t["automatic_outcome"]})
                log.info("view %s: trial %d %s, %.1f s sim, rtf %.2f", "on" if view else "off", tid,
                         out[-1]["outcome"], m["duration_s"], out[-1]["rtf"])
            if probe is not None:
                out.append({"client_messages": float(len(probe.snapshot()))})
        finally:
            if probe is not None:
                probe.close()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="l_turn:10000")
    ap.add_argument("--prediction", default="oracle")
    ap.add_argument("--v-max", type=float, default=3.0)
    ap.add_argument("--timeout", type=float, default=20.0, help="simulated time limit per trial [s]")
    ap.add_argument("--trials", type=int, default=3, help="trials per mode (seeds 0..N-1)")
    ap.add_argument("--json", type=Path, help="write the results here")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("httpx").setLevel(logging.WARNING)
    trials = [{"world": args.world, "prediction": args.prediction, "v_max": args.v_max, "timeout_s": args.timeout,
               "seed": seed} for seed in range(args.trials)]
    result: dict[str, Any] = {"trials": trials}
    for mode, view in (("without_view", False), ("with_view", True)):
        rows = run_mode(view, trials)
        rtfs = [r["rtf"] for r in rows if "rtf" in r]
        result[mode] = {"rtf_median": statistics.median(rtfs), "rtf": rtfs, "rows": rows}
    summary = {m: round(result[m]["rtf_median"], 2) for m in ("without_view", "with_view")}
    sys.stdout.write(json.dumps({"realtime_factor_median": summary}) + "\n")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
