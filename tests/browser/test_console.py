"""The operator console in a real browser against a real server: start a trial from the page and
watch it end, find it in History, e-stop a running trial with the Esc key, record an operator
outcome, and see a bad v_max refused with the server's message."""

from __future__ import annotations

import re
from typing import Any

from console_helpers import AUTH, TOKEN, Server, wait_for

from stack.runtime.outcome import Outcome

TERMINAL = tuple(o.value for o in Outcome if o is not Outcome.INTERRUPTED)  # what a trial the console ran can end as


def test_start_a_trial_from_the_page_watch_it_end_and_find_it_in_history(browser: Any, server: Server) -> None:
    server.idle()
    context = browser.new_context(viewport={"width": 1366, "height": 900})  # no token yet: the page asks once
    context.set_default_timeout(15_000)
    page = context.new_page()
    try:
        page.goto(f"{server.url}/#/run")
        page.locator("#token-dialog").wait_for(state="visible")
        page.fill("#token-input", TOKEN)
        page.click("#token-ok")
        assert page.evaluate("sessionStorage.getItem('prednav.token')") == TOKEN
        page.select_option("#generator", "straight")
        page.fill("#world-seed", "3")
        page.fill("#vmax", "3")
        page.uncheck("#realtime")  # as fast as the CPU allows
        page.locator("#world-note").filter(has_text="straight:3").wait_for()
        page.click("#start-btn")
        page.wait_for_url(re.compile(r"#/live$"))
        ended = page.locator("#live-ended[data-outcome]")
        ended.wait_for(timeout=60_000)
        trial_id = int(ended.get_attribute("data-trial"))
        assert ended.get_attribute("data-outcome") in TERMINAL
        t = server.api.get(f"/api/trials/{trial_id}").json()
        assert (t["world"], t["v_max"], t["realtime"], t["state"]) == ("straight:3", 3.0, False, "done")

        page.click("#nav a[data-page=history]")
        row = page.locator(f"#trials-table tr[data-id='{trial_id}']")
        row.wait_for()
        assert t["outcome"] in row.inner_text()
        page.select_option("#f-outcome", t["outcome"])
        page.click("#filters button[type=submit]")
        page.locator(f"#trials-table[data-query*='outcome={t['outcome']}']").wait_for()  # the filtered answer drew
        assert page.locator(f"#trials-table tr[data-id='{trial_id}']").count() == 1
        row = page.locator(f"#trials-table tr[data-id='{trial_id}']")
        row.click()
        page.wait_for_url(re.compile(rf"#/trials/{trial_id}$"))
        page.locator("#log-note").filter(has_text="pose samples").wait_for(timeout=20_000)
    finally:
        context.close()


def test_escape_engages_the_estop_on_a_running_trial(page: Any, server: Server) -> None:
    t = server.trial(world="straight:3", v_max=3.0, realtime=True, timeout_s=30)
    wait_for(lambda: (s := server.api.get("/api/status").json())["trial_id"] == t["id"] and (s["speed_mps"] or 0) > 0.3,
             60, "the trial moving")
    page.goto(f"{server.url}/#/history")
    page.locator("#runstate").filter(has_text=f"running #{t['id']}").wait_for()
    page.focus("#f-world")  # even while typing in a field
    page.keyboard.press("Escape")
    page.locator("#runstate").filter(has_text="E-STOP ENGAGED").wait_for(timeout=5_000)
    assert server.api.get("/api/status").json()["estop"] is True
    wait_for(lambda: (server.api.get("/api/status").json()["speed_mps"] or 0) < 0.05, 20, "the car stopped")
    page.click("#nav a[data-page=live]")
    page.click("#live-abort")
    assert server.wait_done(t["id"], 30)["outcome"] == "aborted"
    page.click("#estop-clear")
    page.locator("#estop-clear").wait_for(state="hidden")
    wait_for(lambda: server.api.get("/api/status").json()["estop"] is False, 5, "the e-stop cleared")


def test_record_an_operator_outcome_with_notes(page: Any, server: Server) -> None:
    t = server.wait_done(server.trial(mission="short", realtime=False)["id"])
    page.goto(f"{server.url}/#/trials/{t['id']}")
    page.select_option("#operator-outcome", "collision")
    page.fill("#notes", "clipped the left wall at the end")
    page.click("#save-outcome")
    page.locator("#outcome-saved").filter(has_text="saved: collision (operator)").wait_for()
    got = server.api.get(f"/api/trials/{t['id']}").json()
    assert (got["operator_outcome"], got["outcome"], got["notes"]) == ("collision", "collision",
                                                                        "clipped the left wall at the end")
    assert got["automatic_outcome"] == t["automatic_outcome"]


def test_a_bad_v_max_is_refused_with_the_servers_message(page: Any, server: Server) -> None:
    before = server.api.get("/api/trials").json()["total"]
    page.goto(f"{server.url}/#/run")
    page.locator("#world-note").filter(has_text="straight:3").wait_for()
    page.fill("#vmax", "7")  # above the ceiling (6 m/s); the slider stops there, the box does not
    page.click("#start-btn")
    banner = page.locator("#banner .banner-item:not(.info)").first
    banner.wait_for()
    assert re.search(r"POST /api/trials failed \(422\): v_max must be in \(0, 6\] m/s", banner.inner_text())
    assert page.url.endswith("#/run")
    assert server.api.get("/api/trials").json()["total"] == before
    page.click("#start-btn")  # the same refusal again: one banner, not a stack of them
    page.wait_for_timeout(500)
    assert page.locator("#banner .banner-item:not(.info)").filter(has_text="v_max must be in").count() == 1


def test_a_wrong_token_is_reported_and_nothing_changes(page: Any, server: Server) -> None:
    page.goto(f"{server.url}/#/run")
    page.locator("#token-btn[data-state=ok]").wait_for()  # the stored token was checked at start-up
    page.evaluate("sessionStorage.setItem('prednav.token', 'not-the-token')")  # then changed behind its back
    page.locator("#world-note").filter(has_text="straight:3").wait_for()
    page.click("#start-btn")
    page.locator("#banner").filter(has_text="failed (401): wrong bearer token").wait_for()
    assert server.api.get("/api/status", headers=AUTH).json()["queue_length"] == 0


def test_history_shows_why_a_trial_failed_and_counts_failures_by_reason(page: Any, server: Server) -> None:
    t = server.wait_done(server.trial(world="straight:1", realtime=False, timeout_s=0.5)["id"])
    assert t["reason"], t  # a timeout far from the goal: slow_timeout or stuck_timeout
    page.goto(f"{server.url}/#/history")
    row = page.locator(f"#trials-table tr[data-id='{t['id']}']")
    row.wait_for()
    assert row.locator("td.reason").inner_text() == t["reason"]
    assert row.locator("td.reason").get_attribute("title")  # the vocabulary's description
    listed = server.api.get("/api/trials", params={"limit": 25, "sort": "-id"}).json()["items"]
    expected = sum(1 for x in listed if x["reason"] == t["reason"])
    count = page.locator(f"#reason-counts .reason-count[data-reason='{t['reason']}']")
    count.wait_for()
    assert count.get_attribute("data-n") == str(expected) and count.inner_text() == f"{t['reason']} {expected}"
