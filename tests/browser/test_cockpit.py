"""The console as a field operator's cockpit, in a real Chromium against a real server: the e-stop
is never behind a dialog and keeps trying until the server has it, a wrong token is refused when
entered, a lost connection shows within a second, the log's events reach the trial page, live
plots survive page changes, custom poses work on any map, History filters by a part of a name and
refuses contradictory ranges, a large experiment asks first and aborted trials stay out of its
rates, and the E-STOP keeps its place. Each test reproduces a defect the console had before."""

from __future__ import annotations

import json
import math
import re
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from console_helpers import AUTH, TOKEN, Server, wait_for

WRONG = "definitely-not-the-token"


def _context(browser: Any, token: str | None, **kw: Any) -> Any:
    kw.setdefault("viewport", {"width": 1366, "height": 900})
    ctx = browser.new_context(**kw)
    if token is not None:
        ctx.add_init_script(f"sessionStorage.setItem('prednav.token', {token!r})")
    ctx.set_default_timeout(15_000)
    return ctx


@contextmanager
def _page(browser: Any, token: str | None, **kw: Any) -> Iterator[Any]:
    """A page in a browser context of its own (its own storage: the token, or none), closed after."""
    ctx = _context(browser, token, **kw)
    try:
        yield ctx.new_page()
    finally:
        ctx.close()


def _moving(server: Server, **body: Any) -> dict[str, Any]:
    """A real-time trial, once the car is moving."""
    t = server.trial(**{"world": "l_turn:3", "v_max": 1.0, "realtime": True, "timeout_s": 90, **body})
    wait_for(lambda: (s := server.api.get("/api/status").json())["trial_id"] == t["id"] and (s["speed_mps"] or 0) > 0.3,
             60, "the trial moving")
    return t


def _estop(server: Server) -> bool:
    return bool(server.api.get("/api/status").json()["estop"])


def test_a_wrong_token_is_refused_when_entered_and_never_shown_as_set(browser: Any, server: Server) -> None:
    server.idle()
    with _page(browser, None) as page:
        page.goto(f"{server.url}/#/run")
        page.locator("#token-dialog").wait_for(state="visible")
        page.fill("#token-input", WRONG)
        page.click("#token-ok")
        page.locator("#token-reason").filter(has_text="refused this token (401)").wait_for()
        assert page.locator("#token-dialog").is_visible()  # still asking
        assert page.evaluate("sessionStorage.getItem('prednav.token')") is None
        assert "✓" not in page.inner_text("#token-btn")
        page.fill("#token-input", TOKEN)
        page.click("#token-ok")
        page.locator("#token-btn[data-state=ok]").filter(has_text="Token ✓").wait_for()
        assert page.evaluate("sessionStorage.getItem('prednav.token')") == TOKEN


def test_a_stored_wrong_token_is_found_at_start_up(browser: Any, server: Server) -> None:
    server.idle()
    with _page(browser, WRONG) as page:
        page.goto(f"{server.url}/#/history")
        page.locator("#banner").filter(has_text="stored API token was refused").wait_for()
        assert page.locator("#token-btn").get_attribute("data-state") == "unset"


def test_estop_with_a_refused_token_says_not_delivered_and_goes_out_once_the_token_is_right(
        browser: Any, server: Server) -> None:
    _moving(server)
    try:
        with _page(browser, TOKEN) as page:
            page.goto(f"{server.url}/#/live")
            page.locator("#token-btn[data-state=ok]").wait_for()
            page.evaluate(f"sessionStorage.setItem('prednav.token', {WRONG!r})")  # e.g. the server's token rotated
            page.click("#estop")
            fail = page.locator("#estop-fail")
            fail.wait_for(state="visible")
            assert "refused the token (401" in page.inner_text("#estop-fail-why")
            assert _estop(server) is False
            page.fill("#estop-fail-token", TOKEN)
            page.press("#estop-fail-token", "Enter")
            wait_for(lambda: _estop(server), 3, "the e-stop engaged")
            fail.wait_for(state="hidden")
            wait_for(lambda: (server.api.get("/api/status").json()["speed_mps"] or 0) < 0.05, 20, "the car stopped")
    finally:
        server.idle()


def test_estop_without_a_token_is_never_behind_the_token_dialog_on_a_tablet(browser: Any, server: Server) -> None:
    _moving(server)
    try:
        with _page(browser, None, viewport={"width": 820, "height": 1180}, has_touch=True, is_mobile=True) as page:
            page.goto(f"{server.url}/#/live")
            page.locator("#token-dialog").wait_for(state="visible")  # asks for the token at start
            page.tap("#estop")  # a tablet has no Esc: the button must take the tap with the dialog open
            page.locator("#estop-fail").wait_for(state="visible")
            assert "no API token" in page.inner_text("#estop-fail-why")
            assert not page.locator("#token-dialog").is_visible()  # the e-stop's own field replaced it
            page.fill("#estop-fail-token", TOKEN)
            page.tap("#estop-fail-send")
            wait_for(lambda: _estop(server), 3, "the e-stop engaged")
            page.locator("#estop-fail").wait_for(state="hidden")
    finally:
        server.idle()


def test_estop_keeps_trying_while_the_server_does_not_answer(browser: Any, server: Server) -> None:
    _moving(server)
    try:
        with _page(browser, TOKEN) as page:
            page.goto(f"{server.url}/#/live")
            page.locator("#token-btn[data-state=ok]").wait_for()
            page.route("**/api/estop", lambda route: route.abort("connectionrefused"))  # the network drops it
            page.keyboard.press("Escape")
            page.locator("#estop-fail").wait_for(state="visible")
            assert "did not answer" in page.inner_text("#estop-fail-why")
            page.locator("#estop-fail-tries").filter(has_text=re.compile(r"^[3-9]\d* tries")).wait_for(timeout=5_000)
            assert _estop(server) is False
            page.unroute("**/api/estop")  # (a request the route still holds is given up after 2 s and re-sent)
            page.locator("#estop-fail").wait_for(state="hidden", timeout=6_000)
            assert _estop(server) is True
    finally:
        server.idle()


@pytest.fixture
def own_server(tmp_path: Path, browser: Any) -> Iterator[Server]:
    """A server of this test's own, to be stopped and killed."""
    srv = Server(tmp_path)
    yield srv
    if srv.proc.poll() is None:
        srv.proc.send_signal(signal.SIGCONT)
    srv.stop()


def test_connection_lost_shows_within_a_second_and_greys_out_stale_values(browser: Any, own_server: Server) -> None:
    srv = own_server
    with _page(browser, TOKEN) as page:
        for attempt in range(3):  # a loaded machine may end a trial before the page is up (a worker declared hung)
            t = _moving(srv)
            page.goto(f"{srv.url}/#/live")
            try:
                shown = f"running #{t['id']}"
                wait_for(lambda shown=shown: shown in page.inner_text("#runstate"), 30, "the page showing the trial")
                break
            except AssertionError:
                done = srv.api.get(f"/api/trials/{t['id']}").json()
                print(f"attempt {attempt + 1}: header {page.inner_text('#runstate')!r}, trial {done['state']} "
                      f"{done['outcome']} ({done['message'][:120]})")
                if done["state"] != "done":
                    raise
        else:
            pytest.fail("no trial stayed running while the page loaded, in 3 attempts")
        assert page.locator("#conn-lost").is_hidden()
        srv.proc.send_signal(signal.SIGSTOP)  # a frozen server: the socket stays open, the stream goes silent
        t0 = time.monotonic()
        page.locator("#conn-lost").wait_for(state="visible", timeout=5_000)
        silent_s = time.monotonic() - t0
        assert silent_s < 2.0 + 1.0, silent_s  # 2 s without a message (the stream pings every 0.5 s)
        assert page.locator("#runstate").get_attribute("data-state") == "lost"
        assert "CONNECTION LOST" in page.inner_text("#runstate") and "0.46 m/s" not in page.inner_text("#runstate")
        assert page.evaluate("document.body.classList.contains('stale')")
        srv.proc.send_signal(signal.SIGCONT)
        page.locator("#conn-lost").wait_for(state="hidden", timeout=10_000)  # reconnected
        closed_at: list[float] = []
        page.on("websocket", lambda ws: ws.on("close", lambda _: closed_at.append(time.monotonic()))
                if ws.url.endswith("/api/stream") else None)
        page.reload()  # a stream socket the test watches
        page.locator("#runstate[data-state=running]").wait_for()
        t0 = time.monotonic()
        srv.proc.send_signal(signal.SIGTERM)  # shut down: the server closes the stream
        page.locator("#conn-lost").wait_for(state="visible", timeout=5_000)
        shown = time.monotonic()
        assert closed_at, "the stream did not close"
        print(f"connection lost shown {silent_s:.2f} s after the server froze; after SIGTERM the stream closed in "
              f"{closed_at[0] - t0:.2f} s and the bar showed {shown - closed_at[0]:.2f} s later")
        assert shown - closed_at[0] <= 1.0
        srv.proc.wait(20)


def test_estops_reach_the_log_and_the_trial_page_shows_every_event(page: Any, server: Server) -> None:
    t = _moving(server)
    page.goto(f"{server.url}/#/live")
    page.locator("#runstate").filter(has_text=f"running #{t['id']}").wait_for()
    assert server.api.put("/api/v_max", json={"v_max": 1.5}, headers=AUTH).status_code == 200
    time.sleep(1.0)
    for _ in range(2):  # two e-stops, each cleared
        page.keyboard.press("Escape")
        wait_for(lambda: _estop(server), 3, "engaged")
        page.locator("#estop-clear:not([disabled])").click()
        wait_for(lambda: not _estop(server), 3, "cleared")
        time.sleep(0.5)
    # the Live page marked them as they happened: two e-stops, two clears and the v_max change
    wait_for(lambda: int(page.get_attribute("#speed-plot", "data-markers") or 0) >= 5, 5, "five live markers")
    server.api.post(f"/api/trials/{t['id']}/abort", headers=AUTH)
    server.wait_done(t["id"], 30)
    log = [json.loads(x) for x in server.api.get(f"/api/trials/{t['id']}/log").text.splitlines() if x.strip()]
    whats = [r["what"] for r in log if r["kind"] == "event"]
    assert whats.count("estop") == 2 and whats.count("estop_clear") == 2 and "v_max" in whats, whats
    page.goto(f"{server.url}/#/trials/{t['id']}")
    page.locator("#log-note").filter(has_text="pose samples").wait_for(timeout=20_000)
    assert page.locator("#event-table tr[data-what=estop]").count() == 2
    assert page.locator("#event-table tr[data-what=estop_clear]").count() == 2
    assert "1.5 m/s" in page.locator("#event-table tr[data-what=v_max]").inner_text()
    assert page.locator("#event-table tr[data-what=outcome]").count() == 1
    assert int(page.get_attribute("#trial-speed", "data-markers")) == len(whats)
    assert page.get_attribute("#trial-speed", "data-vmax") == "1,1.5"  # the limit as it was, not the spec's only
    page.locator("#event-table tr[data-what=estop]").first.click()  # the scrubber follows the timeline
    first = next(r["t"] for r in log if r["kind"] == "event" and r["what"] == "estop")
    assert abs(float(page.input_value("#scrubber")) - first) < 1e-6
    assert page.inner_text("#scrub-time").startswith(f"t = {first:.2f} s")


def test_the_live_plot_survives_a_page_change_and_a_reload(page: Any, server: Server) -> None:
    t = _moving(server)
    page.goto(f"{server.url}/#/live")
    page.locator("#runstate").filter(has_text=f"running #{t['id']}").wait_for()
    wait_for(lambda: int(page.get_attribute("#speed-plot", "data-points") or 0) >= 5, 10, "points")
    page.click("#nav a[data-page=history]")
    page.locator("#trials-table").wait_for()
    time.sleep(1.0)
    page.click("#nav a[data-page=live]")
    page.locator("#speed-plot").wait_for()
    assert float(page.get_attribute("#speed-plot", "data-x-min")) < 1.0  # from the start of the trial, not now
    page.reload()
    wait_for(lambda: int(page.get_attribute("#speed-plot", "data-points") or 0) >= 50, 10, "refilled from the log")
    assert float(page.get_attribute("#speed-plot", "data-x-min")) < 0.1
    server.idle()


def test_reversing_shows_below_zero_on_the_trial_page(page: Any, server: Server, tmp_path: Path) -> None:
    done = server.wait_done(server.trial(mission="short", realtime=False)["id"])
    records = [json.loads(x) for x in server.api.get(f"/api/trials/{done['id']}/log").text.splitlines() if x.strip()]
    rows = [row for r in records if r["kind"] == "poses" for row in r["rows"]]
    assert min(row[4] for row in rows) >= 0  # this drive did not reverse; a recovery manoeuvre would:
    from server.history import History
    from stack.runtime.missions import MissionWorld, TrialSpec
    from stack.runtime.provenance import TrialProvenance
    for r in records:  # the same log with a backing-up stretch (speed -0.59 m/s) in its second half
        if r["kind"] == "poses":
            for row in r["rows"]:
                if row[0] > 0.5 * rows[-1][0]:
                    row[4] = -0.59
    log = tmp_path / "reversing.jsonl"
    log.write_text("".join(json.dumps(r) + "\n" for r in records))
    summary = {**done["metrics"], "outcome": "success", "log_path": str(log)}
    spec = TrialSpec(world=MissionWorld(generator="straight", seed=1), v_max=2.0, timeout_s=5.0)
    from datetime import UTC, datetime
    tid = History(server.home).record_trial(spec, summary, TrialProvenance.of(spec), started_at=datetime.now(UTC))
    page.goto(f"{server.url}/#/trials/{tid}")
    page.locator("#log-note").filter(has_text="pose samples").wait_for(timeout=20_000)
    assert float(page.get_attribute("#trial-speed", "data-y-min")) <= -0.59


def test_custom_start_and_goal_start_on_a_map_whatever_the_digits(page: Any, server: Server) -> None:
    info = server.api.get("/api/worlds/building_31@1").json()
    page.goto(f"{server.url}/#/run")
    page.select_option("#world-kind", "map")
    page.select_option("#map", "building_31")
    page.fill("#world-seed", "1")
    page.locator("#world-note").filter(has_text=f"start ({info['start'][0]:.2f}, {info['start'][1]:.2f})").wait_for()
    page.check("#custom-poses")
    goal = (round(info["goal"][0] + 0.02, 2), round(info["goal"][1] - 0.03, 2))  # not on a 0.05 grid
    page.fill("#goal-x", str(goal[0]))
    page.fill("#goal-y", str(goal[1]))
    page.click("#start-btn")
    page.wait_for_url(re.compile(r"#/live$"))
    t = server.api.get("/api/trials", params={"limit": 1}).json()["items"][0]
    assert t["world"] == "building_31@1"
    assert tuple(t["config"]["world"]["goal"]) == pytest.approx(goal)
    assert t["config"]["world"]["start"][0] == pytest.approx(info["start"][0], abs=0.006)
    assert page.evaluate("window.scrollY") == 0  # Start lands on Live at its top
    server.idle()


def test_history_matches_a_part_of_the_world_name_refuses_contradictory_ranges_and_sorts_every_column(
        page: Any, server: Server) -> None:
    for v in (2.0, 3.0):
        server.wait_done(server.trial(world="straight:3", v_max=v, realtime=False, timeout_s=3)["id"])
    page.goto(f"{server.url}/#/history")
    page.fill("#f-world", "straight")  # "straight:3" is the label
    page.click("#filters button[type=submit]")
    page.locator("#trials-table[data-query*='world_contains=straight']").wait_for()  # the filtered answer drew
    page.locator("#page-info").filter(has_text=re.compile(r"of [1-9]")).wait_for()
    texts = page.evaluate("[...document.querySelectorAll('#trials-table tbody tr[data-id]')].map((r) => r.innerText)")
    assert len(texts) >= 2 and all("straight:" in t for t in texts), texts  # read at once: the list refreshes
    before = page.inner_text("#trials-table")
    page.fill("#f-vmin", "4")
    page.fill("#f-vmax", "2")
    page.click("#filters button[type=submit]")
    assert "cannot both hold" in page.inner_text("#filter-error")
    assert page.inner_text("#trials-table") == before  # nothing changed
    page.fill("#f-vmin", "")
    page.fill("#f-vmax", "")
    page.click("#filters button[type=submit]")
    for key in ("time_to_goal_s", "max_speed_mps", "state", "reason"):
        page.click(f"#trials-table th[data-sort={key}]")
        page.locator(f"#trials-table th[data-sort={key}]").filter(has_text="▲").wait_for()
    page.click("#trials-table th[data-sort=max_speed_mps]")  # ascending, then once more: descending
    page.locator("#trials-table th[data-sort=max_speed_mps]").filter(has_text="▲").wait_for()
    page.click("#trials-table th[data-sort=max_speed_mps]")
    page.locator("#trials-table th[data-sort=max_speed_mps]").filter(has_text="▼").wait_for()
    listed = server.api.get("/api/trials", params={"world_contains": "straight", "sort": "-max_speed_mps",
                                                   "limit": 25}).json()["items"]
    shown = "[...document.querySelectorAll('#trials-table tbody tr[data-id]')].map((r) => +r.dataset.id)"
    wait_for(lambda: page.evaluate(shown) == [x["id"] for x in listed], 5, "the page's order the server's")


def test_a_large_experiment_asks_first_and_aborted_trials_stay_out_of_its_rates(page: Any, server: Server) -> None:
    page.set_viewport_size({"width": 1440, "height": 900})  # a laptop: the summary was cut off there
    page.goto(f"{server.url}/#/experiments")
    page.select_option("#exp-file", "tiny")
    page.fill("#exp-trials", "150")
    page.locator("#exp-total[data-n='300']").filter(has_text="ETA").wait_for()
    before = server.api.get("/api/experiments").json()
    asked: list[str] = []
    page.once("dialog", lambda d: (asked.append(d.message), d.dismiss()))
    page.click("#exp-launch")
    page.locator("#banner").filter(has_text="not launched").wait_for()
    assert asked and "300 trials" in asked[0]
    assert server.api.get("/api/experiments").json() == before  # nothing queued
    page.once("dialog", lambda d: d.accept())
    page.click("#exp-launch")
    page.wait_for_url(re.compile(r"#/experiments/\d+$"))
    page.click("#exp-abort")
    page.locator("#exp-state").filter(has_text="aborted").wait_for()
    e = server.api.get(f"/api/experiments/{page.url.rsplit('/', 1)[1]}").json()
    ran = e["progress"]["done"] - e["progress"]["not_run"]
    assert e["progress"]["not_run"] > 250 and sum(c["not_run"] for c in e["cells"]) == e["progress"]["not_run"]
    assert sum(c["n"] for c in e["cells"]) == ran  # rates over the trials that ran only
    shown = ("[...document.querySelectorAll('#summary-table td[data-key=not_run]')]"
             ".reduce((a, td) => a + +td.innerText, 0)")
    wait_for(lambda: page.evaluate(shown) == e["progress"]["not_run"], 5, "the page's not-run counts the server's")
    assert "not run" in page.inner_text(".progress")
    fits = page.evaluate("""() => { const t = document.getElementById('summary-table'), box = t.parentElement;
        return t.getBoundingClientRect().right <= document.documentElement.clientWidth + 1
            && box.scrollWidth <= box.clientWidth + 1; }""")
    assert fits, "the summary table is cut off at 1440 px"
    server.idle()


@pytest.mark.parametrize("width", [1440, 1024, 820])
def test_the_estop_keeps_its_place_when_clear_appears(browser: Any, server: Server, width: int) -> None:
    server.idle()
    with _page(browser, TOKEN, viewport={"width": width, "height": 900}) as page:
        page.goto(f"{server.url}/#/live")
        page.locator("#token-btn[data-state=ok]").wait_for()
        box = page.locator("#estop").bounding_box()
        page.keyboard.press("Escape")
        page.locator("#estop-clear:not([disabled])").wait_for()
        page.locator("#estop:not(.pressed)").wait_for()  # the press's brief scale(0.97) is over
        assert page.locator("#estop").bounding_box() == box
        page.click("#estop-clear")
        wait_for(lambda: not _estop(server), 3, "cleared")


def test_on_a_tablet_the_map_and_3d_view_start_above_the_fold(browser: Any, server: Server) -> None:
    _moving(server)
    try:
        with _page(browser, TOKEN, viewport={"width": 1024, "height": 768}) as page:
            page.goto(f"{server.url}/#/live")
            page.locator("#live-map").wait_for()
            for sel in ("#live-map", "#viewer", "#speed-plot", "#live-stats"):
                top = page.locator(sel).bounding_box()["y"]
                assert top < 768, f"{sel} starts at {top:.0f} px, below the fold"
            assert "purple: latest plan" in page.inner_text("#page")  # not blue, the reference route's colour
            page.locator("#viewer-toggle").click()  # show it (paused by default without a GPU), then resize it
            page.locator("#viser-frame").wait_for()
            box = page.locator(".viewer-box")
            assert box.evaluate("(e) => getComputedStyle(e).resize") == "vertical"
            box.evaluate("(e) => { e.style.height = '220px'; }")  # what dragging its corner does
            assert abs(page.locator("#viser-frame").bounding_box()["height"] - 220) <= 2
    finally:
        server.idle()


def test_the_map_zooms_about_the_pointer_pans_by_dragging_and_clicks_stay_true(page: Any, server: Server) -> None:
    page.goto(f"{server.url}/#/run")
    page.select_option("#world-kind", "map")
    page.select_option("#map", "building_31")
    page.locator("#world-note").filter(has_text="building_31").wait_for()
    canvas = page.locator("#preview")
    box = canvas.bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2

    def goal_after_click(x: float, y: float) -> tuple[float, float]:
        page.mouse.click(x, y)  # a click on a map preview places the goal (custom poses)
        return float(page.input_value("#goal-x")), float(page.input_value("#goal-y"))

    at_fit = goal_after_click(cx, cy)
    step_fit = goal_after_click(cx + 40, cy)[0] - at_fit[0]
    page.mouse.move(cx, cy)
    page.mouse.wheel(0, -600)  # zoom in about the pointer
    wait_for(lambda: float(canvas.get_attribute("data-zoom") or 1) > 2, 5, "zoomed in")
    zoom = float(canvas.get_attribute("data-zoom"))
    assert goal_after_click(cx, cy) == pytest.approx(at_fit, abs=0.06)  # the point under the pointer stayed
    assert goal_after_click(cx + 40, cy)[0] - at_fit[0] == pytest.approx(step_fit / zoom, abs=0.06)
    before_drag = (page.input_value("#goal-x"), page.input_value("#goal-y"))
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 25, cy, steps=3)
    page.mouse.move(cx + 50, cy, steps=3)
    page.mouse.up()  # a drag pans (and places nothing)
    assert (page.input_value("#goal-x"), page.input_value("#goal-y")) == before_drag
    assert goal_after_click(cx + 50, cy) == pytest.approx(at_fit, abs=0.06)  # the point moved with the map
    page.mouse.dblclick(cx, cy)
    wait_for(lambda: canvas.get_attribute("data-zoom") == "1.00", 5, "the whole map again")


def test_a_drag_begun_right_after_a_click_pans_and_places_nothing(page: Any, server: Server) -> None:
    """Chromium runs input before timers: a press can arrive before the last release's timer."""
    page.goto(f"{server.url}/#/run")
    page.select_option("#world-kind", "map")
    page.select_option("#map", "building_31")
    page.locator("#world-note").filter(has_text="building_31").wait_for()
    box = page.locator("#preview").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.wheel(0, -600)  # zoomed in, so a drag pans
    wait_for(lambda: float(page.locator("#preview").get_attribute("data-zoom") or 1) > 2, 5, "zoomed in")
    placed = page.evaluate(
        """async ([x, y]) => {
          const c = document.querySelector("#preview");
          const ev = (type, px, buttons) => {
            const init = { clientX: px, clientY: y, buttons, bubbles: true, pointerId: 1, isPrimary: true };
            c.dispatchEvent(type === "click" ? new MouseEvent(type, init) : new PointerEvent(type, init));
          };
          ev("pointerdown", x, 1); ev("pointerup", x, 0); ev("click", x, 0);  // a click places the goal
          const first = [document.querySelector("#goal-x").value, document.querySelector("#goal-y").value];
          ev("pointerdown", x, 1);  // the next press, before the click's timer has run
          await new Promise((r) => setTimeout(r, 0));
          for (const dx of [10, 20, 40]) ev("pointermove", x + dx, 1);
          ev("pointerup", x + 40, 0); ev("click", x + 40, 0);  // a drag: pans, places nothing
          return [first, [document.querySelector("#goal-x").value, document.querySelector("#goal-y").value]];
        }""",
        [cx, cy],
    )
    first, after_drag = placed
    assert after_drag == first, "the drag placed a goal"
    page.mouse.click(cx + 40, cy)  # the map moved 40 px with the drag: the first point is under it now
    moved = (float(page.input_value("#goal-x")), float(page.input_value("#goal-y")))
    assert moved == pytest.approx((float(first[0]), float(first[1])), abs=0.06)


def test_a_replay_in_one_browser_leaves_every_other_browsers_3d_view_live(browser: Any, server: Server) -> None:
    server.idle()
    done = server.trial(world="straight:3", v_max=1.0, timeout_s=2.0)["id"]
    server.wait_done(done)
    # the live trial first: two pages drawing WebGL on the CPU starve a trial that starts after them
    live_id = _moving(server)["id"]
    ctxs = [_context(browser, TOKEN, viewport={"width": 1440, "height": 900}) for _ in range(2)]
    try:
        pages = []
        for ctx in ctxs:
            ctx.add_init_script("localStorage.setItem('prednav.viewer', 'on')")  # drawing, though without a GPU
            page = ctx.new_page()
            page.goto(f"{server.url}/#/live")
            page.locator("#viser-frame").wait_for()
            pages.append(page)
        a, b = pages
        keys = [p.evaluate("sessionStorage.getItem('prednav.view')") for p in pages]
        assert keys[0] != keys[1]

        def view(k: str) -> dict[str, Any]:
            return dict(server.api.get("/api/viewer", params={"view": k}).json())

        wait_for(lambda: all(view(k)["view_clients"] == 1 for k in keys), 60, "each page's own 3D view connected")
        a.goto(f"{server.url}/#/trials/{done}")
        a.locator("#replay-here").click()
        a.locator(f"#viewer-badge[data-mode=replay]:has-text('REPLAY #{done}')").wait_for()
        a.frame_locator("#viser-frame").get_by_text(f"REPLAY trial {done}").first.wait_for(state="attached",
                                                                                           timeout=30_000)
        b.wait_for_timeout(2500)  # more than one of b's badge polls
        assert b.locator("#viewer-badge").get_attribute("data-mode") == "live"
        b.frame_locator("#viser-frame").get_by_text(f"LIVE trial {live_id}").first.wait_for(state="attached",
                                                                                            timeout=30_000)
        assert view(keys[0])["mode"] == "replay" and view(keys[1])["mode"] == "live"
        a.locator("#viewer-live").click()
        a.locator("#viewer-badge[data-mode=live]").wait_for()
        a.frame_locator("#viser-frame").get_by_text(f"LIVE trial {live_id}").first.wait_for(state="attached",
                                                                                            timeout=30_000)
        assert view(keys[0])["mode"] == "live"
    finally:
        for ctx in ctxs:
            ctx.close()
        server.idle()


def test_a_drag_on_the_live_map_sends_a_goal_with_the_heading_dragged(page: Any, server: Server) -> None:
    t = _moving(server)
    page.goto(f"{server.url}/#/live")
    canvas = page.locator("#live-map")
    wait_for(lambda: canvas.evaluate("(c) => Boolean(c.mapView && c.mapView.geom)"), 20, "the live map drawn")
    goal = server.api.get("/api/status").json()["goal"]  # a valid goal: the trial's own
    page.check("#click-goal")
    box = canvas.bounding_box()
    u, v = canvas.evaluate("(c, g) => c.mapView.toPixel(g[0], g[1])", goal)
    x0, y0 = box["x"] + u, box["y"] + v
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x0, y0 - 20, steps=3)  # up the screen: +y in the world, a heading of +90 deg
    page.mouse.move(x0, y0 - 60, steps=3)
    page.mouse.up()
    s = wait_for(lambda: (s := server.api.get("/api/status").json())["goal_yaw"] is not None and s, 10,
                 "the goal's heading in the status")
    assert s["trial_id"] == t["id"] and s["goal_yaw"] == pytest.approx(math.pi / 2, abs=0.05)
    assert s["goal"] == pytest.approx(goal, abs=0.1)
    page.locator("#banner").filter(has_text="heading 90 deg").wait_for()
    box = canvas.bounding_box()  # the banner moved it down, and the observed map has grown
    u, v = canvas.evaluate("(c, g) => c.mapView.toPixel(g[0], g[1])", goal)
    page.mouse.click(box["x"] + u, box["y"] + v)  # a click: a position without a heading
    wait_for(lambda: server.api.get("/api/status").json()["goal_yaw"] is None, 10, "a goal without a heading")
    server.idle()


def test_the_live_columns_resize_by_dragging_the_splitter_and_keep_their_width(page: Any, server: Server) -> None:
    page.goto(f"{server.url}/#/live")
    split, canvas = page.locator("#live-split"), page.locator("#live-map")
    left = page.locator(".cols.live > .stack").first
    split.wait_for()
    cols = page.locator(".cols.live").bounding_box()
    w0, map0 = left.bounding_box()["width"], canvas.bounding_box()["width"]
    box = split.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + 100)
    page.mouse.down()
    page.mouse.move(cols["x"] + 0.3 * cols["width"], box["y"] + 100, steps=5)
    page.mouse.up()
    assert left.bounding_box()["width"] == pytest.approx(0.3 * cols["width"], abs=0.02 * cols["width"])
    assert left.bounding_box()["width"] < w0 - 50
    wait_for(lambda: canvas.bounding_box()["width"] > map0 + 50, 5, "the map wider in the wider column")
    page.reload()
    split.wait_for()
    assert left.bounding_box()["width"] == pytest.approx(0.3 * cols["width"], abs=0.02 * cols["width"])
    split.dblclick()
    assert left.bounding_box()["width"] == pytest.approx(w0, abs=2)


def test_the_embedded_3d_view_draws_in_a_renderer_process_of_its_own(browser: Any, server: Server) -> None:
    """Its WebGL (on a CPU here) held the e-stop page's thread for seconds when both shared a process."""
    with _page(browser, TOKEN) as page:
        page.context.add_init_script("localStorage.setItem('prednav.viewer', 'on')")
        page.goto(f"{server.url}/#/live")
        src = page.locator("#viser-frame").get_attribute("src")
        assert src and src.startswith("http://")
        cdp = browser.new_browser_cdp_session()

        def frame_targets() -> list[dict[str, Any]]:
            return [t for t in cdp.send("Target.getTargets")["targetInfos"] if t["type"] == "iframe"]

        iframes = wait_for(frame_targets, 20, "the 3D view as an out-of-process frame")
        assert any(t["url"].split("?")[0] == src.split("?")[0] for t in iframes), iframes
        cdp.detach()


def test_history_draws_the_latest_filter_even_when_an_older_answer_comes_last(page: Any, server: Server) -> None:
    """A loaded server answered the page's first (unfiltered) list after the filtered one, and the
    table showed every trial under the filter "straight"."""
    server.wait_done(server.trial(world="straight:3", v_max=2.0, realtime=False, timeout_s=3)["id"])
    server.wait_done(server.trial(world="l_turn:3", v_max=2.0, realtime=False, timeout_s=3)["id"])
    held: list[Any] = []

    def slow_first(route: Any) -> None:
        if "world_contains" not in route.request.url and not held:
            held.append(route)  # answered below, after the filtered list
        else:
            route.continue_()

    page.route(re.compile(r".*/api/trials\?.*"), slow_first)
    page.goto(f"{server.url}/#/history")
    wait_for(lambda: page.wait_for_timeout(50) or held, 10, "the first list request held back")  # (lets routes run)
    page.fill("#f-world", "straight")
    page.click("#filters button[type=submit]")
    page.locator("#page-info").filter(has_text=re.compile(r"of [1-9]")).wait_for()
    held[0].continue_()
    page.wait_for_timeout(1000)  # the old answer has arrived
    texts = page.evaluate("[...document.querySelectorAll('#trials-table tbody tr[data-id]')].map((r) => r.innerText)")
    assert texts and all("straight:" in t for t in texts), texts
    page.unroute(re.compile(r".*/api/trials\?.*"))
