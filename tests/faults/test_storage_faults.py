"""Storage faults: a full disk during a trial (SQLite's SQLITE_FULL injected into every write of the
server's engine, as ``database or disk is full``; the worker and its log are real), and a corrupt
database at start (a real server process). The queue stays consistent: the trial whose result
could not be written is recorded with its real outcome once space returns, nothing is stuck
``running``, queued trials wait and then run once, and the latch is as the operator set it."""

from __future__ import annotations

import shutil
import sqlite3
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from fault_helpers import AUTH, SHORT, TOKEN, LiveServer, check_invariants, committed_rows, wait_for
from sqlalchemy import event

from server.app import create_app
from server.settings import Settings

WRITES = ("INSERT", "UPDATE", "DELETE")


class FullDisk:
    """Makes every write through ``engine`` fail as SQLite does on a full disk, while ``on``."""

    def __init__(self, engine: Any) -> None:
        self.on = threading.Event()
        self.refused = 0

        @event.listens_for(engine, "before_cursor_execute")
        def _full(conn: Any, cursor: Any, statement: str, *args: Any) -> None:
            if self.on.is_set() and statement.lstrip().upper().startswith(WRITES):
                self.refused += 1
                raise sqlite3.OperationalError("database or disk is full")


@pytest.fixture
def app_and_disk(tmp_path: Path) -> Iterator[tuple[TestClient, FullDisk, Path]]:
    settings = Settings(home=tmp_path / "home", token=TOKEN, storage_reserve_bytes=64 * 1024)
    app = create_app(settings)
    disk = FullDisk(app.state.engine)
    with TestClient(app) as client:
        wait_for(lambda: client.get("/api/health").json()["worker"]["ready"], 60, "worker ready")
        yield client, disk, settings.db_path


def test_full_disk_during_a_trial_holds_the_queue_and_records_the_result_when_space_returns(
        app_and_disk: tuple[TestClient, FullDisk, Path]) -> None:
    api, disk, db = app_and_disk
    first = api.post("/api/trials", json=SHORT, headers=AUTH).json()["id"]
    wait_for(lambda: api.get(f"/api/trials/{first}").json()["state"] == "done", 60, "the first trial")
    tid = api.post("/api/trials", json={**SHORT, "timeout_s": 3.0}, headers=AUTH).json()["id"]
    queued = [api.post("/api/trials", json=SHORT, headers=AUTH).json()["id"] for _ in range(3)]
    wait_for(lambda: api.get("/api/status").json()["trial_id"] == tid, 30, "the trial running")
    before = committed_rows(db)

    disk.on.set()  # the disk fills while the trial runs
    s = wait_for(lambda: (s := api.get("/api/status").json())["storage"]["unrecorded"] == [tid] and s, 60,
                 "the trial's end, not recorded")
    assert s["state"] == "idle" and s["accepting"] is False and "disk is full" in s["storage"]["error"], s
    assert api.get("/api/health").json()["status"] == "degraded"
    r = api.post("/api/trials", json=SHORT, headers=AUTH)
    assert r.status_code == 507 and "disk is full" in r.json()["detail"], (r.status_code, r.text)
    e = api.post("/api/estop", headers=AUTH).json()
    assert e["engaged"] and e["persisted"] is False and "not stored" in e["detail"], e
    r = api.post("/api/estop/clear", headers=AUTH)
    assert r.status_code == 507 and "stays engaged" in r.json()["detail"], r.text
    assert api.get("/api/status").json()["estop"] is True
    time.sleep(1.5)
    rows = committed_rows(db)
    assert all(rows[q][0] == "queued" for q in queued), "a queued trial started on a full disk"
    assert api.get(f"/api/trials/{tid}").json()["state"] == "running"  # as stored: the write is pending

    disk.on.clear()  # space returns: the result, then the latch, are written; the queue moves on
    t = wait_for(lambda: (t := api.get(f"/api/trials/{tid}").json())["state"] == "done" and t, 10,
                 "the result recorded after space returned")
    # its outcome is the worker's report (the real cause), not a stand-in for the failed write
    assert t["automatic_outcome"] not in (None, "interrupted") and "server stopped" not in t["message"], t["message"]
    assert t["metrics"] or t["automatic_outcome"] == "error", t
    s = wait_for(lambda: (s := api.get("/api/status").json())["storage"]["ok"] and s, 10, "storage healthy")
    assert s["storage"]["estop_stored"] and s["estop"] is True
    assert api.post("/api/estop/clear", headers=AUTH).json()["engaged"] is False
    for q in queued:
        wait_for(lambda q=q: api.get(f"/api/trials/{q}").json()["state"] == "done", 60, f"queued trial {q}")
    assert disk.refused > 0
    check_invariants(db, before, estop=False, api_estop=api.get("/api/status").json()["estop"])


def test_a_corrupt_database_at_start_is_refused_and_the_restored_file_keeps_rows_and_latch(tmp_path: Path) -> None:
    srv = LiveServer(tmp_path / "home").start()
    try:
        srv.wait_done(srv.post_trial(**SHORT))
        assert srv.client.post("/api/estop", headers=AUTH).json()["persisted"]
    finally:
        srv.stop()
    db = srv.home / "prednav.sqlite"
    before = committed_rows(db)
    backup = tmp_path / "backup.sqlite"
    shutil.copy(db, backup)
    with db.open("r+b") as f:  # a damaged header
        f.write(b"garbage, not SQLite")
    damaged = db.read_bytes()
    proc = srv.launch()
    try:
        code = proc.wait(60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("the server kept running on a corrupt database") from None
    assert code != 0 and db.read_bytes() == damaged, "the corrupt database was changed or re-created"

    shutil.copy(backup, db)
    srv.start()
    try:
        check_invariants(db, before, estop=True, api_estop=srv.status()["estop"])
    finally:
        srv.close()


def _fill(path: Path) -> int:
    """Write zeros to ``path`` until the filesystem refuses (ENOSPC); the bytes written."""
    n = 0
    with path.open("ab") as f:
        try:
            while True:
                f.write(b"\0" * 65536)
                f.flush()
                n += 65536
        except OSError:
            pass
    return n


@pytest.fixture
def tmpfs_home(tmp_path: Path) -> Iterator[Path]:
    """A 48 MiB tmpfs for the data dir (needs mount rights: root, or skipped with the reason)."""
    mnt = tmp_path / "tmpfs"
    mnt.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=48m", "tmpfs", str(mnt)], capture_output=True,
                         text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({res.stderr.strip() or res.returncode}); the injected "
                    "full-disk test above covers the queue")
    try:
        yield mnt / "home"
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_real_full_disk_holds_the_queue_records_the_trial_and_recovers(tmpfs_home: Path) -> None:
    srv = LiveServer(tmpfs_home).start()
    try:
        srv.wait_done(srv.post_trial(**SHORT))
        assert (tmpfs_home / ".reserve").stat().st_size == 4 * 1024 * 1024
        tid = srv.post_trial(world="straight:1", timeout_s=60.0, realtime=True)
        queued = [srv.post_trial(**SHORT) for _ in range(2)]
        srv.wait_running(tid, 0.5)
        before = committed_rows(tmpfs_home / "prednav.sqlite")
        filler = tmpfs_home.parent / "fill"
        assert _fill(filler) > 0
        r = srv.client.post(f"/api/trials/{tid}/abort", headers=AUTH)
        assert r.status_code in (200, 409), r.text  # 409: its log write already failed and ended it
        t = srv.wait_done(tid, 20)  # recorded on the full disk, with the reserve's room
        assert t["automatic_outcome"] in ("aborted", "error"), t
        if t["automatic_outcome"] == "error":
            assert "No space left" in t["message"] or "disk is full" in t["message"], t["message"]
        _fill(filler)  # whatever the reserve freed is taken again
        s = wait_for(lambda: (s := srv.status())["storage"]["ok"] is False and s, 10, "the storage fault shown")
        assert s["state"] == "idle" and s["accepting"] is False, s
        print(f"full disk: trial {tid} {t['automatic_outcome']} ({t['message'][:80]}); status: {s['storage']}")
        r = srv.client.post("/api/trials", json=SHORT, headers=AUTH)
        assert r.status_code in (201, 507) and r.headers["content-type"] == "application/json", r.text
        if r.status_code == 201:  # SQLite found room in its own pages; the trial must still run once
            queued.append(r.json()["id"])
        time.sleep(1.5)
        assert all(srv.trial(q)["state"] == "queued" for q in queued), "a queued trial started on a full disk"

        filler.unlink()  # space returns
        wait_for(lambda: srv.status()["storage"]["ok"], 15, "storage healthy again")
        for q in queued:
            done = srv.wait_done(q, 60)
            assert done["automatic_outcome"] not in (None, "error", "interrupted"), done
        check_invariants(tmpfs_home / "prednav.sqlite", before, estop=False, api_estop=srv.status()["estop"])
    finally:
        srv.close()
