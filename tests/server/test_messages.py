"""The server <-> worker protocol (server/messages.py): every message survives the spawn queues'
pickling; a real worker process answers a request it does not know with an ErrorReply; the
supervisor resolves each waiting request by its id, logs replies and events it cannot place, and a
request that timed out leaves nothing waiting."""

from __future__ import annotations

import dataclasses
import inspect
import logging
import multiprocessing as mp
import pickle
import queue
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
from server_helpers import make_settings, wait_for
from sqlalchemy.orm import sessionmaker

from server import messages as m
from server.hub import Hub
from server.supervisor import Supervisor
from server.worker import worker_main

SAMPLES: list[Any] = [
    m.Start(3, {"world": "straight:1", "v_max": 2.0}, "/tmp/trial-000003.jsonl", 1.0, estop=True, view=True,
            vehicle="vesc"),
    m.Abort(3, seq=1), m.SetVMax(3, 1.5, seq=2), m.SetGoal(3, (4.0, -1.5), seq=3), m.End(3, seq=4),
    m.Estop(seq=5), m.Clear(seq=6), m.Stop(),
    m.Ack((6,), 3, 1.7e9, applied=True),
    m.EstopAck((5, 7), 3, 1.7e9, braking=True, t_s=2.34, speed_mps=1.2),
    m.ErrorReply((8,), 1.7e9, "unknown request dict: {'op': 'estop'}"),
    m.Ready(4242), m.Heartbeat(4242, 12.5), m.Started(3, 1.7e9),
    m.Status(3, 2.0, 1.7e9, {"x": 1.0, "y": 2.0, "yaw": 0.1}, 1.5, 2.0, [8.0, 3.0], 6.2, [[1.0, 2.0], [3.0, 2.5]],
             {"mapping": 1.2, "planning": 30.5}, replan_hz=5.0, realtime_factor=1.0),
    m.Maps(3, 2.0, {"resolution": 0.05, "origin": [0.0, 0.0, 0.0], "png": "iVBOR"}, None),
    m.Finished(3, {"outcome": "success", "message": "", "duration_s": 4.2, "model": "none"}),
    m.Failed(3, "ValueError: bad world"),
    m.Scene(3, {"world": "straight:1", "goal": [8.0, 3.0], "truth": {"png": "iVBOR"}}),
    m.View(3, 2.0, 1.7e9, {"x": 1.0, "y": 2.0, "yaw": 0.1, "v": 1.5, "delta": 0.02, "cmd_steer": 0.03,
                           "cmd_speed": 1.6, "brake": False}, [8.0, 3.0], 2.0,
           {"t_s": 2.0, "ok": True, "status": "ok", "rrt": [[0.0, 0.0]], "smoothed": None, "trajectory": None}),
]


def test_the_samples_cover_every_message_of_the_protocol() -> None:
    defined = {c for _, c in inspect.getmembers(m, inspect.isclass)
               if dataclasses.is_dataclass(c) and c.__module__ == m.__name__}
    assert defined == {type(s) for s in SAMPLES}


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda s: type(s).__name__)
def test_every_message_round_trips_through_pickle_and_is_frozen(msg: Any) -> None:
    back = pickle.loads(pickle.dumps(msg))
    assert type(back) is type(msg) and back == msg
    assert not hasattr(msg, "__dict__")  # slotted
    field = dataclasses.fields(msg)[0].name if dataclasses.fields(msg) else None
    if field is not None:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(msg, field, None)


def test_requests_reject_bad_values_where_they_are_made() -> None:
    with pytest.raises(ValueError, match="SetVMax.value"):
        m.SetVMax(1, float("nan"))
    with pytest.raises(ValueError, match="SetVMax.value"):
        m.SetVMax(1, 0.0)
    with pytest.raises(ValueError, match="SetGoal.xy"):
        m.SetGoal(1, (1.0, float("inf")))


# ---------------------------------------------------------------- a real worker process, through its queues


@pytest.fixture(scope="module")
def worker(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, Any]]:
    ctx = mp.get_context("spawn")
    commands, events = ctx.Queue(), ctx.Queue()
    proc = ctx.Process(target=worker_main, args=(commands, events, logging.WARNING),
                       kwargs={"home": tmp_path_factory.mktemp("worker-home")}, daemon=True)
    proc.start()
    try:
        ready = events.get(timeout=120)
        assert isinstance(ready, m.Ready) and ready.pid == proc.pid
        yield commands, events
        commands.put(m.Stop())
        proc.join(10)
        assert proc.exitcode == 0
    finally:
        if proc.is_alive():
            proc.terminate()
            proc.join(2)


def next_event(events: Any, timeout_s: float = 10.0) -> Any:
    """The next event that is not a Heartbeat (the worker sends those all the time)."""
    while isinstance(msg := events.get(timeout=timeout_s), m.Heartbeat):
        pass
    return msg


class Unreadable:
    """A message that fails to unpickle on the worker's side (as a class the worker lacks would)."""

    def __reduce__(self) -> tuple[Any, tuple[bytes]]:
        return pickle.loads, (b"not a pickle",)


def test_the_worker_answers_an_unknown_request_with_an_error_reply(worker: tuple[Any, Any]) -> None:
    commands, events = worker
    commands.put({"op": "estop", "seq": 7})  # the old string protocol is no longer a request
    err = next_event(events)
    assert isinstance(err, m.ErrorReply) and err.seqs == (7,) and "unknown request dict" in err.error
    commands.put("estop")
    err = next_event(events)
    assert isinstance(err, m.ErrorReply) and err.seqs == () and "unknown request str" in err.error
    commands.put(Unreadable())
    err = next_event(events)
    assert isinstance(err, m.ErrorReply) and err.seqs == () and "unreadable request" in err.error
    # and it goes on serving known requests, each answered by its own id
    commands.put(m.Clear(seq=9))
    ack = next_event(events)
    assert isinstance(ack, m.Ack) and ack.seqs == (9,) and ack.trial_id is None and not ack.applied
    commands.put(m.Estop(seq=10))
    estop = next_event(events)
    assert isinstance(estop, m.EstopAck) and estop.seqs == (10,) and estop.trial_id is None and not estop.braking
    commands.put(m.SetVMax(5, 2.0, seq=11))
    ack = next_event(events)
    assert isinstance(ack, m.Ack) and ack.seqs == (11,) and not ack.applied  # no trial 5 running


# ---------------------------------------------------------------- the supervisor's side, with a stand-in worker


class FakeCommands:
    """The commands queue of a worker that answers only when the test says."""

    def __init__(self) -> None:
        self.sent: queue.Queue[Any] = queue.Queue()

    def put(self, msg: Any) -> None:
        self.sent.put(msg)


@pytest.fixture
def sup(tmp_path: Path) -> Supervisor:
    s = Supervisor(make_settings(tmp_path / "home"), sessionmaker(), Hub())  # never started: no process
    s._commands = FakeCommands()
    return s


def test_the_supervisor_resolves_each_request_by_its_id(sup: Supervisor) -> None:
    fake: FakeCommands = sup._commands
    with ThreadPoolExecutor(2) as pool:
        v_max = pool.submit(sup.command, m.SetVMax(3, 1.5))
        abort = pool.submit(sup.command, m.Abort(4))
        sent = {type(x): x for x in (fake.sent.get(timeout=5), fake.sent.get(timeout=5))}
        assert sent[m.SetVMax].value == 1.5 and sent[m.Abort].trial_id == 4
        assert sent[m.SetVMax].seq != sent[m.Abort].seq and len(sup.replies) == 2
        # answered in the other order: each wait gets the reply naming its own id
        sup._handle(m.Ack((sent[m.Abort].seq,), 3, time.time(), applied=False))
        sup._handle(m.Ack((sent[m.SetVMax].seq,), 3, time.time(), applied=True))
        assert v_max.result(5) is True and abort.result(5) is False
    assert len(sup.replies) == 0


def test_one_estop_ack_answers_every_estop_its_brake_tick_read(sup: Supervisor) -> None:
    fake: FakeCommands = sup._commands
    with ThreadPoolExecutor(2) as pool:
        waits = [pool.submit(sup.request, m.Estop(), 5.0) for _ in range(2)]
        seqs = tuple(fake.sent.get(timeout=5).seq for _ in waits)
        ack = m.EstopAck(seqs, 3, time.time(), braking=True, t_s=1.0, speed_mps=0.5)
        sup._handle(ack)
        assert [w.result(5) for w in waits] == [ack, ack]
    assert len(sup.replies) == 0


def test_a_reply_for_an_unknown_id_is_logged_not_fatal(sup: Supervisor, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="server.supervisor"):
        sup._handle(m.Ack((999,), 3, time.time(), applied=True))
    assert any(r.levelno == logging.WARNING and "request 999" in r.getMessage() for r in caplog.records)
    assert len(sup.replies) == 0


def test_an_error_reply_resolves_its_request_and_is_logged(sup: Supervisor,
                                                          caplog: pytest.LogCaptureFixture) -> None:
    fake: FakeCommands = sup._commands
    with ThreadPoolExecutor(1) as pool, caplog.at_level(logging.ERROR, logger="server.supervisor"):
        wait = pool.submit(sup.command, m.End(3))
        seq = fake.sent.get(timeout=5).seq
        sup._handle(m.ErrorReply((seq,), time.time(), "KeyError: 'x'"))
        assert wait.result(5) is False
    assert any(r.levelno == logging.ERROR and "KeyError" in r.getMessage() for r in caplog.records)


def test_an_unknown_event_is_logged_as_an_error(sup: Supervisor, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.ERROR, logger="server.supervisor"):
        sup._handle({"ev": "ack", "seqs": [1]})
    assert any(r.levelno == logging.ERROR and "unknown message" in r.getMessage() for r in caplog.records)


def test_a_timed_out_request_leaves_no_waiter_behind(sup: Supervisor, caplog: pytest.LogCaptureFixture) -> None:
    fake: FakeCommands = sup._commands
    assert sup.request(m.Clear(), 0.05) is None  # the stand-in never answers
    assert len(sup.replies) == 0
    late = fake.sent.get(timeout=1)
    with caplog.at_level(logging.WARNING, logger="server.supervisor"):
        sup._handle(m.Ack((late.seq,), None, time.time(), applied=False))  # too late: no one waits
    assert any(f"request {late.seq}" in r.getMessage() for r in caplog.records)
    assert len(sup.replies) == 0


def test_a_dead_worker_ends_every_wait_at_once(sup: Supervisor) -> None:
    fake: FakeCommands = sup._commands
    done = threading.Event()
    result: list[Any] = []

    def wait() -> None:
        result.append(sup.request(m.Estop(), 30.0))
        done.set()

    threading.Thread(target=wait, daemon=True).start()
    fake.sent.get(timeout=5)
    sup.replies.cancel_all()  # what _worker_died does
    wait_for(done.is_set, 5, "the e-stop wait to end")
    assert result == [None] and len(sup.replies) == 0
