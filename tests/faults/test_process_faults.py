"""Process faults against a real server on 127.0.0.1 (``prednav serve --home``): kill -9 of the
server and of the worker, SIGSTOP of the worker while it drives and in a trial's set-up (the hang
watchdog) and SIGTERM with a queue.
Each ends with no committed row lost, no trial left ``running`` and the e-stop latch as the
operator last set it (fault_helpers.check_invariants); docs/reliability.md states the promises."""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fault_helpers import (
    AUTH,
    BRAKE_BOUND_S,
    LONG,
    SHORT,
    LiveServer,
    alive,
    check_invariants,
    committed_rows,
    wait_for,
)

from stack.runtime.outcome import INTERRUPTED_MESSAGE


@pytest.fixture
def srv(tmp_path: Path) -> Iterator[LiveServer]:
    server = LiveServer(tmp_path / "home").start()
    yield server
    server.close()


def test_kill9_server_keeps_the_latch_and_holds_the_queue(srv: LiveServer) -> None:
    done = srv.wait_done(srv.post_trial(**SHORT))
    assert done["automatic_outcome"] not in (None, "error"), done
    e = srv.client.post("/api/estop", headers=AUTH).json()
    assert e["engaged"] and e["persisted"], e
    held = srv.post_trial(**SHORT)
    time.sleep(1.5)  # the supervisor looks at the queue every second: it must not start it
    assert srv.trial(held)["state"] == "queued" and srv.status()["queue_length"] == 1
    before = committed_rows(srv.home / "prednav.sqlite")
    worker = srv.worker()["pid"]

    srv.signal(signal.SIGKILL)
    assert srv.proc is not None
    srv.proc.wait(5)
    wait_for(lambda: not alive(worker), 10, "the orphaned worker to exit")
    srv.start()
    s = srv.status()
    assert s["estop"] is True, "a restart after a crash came up unlatched"
    time.sleep(1.5)
    assert srv.trial(held)["state"] == "queued", "the held trial ran without an operator clear"
    check_invariants(srv.home / "prednav.sqlite", before, estop=True, api_estop=srv.status()["estop"])

    # the operator's clear is stored too: it releases the queue, and a crash after it stays clear
    assert srv.client.post("/api/estop/clear", headers=AUTH).json()["engaged"] is False
    assert srv.wait_done(held)["automatic_outcome"] not in (None, "error")
    before = committed_rows(srv.home / "prednav.sqlite")
    srv.signal(signal.SIGKILL)
    srv.proc.wait(5)
    srv.start()
    check_invariants(srv.home / "prednav.sqlite", before, estop=False, api_estop=srv.status()["estop"])


def test_kill9_worker_ends_its_trial_as_error_and_keeps_the_latch(srv: LiveServer) -> None:
    srv.wait_done(srv.post_trial(**SHORT))  # a committed row the fault must not touch
    tid = srv.post_trial(**LONG)
    srv.wait_running(tid, 0.5)
    assert srv.client.post("/api/estop", headers=AUTH).json()["acknowledged"] is True
    queued = srv.post_trial(**SHORT)
    before = committed_rows(srv.home / "prednav.sqlite")
    w = srv.worker()
    srv_proc_worker = w["pid"]
    os.kill(srv_proc_worker, signal.SIGKILL)
    t = srv.wait_done(tid, 15)
    assert t["automatic_outcome"] == "error" and "worker process died" in t["message"], t
    new = wait_for(lambda: (x := srv.worker())["ready"] and x["pid"] != srv_proc_worker and x, 60, "a new worker")
    assert new["restarts"] == w["restarts"] + 1 and new["last_fault"]["kind"] == "died"
    time.sleep(1.5)
    assert srv.trial(queued)["state"] == "queued", "the e-stop latch was lost with the worker"
    check_invariants(srv.home / "prednav.sqlite", before, estop=True, api_estop=srv.status()["estop"])


def test_sigstop_worker_is_detected_killed_and_its_trial_ends_as_error(srv: LiveServer) -> None:
    tid = srv.post_trial(**LONG)
    srv.wait_running(tid, 1.0)
    before = committed_rows(srv.home / "prednav.sqlite")
    w = srv.worker()
    pid = w["pid"]
    t0 = time.time()
    os.kill(pid, signal.SIGSTOP)
    try:
        r = srv.client.put("/api/v_max", json={"v_max": 1.0}, headers=AUTH)  # while it is hung
        assert r.status_code in (503, 409), r.text
        assert "ended" not in r.json()["detail"] or r.status_code == 409, r.text  # never "the trial ended" as 200
        wait_for(lambda: not alive(pid), 5, "the hung worker killed")
        health = wait_for(lambda: (h := srv.client.get("/api/health").json())["worker"]["last_fault"] and h, 5,
                          "the fault in /api/health")
        fault = health["worker"]["last_fault"]
        assert fault["kind"] == "hung" and fault["pid"] == pid and "sent nothing" in fault["detail"], health
        assert fault["phase"] == "driving" and "hang timeout 0.4 s" in fault["detail"], fault  # not the set-up bound
        kill_after_s = fault["at"] - t0
        print(f"SIGSTOP -> worker killed (the simulated car stopped) after {kill_after_s * 1e3:.0f} ms "
              f"(silent {fault['silent_s']:.3f} s)")
        assert kill_after_s < 2 * BRAKE_BOUND_S, f"hang detected only after {kill_after_s:.2f} s"
        t = srv.wait_done(tid, 10)
        assert t["automatic_outcome"] == "error" and "declared hung" in t["message"], t
        r = srv.client.post(f"/api/trials/{tid}/abort", headers=AUTH)
        assert r.status_code == 409 and "already ended" in r.json()["detail"], r.text
        e = srv.client.post("/api/estop", headers=AUTH).json()
        assert e["engaged"] and e["persisted"], e
        new = wait_for(lambda: (x := srv.worker())["ready"] and x["pid"] != pid and x, 60, "a new worker")
        assert new["hangs"] == 1 and new["hung"] is False and new["restarts"] == w["restarts"] + 1
    finally:
        if alive(pid):
            os.kill(pid, signal.SIGCONT)
    check_invariants(srv.home / "prednav.sqlite", before, estop=True, api_estop=srv.status()["estop"])


SETUP_BOUND_S = 3.0  # PREDNAV_WORKER_SETUP_TIMEOUT_S here (5 s by default): a shorter test
SLOW_SETUP = {"world": "csail@2", "prediction": "zero-shot", "timeout_s": 60.0, "realtime": True}  # set-up ~0.5-1.5 s


@pytest.fixture
def srv_setup(tmp_path: Path) -> Iterator[LiveServer]:
    server = LiveServer(tmp_path / "home", env={"PREDNAV_WORKER_SETUP_TIMEOUT_S": str(SETUP_BOUND_S)}).start()
    yield server
    server.close()


def stop_a_trial_early(srv: LiveServer) -> tuple[dict[str, Any], dict[str, Any], float]:
    """SIGSTOP the worker as soon as a slow-to-set-up trial is dispatched; (the fault, the trial, when
    it was stopped), once a new worker is ready."""
    pid = srv.worker()["pid"]
    tid = srv.post_trial(**SLOW_SETUP)
    wait_for(lambda: srv.status()["trial_id"] == tid, 30, f"trial {tid} dispatched", 0.01)
    t0 = time.time()
    os.kill(pid, signal.SIGSTOP)
    try:
        wait_for(lambda: not alive(pid), SETUP_BOUND_S + 10, "the stopped worker killed")
        fault = wait_for(lambda: (f := srv.worker()["last_fault"]) and f["pid"] == pid and f, 10,
                         "the fault in /api/health")
    finally:
        if alive(pid):
            os.kill(pid, signal.SIGCONT)
    t = srv.wait_done(tid, 20)
    assert t["automatic_outcome"] == "error" and "declared hung" in t["message"], t
    wait_for(lambda: (x := srv.worker())["ready"] and x["pid"] != pid, 90, "a new worker")
    return fault, t, t0


def test_sigstop_in_a_trials_set_up_is_caught_at_the_set_up_bound(srv_setup: LiveServer) -> None:
    """Between a trial's dispatch and its loop's first tick (the car at rest) the worker may be silent
    for the set-up bound, no longer: stopped there, it is killed at that bound and its trial ends as
    ``error`` saying the car had not moved. The stop must land in set-up (a map world and a learned
    model make it last); an attempt whose stop landed after the first tick is repeated."""
    srv = srv_setup
    before = committed_rows(srv.home / "prednav.sqlite")
    for attempt in range(3):
        fault, t, t0 = stop_a_trial_early(srv)
        if fault["phase"] == "setup":
            break
        print(f"attempt {attempt + 1}: the stop landed after the first tick ({fault['phase']}); once more")
    else:
        pytest.fail("no stop landed in a trial's set-up in 3 attempts")
    kill_after_s = fault["at"] - t0
    print(f"SIGSTOP in set-up -> worker killed after {kill_after_s * 1e3:.0f} ms (silent {fault['silent_s']:.3f} s, "
          f"set-up bound {SETUP_BOUND_S:g} s)")
    assert fault["silent_s"] > SETUP_BOUND_S, fault  # the set-up bound applied, not the 0.4 s hang timeout
    assert "the car had not moved" in t["message"] and "set-up timeout" in fault["detail"], (t, fault)
    assert kill_after_s < SETUP_BOUND_S + BRAKE_BOUND_S, f"set-up hang detected only after {kill_after_s:.2f} s"
    check_invariants(srv.home / "prednav.sqlite", before, estop=False, api_estop=srv.status()["estop"])


def test_sigterm_interrupts_the_running_trial_and_keeps_the_queue(srv: LiveServer) -> None:
    tid = srv.post_trial(**LONG)
    srv.wait_running(tid, 0.5)
    queued = [srv.post_trial(**SHORT) for _ in range(2)]
    before = committed_rows(srv.home / "prednav.sqlite")
    srv.signal(signal.SIGTERM)
    assert srv.proc is not None
    # uvicorn shuts down gracefully, then re-raises the signal it caught (so -SIGTERM, not 0)
    assert srv.proc.wait(20) in (0, -signal.SIGTERM)
    assert "Application shutdown complete" in srv.log.read_text()
    rows = committed_rows(srv.home / "prednav.sqlite")
    assert rows[tid][:2] == ("done", "interrupted") and "shut down" in rows[tid][2], rows[tid]
    for q in queued:
        assert rows[q][0] == "queued" and rows[q][4] is None, f"queued trial {q} was started: {rows[q]}"
    check_invariants(srv.home / "prednav.sqlite", before, estop=False, api_estop=None)

    srv.start()  # the queue runs on at the next start, each trial once
    t = srv.trial(tid)  # the record, its metrics and its log say the same: interrupted, not "aborted by request"
    assert (t["reason"], t["metrics"]["outcome"], t["message"]) == ("interrupted", "interrupted", INTERRUPTED_MESSAGE)
    last = json.loads(srv.client.get(f"/api/trials/{tid}/log").text.splitlines()[-1])
    assert (last["kind"], last["outcome"], last["reason"]) == ("result", "interrupted", "interrupted"), last
    for q in queued:
        t = srv.wait_done(q)
        assert t["automatic_outcome"] not in (None, "error", "interrupted"), t
    check_invariants(srv.home / "prednav.sqlite", committed_rows(srv.home / "prednav.sqlite"), estop=False,
                     api_estop=srv.status()["estop"])
