"""The console's e-stop from a real click, with the viser 3D view embedded: how long from the press
to the request leaving the page and to the server's answer, and how late the page's event loop
runs, over ``--presses`` presses during a real-time trial. A figure, not a test (docs/reliability.md):

    python scripts/estop_click_bench.py [--presses 20] [--page live] [--viewer on|paused] [--json FILE]

Starts its own ``prednav serve`` (temporary data dir, free ports) and Debian's Chromium through
Playwright, with WebGL on SwiftShader as the browser tests use it (a CPU renders the 3D view here:
the worst case for the page). Each press is a real mouse press on the header's E-STOP; the page
records the press's event time, when the POST left and when the answer came (``data-*`` of the
button). The server's answer waits for the brake's acknowledgement, so "press -> answer" bounds
"press -> at the server" from above. Event-loop lag: a 50 ms timer's lateness, sampled all along.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from playwright.sync_api import sync_playwright

sys.path.insert(0, str(Path(__file__).resolve().parent))  # scripts/ is not a package
from bench_server import free_port, wait  # noqa: E402

TOKEN = "estop-click-bench-token-0123"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
LAG_PROBE = """
window.__lag = [];
let last = performance.now();
setInterval(() => { const now = performance.now(); window.__lag.push(now - last - 50); last = now; }, 50);
"""


def pct(xs: list[float]) -> dict[str, float]:
    a = np.asarray(xs, dtype=float)
    return {"n": int(a.size), "p50": round(float(np.percentile(a, 50)), 1),
            "p95": round(float(np.percentile(a, 95)), 1), "max": round(float(a.max()), 1),
            "mean": round(float(a.mean()), 1)}


def run(presses: int, page_name: str, viewer: str) -> dict[str, Any]:
    home = Path(tempfile.mkdtemp(prefix="prednav-estop-click-"))
    port, viser = free_port(), free_port()
    env = {**os.environ, "PREDNAV_TOKEN": TOKEN, "PREDNAV_VISER_PORT": str(viser)}
    env.pop("PREDNAV_HOME", None)
    proc = subprocess.Popen([sys.executable, "-m", "stack.cli", "serve", "--home", str(home / "home"), "--port",
                             str(port)], env=env, stdout=subprocess.DEVNULL, stderr=(home / "server.log").open("ab"))
    url = f"http://127.0.0.1:{port}"
    api = httpx.Client(base_url=url, timeout=10)
    try:
        wait(lambda: api.get("/api/health").json()["worker"]["ready"], 120, "the server")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS, headless=True)
            ctx = browser.new_context(viewport={"width": 1440, "height": 900})
            ctx.add_init_script(f"sessionStorage.setItem('prednav.token', {TOKEN!r})")
            ctx.add_init_script(LAG_PROBE)
            ctx.add_init_script(f"localStorage.setItem('prednav.viewer', {viewer!r})")
            page = ctx.new_page()
            page.set_default_timeout(30_000)
            trial = api.post("/api/trials", json={"world": "l_turn:3", "v_max": 1.0, "realtime": True,
                                                  "timeout_s": 600}, headers=AUTH).json()
            page.goto(f"{url}/#/{page_name}")
            page.wait_for_selector(f"#runstate:has-text('running #{trial['id']}')")
            page.wait_for_timeout(3000)  # the 3D view loaded and drawing
            embedded = page.locator("#viser-frame").count() > 0
            # an out-of-process iframe is a target of its own: the 3D view draws in another renderer
            targets = browser.new_browser_cdp_session().send("Target.getTargets")["targetInfos"]
            isolated = any(t["type"] == "iframe" for t in targets)
            drawing = embedded and page.get_attribute("#viewer", "data-mode") == "on"
            page.evaluate("window.__lag = []")
            to_send, to_answer = [], []
            box = page.locator("#estop").bounding_box()
            assert box is not None
            for i in range(presses):
                page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
                page.mouse.down()
                page.mouse.up()
                page.wait_for_function(f"document.getElementById('estop').dataset.delivered === '{i + 1}'")
                d = page.evaluate("({...document.getElementById('estop').dataset})")
                to_send.append(float(d["pressToSendMs"]))
                to_answer.append(float(d["pressToAnswerMs"]))
                api.post("/api/estop/clear", headers=AUTH)
                page.wait_for_timeout(400)
            lag = page.evaluate("window.__lag")
            browser.close()
        api.post(f"/api/trials/{trial['id']}/abort", headers=AUTH)
        return {"page": page_name, "viewer_embedded": embedded, "viewer_drawing": drawing,
                "viewer_own_process": isolated, "presses": presses,
                "press_to_send_ms": pct(to_send), "press_to_answer_ms": pct(to_answer),
                "event_loop_lag_ms": pct(lag), "cpus": os.cpu_count()}
    finally:
        api.close()
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--presses", type=int, default=20, help="e-stop presses (each cleared 0.4 s later)")
    ap.add_argument("--page", default="live", choices=["live", "history"],
                    help="the page pressed on: live embeds the 3D view, history does not")
    ap.add_argument("--viewer", default="on", choices=["on", "paused"],
                    help="the embedded 3D view drawing, or paused (the console's button; paused by default "
                    "where the browser has no GPU)")
    ap.add_argument("--json", type=Path, help="also write the figures to this file")
    args = ap.parse_args()
    out = run(args.presses, args.page, args.viewer)
    sys.stdout.write(json.dumps(out, indent=2) + "\n")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
