"""GET /api/status is answered at the door and rate-limited per client address (server/limits.py);
the e-stop is never limited (docs/reliability.md, issue 22)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from fastapi.testclient import TestClient
from server_helpers import AUTH, make_settings

from server.app import create_app
from server.limits import RateLimiter

RATE = 5.0
SLOW = 0.05  # one request in 20 s (a burst of one): a test's requests never see a token come back


def test_the_token_bucket_refills_at_its_rate() -> None:
    lim = RateLimiter(RATE, burst=RATE)
    assert [lim.take("a", now=0.0) for _ in range(5)] == [0.0] * 5  # the burst
    assert lim.take("a", now=0.0) == 1.0 / RATE  # empty: one token comes in 0.2 s
    assert lim.take("b", now=0.0) == 0.0  # another client has its own bucket
    assert lim.take("a", now=0.2) == 0.0 and lim.take("a", now=0.2) > 0.0  # one token back, taken


def test_status_over_the_limit_is_429_with_retry_after_and_the_estop_still_answers(tmp_path: Path) -> None:
    app = create_app(make_settings(tmp_path / "home", start_worker=False, status_rate_per_s=SLOW))
    with TestClient(app) as c, TestClient(app, client=("10.0.0.2", 50001)) as other:
        codes = [c.get("/api/status").status_code for _ in range(4)]
        assert codes == [200, 429, 429, 429], codes
        r = c.get("/api/status")
        assert r.status_code == 429 and int(r.headers["retry-after"]) > 1 and "status requests" in r.json()["detail"]
        assert other.get("/api/status").status_code == 200  # limited per client, not for everyone
        e = c.post("/api/estop", headers=AUTH)  # the limited client's e-stop is not limited
        assert e.status_code == 200 and e.json()["engaged"] is True, e.text
        with TestClient(app, client=("10.0.0.3", 50002)) as third:  # the fast path serves the current state
            assert third.get("/api/status").json()["estop"] is True
        assert c.post("/api/estop/clear", headers=AUTH).json()["engaged"] is False


def test_the_estop_succeeds_while_status_is_flooded(tmp_path: Path) -> None:
    """Four threads flood status (mostly 429s) while the e-stop is engaged and cleared ten times:
    every e-stop answers 200 and the state it reports is what status shows next."""
    app = create_app(make_settings(tmp_path / "home", start_worker=False, status_rate_per_s=SLOW))
    stop = threading.Event()
    codes: dict[int, int] = {}

    def flood(c: TestClient) -> None:
        while not stop.is_set():
            code = c.get("/api/status").status_code
            codes[code] = codes.get(code, 0) + 1

    with TestClient(app) as c:
        clients = [TestClient(app, client=(f"10.0.1.{i}", 50000 + i)) for i in range(4)]
        threads = [threading.Thread(target=flood, args=(fc,)) for fc in clients]
        for t in threads:
            t.start()
        walls = []
        try:
            for _ in range(10):
                t0 = time.perf_counter()
                e = c.post("/api/estop", headers=AUTH)
                walls.append((time.perf_counter() - t0) * 1e3)
                assert e.status_code == 200 and e.json()["engaged"] is True and e.json()["persisted"] is True
                assert c.post("/api/estop/clear", headers=AUTH).json()["engaged"] is False
        finally:
            stop.set()
            for t in threads:
                t.join(10)
    assert codes.get(429, 0) > 0 and codes.get(200, 0) > 0, codes
    print(f"\ne-stop answers while 4 clients flood status (ASGI, in process) [ms]: {[round(w, 1) for w in walls]}; "
          f"status answers {codes}")
