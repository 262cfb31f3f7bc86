"""The e-stop under 20 status clients (issue 22): a real ``prednav serve``, a trial driving at up to
3 m/s in real time, 20 unpaced status pollers (each from its own loopback address, as 20 machines
would be). The e-stop must succeed and be acknowledged by the brake tick while the flood goes on,
the flood must be rate-limited (429), and the simulated car must come to rest within the braking
distance of the speed it had at the brake tick: v^2 / (2 a_brake) plus one tick at v. Latencies
are printed (docs/reliability.md has the figures), not asserted."""

from __future__ import annotations

import json
import math
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from fault_helpers import AUTH, LiveServer
from netwait import wait_for

from server.settings import Settings
from stack.core.config import SingleTrackConfig

GRAVITY = 9.81
TICK_S = 0.02  # the 50 Hz tracking tick: the latch is read at the next one
POLLERS = 20


@pytest.fixture
def srv(tmp_path: Path) -> Iterator[LiveServer]:
    server = LiveServer(tmp_path / "home").start()
    yield server
    server.close()


class Flood:
    """``n`` threads that GET /api/status back to back, each from 127.0.0.(2 + i)."""

    def __init__(self, url: str, n: int) -> None:
        self.url, self.n = url, n
        self.codes: Counter[int] = Counter()
        self.sent = [0] * n  # requests per client
        self.t0 = self.t1 = 0.0
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._poll, args=(i,), daemon=True) for i in range(n)]

    def _poll(self, i: int) -> None:
        transport = httpx.HTTPTransport(local_address=f"127.0.0.{2 + i}")
        with httpx.Client(base_url=self.url, timeout=10, transport=transport) as c:
            while not self._stop.is_set():
                self.sent[i] += 1
                try:
                    self.codes[c.get("/api/status").status_code] += 1
                except httpx.HTTPError:
                    self.codes[0] += 1

    def over_the_limit(self, rate_per_s: float) -> bool:
        """Whether some client sent more than the token bucket lets through (bursts of two
        seconds' worth, then ``rate_per_s``): then it must have been refused."""
        return max(self.sent) > rate_per_s * (2.0 + (self.t1 - self.t0))

    def __enter__(self) -> Flood:
        self.t0 = time.monotonic()
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(10)
        self.t1 = time.monotonic()


def _poses(srv: LiveServer, trial_id: int) -> list[list[float]]:
    """The trial's 50 Hz rows ``[t, x, y, yaw, v, delta, cmd_speed, cmd_steer, brake]`` (docs/log_format.md)."""
    records = [json.loads(line) for line in srv.client.get(f"/api/trials/{trial_id}/log").text.splitlines()]
    return [row for rec in records if rec["kind"] == "poses" for row in rec["rows"]]


def test_estop_under_a_status_flood_is_acknowledged_and_the_car_stops_within_its_braking_distance(
        srv: LiveServer) -> None:
    tid = srv.post_trial(world="straight:1", timeout_s=60.0, realtime=True, v_max=3.0)
    with Flood(srv.url, POLLERS) as flood:
        moving: dict[str, Any] = wait_for(
            lambda: (s := srv.status())["trial_id"] == tid and (s.get("speed_mps") or 0) > 1.5 and s, 60,
            "the car above 1.5 m/s", 0.05)
        time.sleep(0.5)  # the flood is on
        t0 = time.perf_counter()
        r = srv.client.post("/api/estop", headers=AUTH)
        answer_ms = (time.perf_counter() - t0) * 1e3
        time.sleep(1.5)  # the car brakes to rest meanwhile, the flood still on
    body = r.json()
    assert r.status_code == 200, r.text
    assert body["engaged"] and body["persisted"] and body["acknowledged"] and body["braking"], body
    assert body["trial_id"] == tid and body["detail"] is None, body
    assert flood.codes[200] > 0, flood.codes  # not shut out
    # limited: a client over the rate got 429s (on a busy machine the pollers, threads of this
    # process, may not reach the rate at all; the limit itself: tests/server/test_status_limit.py)
    rate = Settings.from_env(srv.env).status_rate_per_s
    assert flood.codes[429] > 0 or not flood.over_the_limit(rate), (flood.codes, flood.sent)
    assert srv.client.post(f"/api/trials/{tid}/abort", headers=AUTH).status_code == 200
    srv.wait_done(tid)
    assert srv.client.post("/api/estop/clear", headers=AUTH).status_code == 200

    rows = _poses(srv, tid)
    start = max(i for i, row in enumerate(rows) if row[8] == 0) + 1  # the brake tick: every row after it brakes
    assert 0 < start < len(rows), "no braking run after the e-stop"
    v0 = rows[start][4]
    rest = next((i for i in range(start, len(rows)) if abs(rows[i][4]) < 0.01), None)
    assert rest is not None, f"the car did not come to rest (last speed {rows[-1][4]:.3f} m/s)"
    travelled = sum(math.dist(rows[i][1:3], rows[i + 1][1:3]) for i in range(start, rest))
    st = SingleTrackConfig()
    a_brake = min(st.mu * GRAVITY, st.brake_decel_max)
    bound = v0 ** 2 / (2 * a_brake) + v0 * TICK_S
    print(f"\ne-stop under {POLLERS} status pollers: answered in {answer_ms:.1f} ms (client side), brake tick "
          f"{body['latency_ms']} ms after the request reached the server; status answers {dict(flood.codes)}; "
          f"speed at the brake tick {v0:.2f} m/s (status said {moving['speed_mps']} m/s earlier), at rest after "
          f"{rows[rest][0] - rows[start][0]:.2f} s and {travelled:.3f} m (bound v^2/2a + v*tick: {bound:.3f} m, "
          f"a_brake {a_brake:.1f} m/s^2)")
    assert v0 > 1.0, f"the e-stop came while the car was slow ({v0:.2f} m/s): the check says little"
    assert travelled <= bound + 1e-3, f"{travelled:.3f} m travelled under the brake, bound {bound:.3f} m"
