"""The console's outcome and state lists come from the server (GET /api/vocabulary), in a real browser."""

from __future__ import annotations

from typing import Any

from console_helpers import Server

from server.tables import TrialState
from stack.runtime.outcome import Outcome


def test_history_filters_list_the_servers_outcomes_and_states(page: Any, server: Server) -> None:
    served = [t["name"] for t in server.api.get("/api/vocabulary").json()["outcomes"]]
    assert served == [o.value for o in Outcome]
    page.goto(f"{server.url}/#/history")
    page.locator("#f-outcome option[value='interrupted']").wait_for(state="attached")
    options = page.eval_on_selector_all("#f-outcome option", "os => os.map((o) => [o.value, o.title])")
    assert [value for value, _ in options] == ["", *served]
    assert all(title for value, title in options if value), options  # each outcome carries its description
    states = page.eval_on_selector_all("#f-state option", "os => os.map((o) => o.value)")
    assert states == ["", *(s.value for s in TrialState)]
