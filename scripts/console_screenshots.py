"""Screenshots of the operator console (docs/img/console_*.png) from a running ``prednav serve``.

    PREDNAV_TOKEN=... .venv/bin/python scripts/console_screenshots.py --url http://127.0.0.1:8000

It starts one real-time trial (the mission ``l_turn_3mps``) to show the live page (at 1440x900,
and at 1024x768 as a tablet would), engages and clears the e-stop once in it (markers on the
timeline), waits for it to end for the trial page, and shows the newest experiment (launch one
first for a filled summary). Screenshots are of the viewport (what is above the fold).
Debian's /usr/bin/chromium through Playwright, as the browser tests.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from pathlib import Path

import httpx
from playwright.sync_api import sync_playwright

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]
log = logging.getLogger("console_screenshots")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--url", default="http://127.0.0.1:8000")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "docs" / "img")
    ap.add_argument("--mission", default="l_turn_3mps")
    args = ap.parse_args()
    token = os.environ["PREDNAV_TOKEN"]
    auth = {"Authorization": f"Bearer {token}"}
    api = httpx.Client(base_url=args.url, timeout=30)
    args.out.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        ctx = browser.new_context(viewport={"width": 1440, "height": 900})
        ctx.add_init_script(f"sessionStorage.setItem('prednav.token', {token!r})")
        ctx.add_init_script("localStorage.setItem('prednav.viewer', 'on')")  # the 3D view drawing, for the picture
        page = ctx.new_page()

        def shot(route: str, name: str, wait_s: float = 2.5, full: bool = True) -> None:
            page.goto(f"{args.url}/#/{route}")
            page.wait_for_timeout(int(wait_s * 1000))
            page.screenshot(path=str(args.out / name), full_page=full)
            log.info("wrote %s", args.out / name)

        shot("run", "console_run.png")
        trial = api.post("/api/trials", json={"mission": args.mission, "realtime": True}, headers=auth).json()
        page.goto(f"{args.url}/#/live")
        page.wait_for_selector(f"#runstate:has-text('running #{trial['id']}')", timeout=120_000)
        page.wait_for_timeout(2500)
        page.keyboard.press("Escape")  # an e-stop and its clear: two markers on the timeline
        page.wait_for_timeout(800)
        api.post("/api/estop/clear", headers=auth)
        page.wait_for_timeout(2500)
        page.screenshot(path=str(args.out / "console_live.png"))
        tab = browser.new_context(viewport={"width": 1024, "height": 768}, has_touch=True)
        tab.add_init_script(f"sessionStorage.setItem('prednav.token', {token!r})")
        tab.add_init_script("localStorage.setItem('prednav.viewer', 'on')")
        tab_page = tab.new_page()
        tab_page.goto(f"{args.url}/#/live")
        tab_page.wait_for_timeout(3000)
        tab_page.screenshot(path=str(args.out / "console_live_1024x768.png"))
        log.info("wrote the live page at 1440x900 and 1024x768")
        tab.close()
        while api.get(f"/api/trials/{trial['id']}").json()["state"] != "done":
            time.sleep(0.5)
        shot(f"trials/{trial['id']}", "console_trial.png", 3.5)
        shot("history", "console_history.png")
        exps = api.get("/api/experiments?limit=1").json()
        if exps:
            shot(f"experiments/{exps[0]['id']}", "console_experiments.png")
        else:
            shot("experiments", "console_experiments.png")
        tablet = browser.new_context(viewport={"width": 820, "height": 1180}, device_scale_factor=1, has_touch=True)
        tablet.add_init_script(f"sessionStorage.setItem('prednav.token', {token!r})")
        page = tablet.new_page()
        shot("run", "console_tablet_run.png")
        browser.close()


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    main()
