"""The server side of the worker: one worker process (spawn), one active trial, a persisted queue.

A supervisor thread reads the worker's events (status snapshots, acks, results), keeps the latest
status for ``GET /api/status``, fans messages out through the Hub, records results in SQLite and
starts the next queued trial (interactive trials before batch ones, then by id). If the worker
process dies, its trial is marked ``error`` (its log so far is kept), and a fresh worker is
started; the API never waits on a trial. E-stop is latched here: while it is engaged nothing new
starts, and the running trial brakes at its next 50 Hz tick.

The worker speaks ``server.messages``: a request that wants an answer gets a fresh id (``seq``)
and a ``concurrent.futures.Future`` in ``PendingReplies``; the reply naming that id resolves it,
and a request whose wait times out takes its future with it, so a late reply finds no one
(logged). An event of a type this side does not know is logged as an error.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import multiprocessing as mp
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import CancelledError, Future
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from server.hub import Hub
from server.messages import (
    Ack,
    Acked,
    Clear,
    ErrorReply,
    Estop,
    EstopAck,
    Failed,
    Finished,
    Maps,
    Ready,
    Reply,
    Scene,
    Start,
    Started,
    Status,
    Stop,
    TrialCommand,
    View,
    ViewEvent,
)
from server.settings import Settings
from server.tables import Experiment, ExperimentState, Trial, TrialState, utcnow
from stack.runtime.outcome import Outcome

log = logging.getLogger(__name__)

POLL_S = 0.05  # supervisor thread's wait for an event
QUEUE_POLL_S = 1.0  # how often the queue is looked at without a wake-up
MAX_RESTART_DELAY_S = 30.0
SUMMARY_DROP = ("message", "log_path")  # kept in their own columns


@dataclass(frozen=True, slots=True)
class Running:
    trial_id: int
    spec: dict[str, Any]
    vehicle: str
    prediction: str
    pace: float
    experiment_id: int | None


class PendingReplies:
    """The requests waiting for their reply: one Future per request id, gone once answered or given up."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self._futures: dict[int, Future[Reply]] = {}

    def open(self) -> tuple[int, Future[Reply]]:
        """A fresh request id and the future its reply will resolve."""
        fut: Future[Reply] = Future()
        with self._lock:
            seq = next(self._ids)
            self._futures[seq] = fut
        return seq, fut

    def close(self, seq: int) -> None:
        """The request is answered or its wait is over: a later reply to it finds no one."""
        with self._lock:
            self._futures.pop(seq, None)

    def resolve(self, reply: Reply) -> list[int]:
        """Resolve every request the reply names; the ids no one waits for (timed out, or never sent)."""
        unknown = []
        for seq in reply.seqs:
            with self._lock:
                fut = self._futures.pop(seq, None)
            if fut is None:
                unknown.append(seq)
            else:  # popped under the lock: neither close nor cancel_all can reach it now
                fut.set_result(reply)
        return unknown

    def cancel_all(self) -> None:
        """The worker died: every wait ends now, unanswered."""
        with self._lock:
            futures, self._futures = list(self._futures.values()), {}
        for fut in futures:
            fut.cancel()

    def __len__(self) -> int:
        with self._lock:
            return len(self._futures)


class Supervisor:
    """Owns the worker process and the run state; every method is safe from any thread."""

    def __init__(self, settings: Settings, sessions: sessionmaker[Session], hub: Hub) -> None:
        self.settings = settings
        self.sessions = sessions
        self.hub = hub
        self._ctx = mp.get_context("spawn")
        self._lock = threading.Lock()
        self.replies = PendingReplies()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._proc: Any = None
        self._commands: Any = None
        self._events: Any = None
        self._ready = False
        self._current: Running | None = None
        self._estop = False
        self._live: dict[str, Any] = {}
        self._maps: dict[str, Any] | None = None
        self._queue_length = 0
        self._fails = 0
        self.worker_pid: int | None = None
        self.restarts = 0
        self._version = 0  # bumped on every change of what status() shows
        self._status_cache: tuple[int, bytes] = (-1, b"")
        # The 3D view (server.viser_view) sets this: the worker then sends Scene / View events,
        # which go to it alone (not to the stream); called on this thread, it must not block.
        self.view_sink: Callable[[ViewEvent], None] | None = None

    # ------------------------------------------------------------------ life cycle

    def start(self) -> None:
        self._spawn()
        self._thread = threading.Thread(target=self._run, name="prednav-supervisor", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 3.0) -> None:
        """Stop the worker (its trial is aborted and recorded if it ends in time), then the thread."""
        if self._proc is not None and self._proc.is_alive():
            self._commands.put(Stop())
            self._proc.join(timeout_s)
            if self._proc.is_alive():
                log.warning("worker did not stop in %.0f s; terminating it", timeout_s)
                self._proc.terminate()
                self._proc.join(1.0)
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def _spawn(self) -> None:
        from server.worker import worker_main

        self._commands, self._events = self._ctx.Queue(), self._ctx.Queue()
        self._ready = False
        self._proc = self._ctx.Process(target=worker_main, args=(self._commands, self._events,
                                                                 logging.getLogger().getEffectiveLevel()),
                                       kwargs={"home": self.settings.home}, name="prednav-worker", daemon=True)
        self._proc.start()
        self.worker_pid = self._proc.pid
        self._changed()
        log.info("worker process %d started", self._proc.pid)

    # ------------------------------------------------------------------ API-facing

    @property
    def worker_alive(self) -> bool:
        return self._proc is not None and self._proc.is_alive()

    @property
    def estop_engaged(self) -> bool:
        return self._estop

    def current(self) -> Running | None:
        return self._current

    def wake(self) -> None:
        """New work is queued: look at the queue now."""
        self._wake.set()

    def status(self) -> dict[str, Any]:
        with self._lock:
            cur, live = self._current, dict(self._live)
        return {
            "state": "running" if cur is not None else "idle", "estop": self._estop,
            "trial_id": cur.trial_id if cur else None, "vehicle": cur.vehicle if cur else None,
            "prediction": cur.prediction if cur else None, "realtime": bool(cur.pace) if cur else None,
            "queue_length": self._queue_length,
            "worker": {"alive": self.worker_alive, "ready": self._ready, "pid": self.worker_pid,
                       "restarts": self.restarts},
            **live,
        }

    def status_json(self) -> bytes:
        """``status()`` as StatusPublic JSON, rebuilt only when something changed (GET /api/status is hot)."""
        from server.schemas import StatusPublic

        version, cached = self._status_cache
        if version != self._version:
            version = self._version
            cached = StatusPublic.model_validate(self.status()).model_dump_json().encode()
            self._status_cache = (version, cached)
        return cached

    def _changed(self) -> None:
        self._version += 1

    def latest_maps(self) -> dict[str, Any] | None:
        return self._maps

    def estop(self) -> dict[str, Any]:
        """Latch the e-stop; with a trial running, wait (bounded) until its loop commands the brake."""
        self._estop = True
        self._changed()
        self.hub.publish({"type": "estop", "engaged": True})
        cur = self._current
        if cur is None or not self._ready:
            return {"engaged": True, "trial_id": None, "acknowledged": False, "braking": False}
        sent = time.time()
        ack = self.request(Estop(), self.settings.estop_ack_timeout_s)
        if not isinstance(ack, EstopAck):  # None (no answer in time) or an ErrorReply (logged)
            log.warning("e-stop not acknowledged within %.2f s (the trial may still be setting up); "
                        "it stays latched", self.settings.estop_ack_timeout_s)
            return {"engaged": True, "trial_id": cur.trial_id, "acknowledged": False, "braking": False}
        return {"engaged": True, "trial_id": ack.trial_id, "acknowledged": True, "braking": ack.braking,
                "t_s": ack.t_s, "speed_mps": ack.speed_mps, "latency_ms": round((ack.wall - sent) * 1e3, 3)}

    def clear_estop(self) -> None:
        self._estop = False
        self._changed()
        if self._current is not None and self._ready:
            self.request(Clear(), 1.0)
        self.hub.publish({"type": "estop", "engaged": False})
        self.wake()

    def command(self, cmd: TrialCommand) -> bool:
        """Abort / SetVMax / SetGoal / End (hardware) for the running trial; True when the worker applied it."""
        ack = self.request(cmd, 1.0)
        return isinstance(ack, Ack) and ack.applied

    def request(self, msg: Acked, timeout_s: float) -> Reply | None:
        """Send ``msg`` under a fresh request id and wait for its reply; None when none came in time
        (or the worker died), and then nothing is left waiting for it."""
        seq, fut = self.replies.open()
        try:
            self._commands.put(dataclasses.replace(msg, seq=seq))
            return fut.result(timeout_s)
        except (TimeoutError, CancelledError):
            return None
        finally:
            self.replies.close(seq)

    # ------------------------------------------------------------------ the supervisor thread

    def _run(self) -> None:
        last_poll = 0.0
        while not self._stopping.is_set():
            try:
                try:
                    msg = self._events.get(timeout=POLL_S)
                except queue.Empty:
                    msg = None
                if msg is not None:
                    self._handle(msg)
                if not self._proc.is_alive() and not self._stopping.is_set():
                    self._worker_died()
                    continue
                now = time.monotonic()
                if self._wake.is_set() or now - last_poll > QUEUE_POLL_S:
                    self._wake.clear()
                    last_poll = now
                    self._dispatch()
            except Exception:  # keep supervising whatever one message or query did
                log.exception("supervisor loop error")
                time.sleep(POLL_S)

    def _handle(self, msg: object) -> None:
        match msg:
            case Ready(pid=pid):
                self._ready, self._fails = True, 0
                self.worker_pid = pid
                self._changed()
                self._wake.set()
            case Status():
                cur = self._current
                if cur is None or msg.trial_id != cur.trial_id:
                    return
                live = msg.live()
                with self._lock:
                    self._live = live
                self._changed()
                self.hub.publish({"type": "status", "trial_id": cur.trial_id, **live})
            case Maps():
                self._maps = msg.as_dict()
                self.hub.publish({"type": "maps", **self._maps})
            case Scene() | View():
                sink = self.view_sink
                if sink is not None:
                    sink(msg)
            case Ack() | EstopAck() | ErrorReply():
                self._reply(msg)
            case Started(trial_id=trial_id):
                self.hub.publish({"type": "trial", "trial_id": trial_id, "state": TrialState.RUNNING.value})
            case Finished(trial_id=trial_id, summary=s):
                outcome = s["outcome"]  # None: a hardware trial awaiting the operator's outcome (server/hardware.py)
                self._finish(trial_id, None if outcome is None else str(outcome), str(s.get("message") or ""),
                             {k: v for k, v in s.items() if k not in SUMMARY_DROP}, s.get("model"))
            case Failed(trial_id=trial_id, message=message):
                self._finish(trial_id, Outcome.ERROR.value, message, None, None)
            case _:
                log.error("unknown message from the worker, dropped: %r", msg)

    def _reply(self, reply: Reply) -> None:
        for seq in self.replies.resolve(reply):
            log.warning("%s for request %d, which no one waits for (its wait timed out?)", type(reply).__name__, seq)
        match reply:
            case ErrorReply(seqs=seqs, error=error):
                log.error("the worker refused request %s: %s", list(seqs), error)
            case EstopAck(braking=True):
                self.hub.publish({"type": "estop_ack", "trial_id": reply.trial_id, "t_s": reply.t_s})

    def _dispatch(self) -> None:
        """Start the next queued trial when idle, not e-stopped and the worker is ready."""
        with self.sessions.begin() as s:
            queued = s.scalar(select(func.count()).select_from(Trial)
                              .where(Trial.state == TrialState.QUEUED.value)) or 0
            if queued != self._queue_length:
                self._queue_length = queued
                self._changed()
            if self._current is not None or self._estop or not self._ready or not self._queue_length:
                return
            t = s.scalars(select(Trial).where(Trial.state == TrialState.QUEUED.value)
                          .order_by(Trial.priority, Trial.id).limit(1)).first()
            if t is None:
                return
            self.settings.logs_dir.mkdir(parents=True, exist_ok=True)
            t.state, t.started_at = TrialState.RUNNING.value, utcnow()
            t.log_path = str(self.settings.logs_dir / f"trial-{t.id:06d}.jsonl")
            if t.experiment is not None and t.experiment.state == ExperimentState.QUEUED.value:
                t.experiment.state = ExperimentState.RUNNING.value
            run = Running(t.id, dict(t.config), t.vehicle, t.prediction, t.pace, t.experiment_id)
            job = Start(t.id, run.spec, t.log_path, t.pace, estop=self._estop, view=self.view_sink is not None,
                        vehicle=t.vehicle)
            self._queue_length -= 1
        with self._lock:
            self._current, self._live = run, {}
        self._changed()
        self._commands.put(job)
        log.info("trial %d started (%s, pace %g)", run.trial_id, run.prediction, run.pace)

    def _finish(self, trial_id: int, outcome: str | None, message: str, metrics: dict[str, Any] | None,
                model: str | None) -> None:
        with self.sessions.begin() as s:
            t = s.get(Trial, trial_id)
            if t is not None and t.state != TrialState.DONE.value:
                t.state, t.outcome, t.message, t.finished_at = TrialState.DONE.value, outcome, message, utcnow()
                t.metrics, t.model = metrics, model
                if t.experiment_id is not None:
                    _close_experiment_if_done(s, t.experiment_id)
        with self._lock:
            if self._current is not None and self._current.trial_id == trial_id:
                self._current, self._live = None, {}
        self._changed()
        self.hub.publish({"type": "trial", "trial_id": trial_id, "state": TrialState.DONE.value, "outcome": outcome,
                          "awaiting_outcome": outcome is None})
        log.info("trial %d: %s", trial_id, outcome or "awaiting the operator's outcome")
        self._wake.set()

    def _worker_died(self) -> None:
        self._ready = False
        self._changed()
        code = self._proc.exitcode
        while True:  # what it sent before it died still counts (a result written just before)
            try:
                self._handle(self._events.get_nowait())
            except (queue.Empty, EOFError, OSError, ValueError):
                break
        cur = self._current
        log.error("worker process %s died (exit code %s)%s", self.worker_pid, code,
                  f" while running trial {cur.trial_id}" if cur else "")
        if cur is not None:
            self._finish(cur.trial_id, Outcome.ERROR.value,
                         f"the worker process died (exit code {code}) while running this "
                         "trial; its log up to then is kept", None, None)
        self.replies.cancel_all()
        self._fails += 1
        self.restarts += 1
        time.sleep(min(self.settings.worker_restart_delay_s * 2 ** (self._fails - 1), MAX_RESTART_DELAY_S))
        if not self._stopping.is_set():
            self._spawn()


def _close_experiment_if_done(s: Session, experiment_id: int) -> None:
    left = s.scalar(select(func.count()).select_from(Trial).where(
        Trial.experiment_id == experiment_id, Trial.state != TrialState.DONE.value)) or 0
    exp = s.get(Experiment, experiment_id)
    if exp is None or left:
        return
    if exp.state != ExperimentState.ABORTED.value:
        exp.state = ExperimentState.DONE.value
    exp.finished_at = exp.finished_at or utcnow()
