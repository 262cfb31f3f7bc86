"""The server side of the worker: one worker process (spawn), one active trial, a persisted queue.

A supervisor thread reads the worker's events (status snapshots, acks, results), keeps the latest
status for ``GET /api/status``, fans messages out through the Hub, records results in SQLite and
starts the next queued trial (interactive trials before batch ones, then by id). If the worker
process dies, its trial is marked ``error`` (its log so far is kept), and a fresh worker is
started; the API never waits on a trial. E-stop is latched here: while it is engaged nothing new
starts, and the running trial brakes at its next 50 Hz tick. The latch is stored durably
(``safety_state``, synchronous=FULL) before an e-stop or clear is answered, and read back at start:
a server that crashed latched comes up latched, its queue held.

Faults (docs/reliability.md): a worker that sends nothing (its ``Heartbeat`` included) for
``Settings.worker_hang_timeout_s`` is hung (``Settings.worker_setup_timeout_s`` in a trial's set-up,
while the car is at rest: server.hang_watch): it is killed, its trial ends as ``error`` with the
reason, and a new one starts. A result that cannot be recorded (full disk) is kept in memory and
retried, the queue held meanwhile (the storage reserve is released to make room); a clear that
cannot be stored is refused. ``stop()`` drains: nothing new starts, the running trial ends as
``interrupted``, queued trials stay queued for the next start.

The queue as a state machine (each arrow one committed write; a failed write leaves the state
before it, and the supervisor retries):

    queued ──dispatch──► running ──result──► done
       │                    └── result not recorded ──► (in memory: retried; queue held) ──► done
       └── abort ──► done (aborted)       running at start-up (the server died) ──► done (interrupted)

The worker speaks ``server.messages``: a request that wants an answer gets a fresh id (``seq``)
and a ``concurrent.futures.Future`` in ``PendingReplies``; the reply naming that id resolves it,
and a request whose wait times out takes its future with it, so a late reply finds no one
(logged). An event of a type this side does not know is logged as an error.
"""

from __future__ import annotations

import asyncio
import dataclasses
import errno
import itertools
import logging
import multiprocessing as mp
import queue
import shutil
import threading
import time
from collections.abc import Callable
from concurrent.futures import CancelledError, Future
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection, func, insert, select, update
from sqlalchemy.orm import Session, sessionmaker

from server.hang_watch import Hang, HangWatch
from server.hub import Hub
from server.messages import (
    Ack,
    Acked,
    Clear,
    ErrorReply,
    EstopAck,
    Failed,
    Finished,
    Heartbeat,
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
from server.safety_channel import SafetyChannel
from server.settings import Settings
from server.storage import Reserve, StorageError, describe, is_disk_full
from server.tables import Experiment, ExperimentState, SafetyState, Trial, TrialState, utcnow
from stack.runtime.outcome import INTERRUPTED_MESSAGE, FailureReason, Outcome

log = logging.getLogger(__name__)

POLL_S = 0.05  # supervisor thread's wait for an event
QUEUE_POLL_S = 1.0  # how often the queue is looked at without a wake-up
MAX_RESTART_DELAY_S = 30.0
SUMMARY_DROP = ("message", "log_path")  # kept in their own columns
MIN_FREE_BYTES = 1 << 20  # storage is healthy again only with this much free (besides the reserve)
HEARTBEATS_PER_TIMEOUT = 8  # the worker's heartbeat period is the hang timeout over this
ESTOP_ACK_POLL_S = 0.001  # how often an e-stop answer looks for the brake tick's acknowledgement
NOT_DRIVING = "the trial had not started driving (its loop has not ticked): its first tick brakes"
LOOP_ENDED = "the trial's loop had ended: it braked at its end and commands nothing more"
SHUTDOWN_MESSAGE = INTERRUPTED_MESSAGE  # the loop's own, for a trial the worker could not end itself


class WorkerUnavailable(RuntimeError):
    """The worker cannot take a command now (hung, restarting, or no answer in time): a 503, not a 409."""


@dataclass(frozen=True, slots=True)
class Running:
    trial_id: int
    spec: dict[str, Any]
    vehicle: str
    prediction: str
    pace: float
    experiment_id: int | None


@dataclass(frozen=True, slots=True)
class Result:
    """A trial's end as the worker reported it, until it is recorded."""

    trial_id: int
    outcome: str | None
    message: str
    metrics: dict[str, Any] | None
    model: str | None
    reason: str | None = None  # stack.runtime.outcome.FailureReason's value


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
        self._latch_lock = threading.Lock()  # the latch in memory and on disk change together
        self._latch_conn: Connection | None = None  # _write_latch's own (under _latch_lock)
        self._dispatch_lock = threading.Lock()  # a dispatch and the start of draining exclude each other
        self.replies = PendingReplies()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._proc: Any = None
        self._commands: Any = None
        self._events: Any = None
        self._ready = False
        self._current: Running | None = None
        self._live: dict[str, Any] = {}
        self._maps: dict[str, Any] | None = None
        self._queue_length = 0
        self._fails = 0
        self._draining = False
        self._armed = False  # the hang watchdog runs (from the worker's Ready until it dies)
        self._watch = self._new_watch()  # the hang watchdog: the last message read, the trial in set-up
        self._hung: str | None = None  # why the current worker was declared hung, until a new one is ready
        self.hangs = 0
        self.last_fault: dict[str, Any] | None = None  # the latest worker fault, for health and status
        self._unrecorded: dict[int, Result] = {}  # results whose write failed, retried in order
        self._storage_error: str | None = None
        self.reserve = Reserve(settings.reserve_path, settings.storage_reserve_bytes)
        self.worker_pid: int | None = None
        self.restarts = 0
        self._version = 0  # bumped on every change of what status() shows
        self._status_cache: tuple[int, bytes] = (-1, b"")
        self._estop, self._latch_stored = self._read_latch()
        self._channel = self._new_channel()  # the latch as the worker's tick reads it (server.safety_channel)
        if self._estop:
            log.warning("the e-stop was engaged when the server last stopped: it stays engaged (queued "
                        "trials are held) until an operator clears it")
        # The 3D view (server.viser_view) sets this: the worker then sends Scene / View events,
        # which go to it alone (not to the stream); called on this thread, it must not block.
        self.view_sink: Callable[[ViewEvent], None] | None = None

    # ------------------------------------------------------------------ life cycle

    def start(self) -> None:
        self.reserve.ensure()
        self._spawn()
        self._thread = threading.Thread(target=self._run, name="prednav-supervisor", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 3.0) -> None:
        """Drain: take no queued trial, stop the worker (its trial ends as ``interrupted`` and is
        recorded if it ends in time; queued ones stay queued), then stop the thread."""
        with self._dispatch_lock:
            self._draining = True
        self._changed()
        if self._proc is not None and self._proc.is_alive():
            self._commands.put(Stop())
            self._proc.join(timeout_s)
            if self._proc.is_alive():
                log.warning("worker did not stop in %.0f s; killing it", timeout_s)
                self._proc.kill()
                self._proc.join(1.0)
        if self._thread is not None:  # it records what the worker sent before it exited, then ends
            self._thread.join(3.0)
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(1.0)
        with self._latch_lock:
            if self._latch_conn is not None:
                self._latch_conn.close()
                self._latch_conn = None

    def _new_channel(self) -> SafetyChannel:
        channel = SafetyChannel(self._ctx)
        if self._estop:
            channel.engage()
        return channel

    def _new_watch(self) -> HangWatch:
        s = self.settings
        return HangWatch(s.worker_hang_timeout_s, max(s.worker_setup_timeout_s, s.worker_hang_timeout_s),
                         seen=time.monotonic())

    def _spawn(self) -> None:
        from server.worker import worker_main

        with self._latch_lock:  # a fresh worker starts from the latch as it is now
            self._channel = self._new_channel()
        self._commands, self._events = self._ctx.Queue(), self._ctx.Queue()
        self._ready = self._armed = False
        self._watch = self._new_watch()
        heartbeat_s = self.settings.worker_hang_timeout_s / HEARTBEATS_PER_TIMEOUT
        self._proc = self._ctx.Process(target=worker_main, args=(self._commands, self._events,
                                                                 logging.getLogger().getEffectiveLevel()),
                                       kwargs={"home": self.settings.home, "heartbeat_s": heartbeat_s,
                                               "channel": self._channel},
                                       name="prednav-worker", daemon=True)
        self._proc.start()
        self.worker_pid = self._proc.pid
        self._changed()
        log.info("worker process %d started", self._proc.pid)

    # ------------------------------------------------------------------ the latch, stored

    def _read_latch(self) -> tuple[bool, bool | None]:
        """(the latch, as stored); a latch that cannot be read comes up engaged (the safe side)."""
        try:
            with self.sessions() as s:
                row = s.get(SafetyState, 1)
                return (bool(row.estop), bool(row.estop)) if row is not None else (False, None)
        except Exception as exc:
            log.error("the stored e-stop latch cannot be read (%s): the server comes up e-stopped", describe(exc))
            return True, None

    def _write_latch(self, engaged: bool) -> None:
        """Store the latch (the engine's connections commit with synchronous=FULL: fsync at commit, so
        it survives a crash or power loss), on a connection of its own kept open: the e-stop answer
        waits for this write, and the pool checkout and PRAGMA round trips it saves were 40 % of it
        (1.0 -> 0.6 ms median on the quiet 2-core machine)."""
        now = utcnow()
        values: dict[str, Any] = {"estop": engaged, "changed_at": now, ("engaged_at" if engaged else "cleared_at"): now}
        if self._latch_conn is None:
            self._latch_conn = self.sessions.kw["bind"].connect()
        conn = self._latch_conn
        try:
            res = conn.execute(update(SafetyState).where(SafetyState.id == 1).values(**values))
            if not getattr(res, "rowcount", 0):
                conn.execute(insert(SafetyState).values(id=1, **values))
            conn.commit()
        except Exception:
            self._latch_conn = None  # a fresh connection next time, whatever state this one is in
            try:
                conn.close()  # rolls back what did not commit
            except Exception as exc:
                log.warning("closing the latch's connection: %s", describe(exc))
            raise
        self._latch_stored = engaged

    def _persist_latch(self) -> bool:
        """Store the latch in memory if it is not yet (called with ``_latch_lock`` held); False on failure."""
        if self._latch_stored == self._estop:
            return True
        try:
            self._write_latch(self._estop)
            return True
        except Exception as exc:
            self._storage_fault(exc, "the e-stop latch could not be stored")
            if is_disk_full(exc) and self.reserve.release():
                return self._persist_latch_once()
            return False

    def _persist_latch_once(self) -> bool:
        try:
            self._write_latch(self._estop)
            return True
        except Exception as exc:
            self._storage_fault(exc, "the e-stop latch could not be stored")
            return False

    # ------------------------------------------------------------------ API-facing

    @property
    def worker_alive(self) -> bool:
        return self._proc is not None and self._proc.is_alive()

    @property
    def estop_engaged(self) -> bool:
        return self._estop

    @property
    def storage_error(self) -> str | None:
        return self._storage_error

    def current(self) -> Running | None:
        return self._current

    def wake(self) -> None:
        """New work is queued: look at the queue now."""
        self._wake.set()

    def unavailable(self) -> str | None:
        """Why the worker cannot take a command now, or None."""
        if self._hung:
            return f"the worker is not answering ({self._hung}); it is being restarted and its trial ends as error"
        if self._proc is None:  # never started (an API-only app, or a test's stand-in): requests time out
            return None
        if not self.worker_alive:
            return "the worker process is not running (it is being restarted)"
        if not self._ready:
            return "the worker is starting"
        return None

    def status(self) -> dict[str, Any]:
        with self._lock:
            cur, live = self._current, dict(self._live)
        age = round(time.monotonic() - self._watch.seen, 3) if self._armed else None
        return {
            "state": "running" if cur is not None else "idle", "estop": self._estop,
            "trial_id": cur.trial_id if cur else None, "vehicle": cur.vehicle if cur else None,
            "prediction": cur.prediction if cur else None, "realtime": bool(cur.pace) if cur else None,
            "queue_length": self._queue_length, "accepting": not self._draining and self._storage_error is None,
            "storage": {"ok": self._storage_error is None, "error": self._storage_error,
                        "unrecorded": sorted(self._unrecorded), "estop_stored": self._latch_stored == self._estop},
            "worker": {"alive": self.worker_alive, "ready": self._ready, "pid": self.worker_pid,
                       "restarts": self.restarts, "hung": self._hung is not None, "hangs": self.hangs,
                       "heartbeat_age_s": age, "last_fault": self.last_fault},
            **live,
        }

    def status_json(self) -> bytes:
        """``status()`` as StatusPublic JSON, rebuilt only when something changed (GET /api/status is hot).

        The heartbeat's age changes all the time; it is shown as of the last rebuild (a hung worker
        rebuilds it when it is declared hung)."""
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

    async def estop(self) -> dict[str, Any]:
        """Latch the e-stop; with a trial running, wait (bounded) until its loop commands the brake.

        Runs on the event loop, ahead of whatever else is queued there (docs/reliability.md): the
        latch goes into the worker's shared memory first (its next tracking tick reads it), then
        it is stored (fsync, a few ms, deliberately not in a thread), then the answer waits for the
        tick's acknowledgement in that same memory, with no thread or pipe in between."""
        sent = time.time()
        with self._latch_lock:
            self._estop = True
            generation = self._channel.engage()
            self._changed()
            cur = self._current
            persisted = self._persist_latch()
        self.hub.publish({"type": "estop", "engaged": True})
        base: dict[str, Any] = {"engaged": True, "persisted": persisted, "acknowledged": False, "braking": False}
        if not persisted:
            base["detail"] = (f"engaged, but not stored ({self._storage_error}); it is retried, and a restart "
                              "before it is stored would come up unlatched")
        if cur is None:
            return {**base, "trial_id": None}
        if (why := self.unavailable()) is not None or self._proc is None:
            return {**base, "trial_id": cur.trial_id, "detail": why or "no worker"}
        loop_trial, ticked, _ = self._channel.loop_state()
        if loop_trial != cur.trial_id or not ticked:  # at rest: nothing was commanded yet, the first tick brakes
            return {**base, "trial_id": cur.trial_id, "acknowledged": True, "braking": True, "speed_mps": 0.0,
                    "latency_ms": round((time.time() - sent) * 1e3, 3), "detail": NOT_DRIVING}
        deadline = sent + self.settings.estop_ack_timeout_s
        while (ack := self._channel.ack(generation)) is None:
            if self._channel.loop_state()[2]:  # the loop ended meanwhile: no tick or brake thread will answer
                return {**base, "trial_id": cur.trial_id, "acknowledged": True, "braking": True,
                        "latency_ms": round((time.time() - sent) * 1e3, 3), "detail": LOOP_ENDED}
            if time.time() >= deadline or self.unavailable() is not None:
                why = self.unavailable() or (f"no brake acknowledgement within {self.settings.estop_ack_timeout_s:g} "
                                             "s; it stays latched and the next tick brakes")
                log.warning("e-stop not acknowledged: %s", why)
                return {**base, "trial_id": cur.trial_id, "detail": why}
            await asyncio.sleep(ESTOP_ACK_POLL_S)
        return {**base, "trial_id": cur.trial_id, "acknowledged": True, "braking": True, "t_s": ack.t_s,
                "speed_mps": ack.speed_mps, "latency_ms": round((ack.wall - sent) * 1e3, 3)}

    def clear_estop(self) -> None:
        """Release the latch, stored first: a clear that cannot be stored is refused (StorageError),
        so that a restart never comes up clear when the operator was told it is engaged."""
        with self._latch_lock:
            if self._estop or self._latch_stored is not False:
                try:
                    self._write_latch(False)
                except Exception as exc:
                    self._storage_fault(exc, "the e-stop clear could not be stored")
                    raise StorageError(f"the e-stop clear could not be stored ({describe(exc)}); the e-stop "
                                       "stays engaged: free space in the data dir and clear again") from exc
            self._estop = False
            self._channel.release()
            self._changed()
        if self._current is not None and self.unavailable() is None:
            self.request(Clear(), 1.0)
        self.hub.publish({"type": "estop", "engaged": False})
        self.wake()

    def command(self, cmd: TrialCommand) -> bool:
        """Abort / SetVMax / SetGoal / End (hardware) for the running trial: True when the worker
        applied it, False when it found no such trial; WorkerUnavailable when it did not answer."""
        why = self.unavailable()
        if why is not None:
            raise WorkerUnavailable(why)
        ack = self.request(cmd, 1.0)
        if ack is None:
            raise WorkerUnavailable(self.unavailable() or "the worker did not answer within 1 s; the command "
                                    "was sent and may still apply")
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
                    self._watch.heard(time.monotonic())
                    self._handle(msg)
                alive = self._proc.is_alive()
                if self._draining and not alive:
                    self._worker_died()  # records what it sent; no restart while draining
                    return
                if not alive and not self._stopping.is_set():
                    self._worker_died()
                    continue
                if msg is None and self._armed and not self._draining:
                    if (hang := self._watch.check(time.monotonic(), self._first_tick())) is not None:
                        self._worker_hung(hang)
                        continue
                now = time.monotonic()
                if self._wake.is_set() or now - last_poll > QUEUE_POLL_S:
                    self._wake.clear()
                    last_poll = now
                    if self._retry_storage():
                        self._dispatch()
            except Exception:  # keep supervising whatever one message or query did
                log.exception("supervisor loop error")
                time.sleep(POLL_S)

    def _first_tick(self) -> float | None:
        """When the dispatched trial's loop first ticked (server.safety_channel), None before."""
        trial_id = self._watch.trial_id
        return None if trial_id is None else self._channel.first_tick(trial_id)

    def _handle(self, msg: object) -> None:
        match msg:
            case Heartbeat():
                pass  # its arrival is what counts (HangWatch.heard)
            case Ready(pid=pid):
                self._ready, self._fails, self._armed, self._hung = True, 0, True, None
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
                message = str(s.get("message") or "")  # a shutdown's Stop ends it as interrupted (worker.py)
                reason = s.get("reason")
                self._finish(Result(trial_id, None if outcome is None else str(outcome), message,
                                    {k: v for k, v in s.items() if k not in SUMMARY_DROP}, s.get("model"),
                                    None if reason is None else str(reason)))
            case Failed(trial_id=trial_id, message=message):
                if is_disk_full(Exception(message)):  # the trial's log could not be written: hold the queue
                    self._storage_fault(Exception(message), f"trial {trial_id} failed on storage")
                self._finish(Result(trial_id, Outcome.ERROR.value, message, None, None,
                                    FailureReason.STAGE_ERROR.value))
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
        """Start the next queued trial when idle, not e-stopped, not draining and the worker is ready."""
        with self._dispatch_lock:
            if self._draining:
                return
            try:
                job = self._claim_next()
            except Exception as exc:  # the claim's write failed: the trial stays queued
                self._storage_fault(exc, "the next trial could not be started")
                return
            if job is None:
                return
            run, start = job
            with self._lock:
                self._current, self._live = run, {}
            self._watch.dispatched(run.trial_id)
            self._changed()
            self._commands.put(start)
        log.info("trial %d started (%s, pace %g)", run.trial_id, run.prediction, run.pace)

    def _claim_next(self) -> tuple[Running, Start] | None:
        with self.sessions.begin() as s:
            queued = s.scalar(select(func.count()).select_from(Trial)
                              .where(Trial.state == TrialState.QUEUED.value)) or 0
            if queued != self._queue_length:
                self._queue_length = queued
                self._changed()
            if self._current is not None or self._estop or self.unavailable() is not None or not queued:
                return None
            t = s.scalars(select(Trial).where(Trial.state == TrialState.QUEUED.value)
                          .order_by(Trial.priority, Trial.id).limit(1)).first()
            if t is None:
                return None
            self.settings.logs_dir.mkdir(parents=True, exist_ok=True)
            t.state, t.started_at = TrialState.RUNNING.value, utcnow()
            t.log_path = str(self.settings.logs_dir / f"trial-{t.id:06d}.jsonl")
            if t.experiment is not None and t.experiment.state == ExperimentState.QUEUED.value:
                t.experiment.state = ExperimentState.RUNNING.value
            run = Running(t.id, dict(t.config), t.vehicle, t.prediction, t.pace, t.experiment_id)
            start = Start(t.id, run.spec, t.log_path, t.pace, estop=self._estop, view=self.view_sink is not None,
                          vehicle=t.vehicle)
        self._queue_length = max(0, self._queue_length - 1)
        return run, start

    # ------------------------------------------------------------------ results and storage faults

    def _finish(self, result: Result) -> None:
        """The trial is over in the worker: it leaves ``current`` whatever the write does."""
        with self._lock:
            if self._current is not None and self._current.trial_id == result.trial_id:
                self._current, self._live = None, {}
        if self._watch.trial_id == result.trial_id:
            self._watch.ended()
        self._changed()
        if not self._record(result):
            self._unrecorded[result.trial_id] = result
            log.error("trial %d: %s, not recorded yet (%s); retried, and the queue is held meanwhile",
                      result.trial_id, result.outcome, self._storage_error)
        self.hub.publish({"type": "trial", "trial_id": result.trial_id, "state": TrialState.DONE.value,
                          "outcome": result.outcome, "awaiting_outcome": result.outcome is None})
        log.info("trial %d: %s", result.trial_id, result.outcome or "awaiting the operator's outcome")
        self._wake.set()

    def _record(self, r: Result, *, reserve: bool = True) -> bool:
        try:
            with self.sessions.begin() as s:
                t = s.get(Trial, r.trial_id)
                if t is not None and t.state != TrialState.DONE.value:
                    t.state, t.outcome, t.message, t.finished_at = TrialState.DONE.value, r.outcome, r.message, utcnow()
                    t.metrics, t.model, t.reason = r.metrics, r.model, r.reason
                    if t.experiment_id is not None:
                        _close_experiment_if_done(s, t.experiment_id)
            return True
        except Exception as exc:
            self._storage_fault(exc, f"trial {r.trial_id}'s result could not be recorded")
            if reserve and is_disk_full(exc) and self.reserve.release():
                return self._record(r, reserve=False)
            return False

    def _storage_fault(self, exc: BaseException, what: str) -> None:
        msg = f"{what}: {describe(exc)}"
        if msg != self._storage_error:
            log.error("storage fault: %s", msg)
        self._storage_error = msg
        self._changed()

    def _retry_storage(self) -> bool:
        """Retry what could not be written; True when storage is healthy and the queue may move."""
        if self._storage_error is None:
            return True
        for trial_id, r in list(self._unrecorded.items()):
            if not self._record(r, reserve=False):
                return False
            del self._unrecorded[trial_id]
            log.info("trial %d's result recorded after a storage fault", trial_id)
        with self._latch_lock:
            if self._latch_stored != self._estop and not self._persist_latch_once():
                return False
        if not self.reserve.ensure():  # no room for the reserve yet: the disk is still (nearly) full
            return False
        free = shutil.disk_usage(self.settings.home).free
        if free < MIN_FREE_BYTES:  # e.g. a trial's log failed while the database still had room
            self._storage_fault(OSError(errno.ENOSPC, f"only {free} bytes free in {self.settings.home}"),
                                "waiting for free space")
            return False
        log.info("storage healthy again (%s)", self._storage_error)
        self._storage_error = None
        self._changed()
        return True

    # ------------------------------------------------------------------ worker faults

    def _worker_hung(self, hang: Hang) -> None:
        """No message for the allowed silence (server.hang_watch): kill the worker (the simulated car
        stops with it; on the real car its serial commands stop and the VESC's firmware timeout
        brakes), then restart it."""
        pid, silent_s = self.worker_pid, hang.silent_s
        bound = "set-up timeout" if hang.phase == "setup" else "hang timeout"
        reason = (f"the worker process {pid} sent nothing for {silent_s:.2f} s ({bound} {hang.allowed_s:g} s"
                  f"{', in the trial set-up: the car had not moved' if hang.phase == 'setup' else ''})")
        self._hung, self._ready, self._armed = reason, False, False
        self.hangs += 1
        self.replies.cancel_all()  # waiting requests answer now: the worker is not answering
        self._changed()
        self._proc.kill()
        self.last_fault = {"kind": "hung", "at": time.time(), "pid": pid, "silent_s": round(silent_s, 3),
                           "phase": hang.phase, "detail": reason + "; it was killed and restarted"}
        self._changed()
        self._proc.join(2.0)
        log.error("%s: declared hung, killed", reason)
        cur = self._current
        braked = ("the simulated car stopped with it" if cur is None or cur.vehicle != "vesc" else
                  "the car's VESC brakes on its firmware command timeout")
        self._worker_died(cause=f"{reason}: declared hung and killed ({braked}); its log up to then is kept")

    def _worker_died(self, cause: str | None = None) -> None:
        self._ready = self._armed = False
        self._changed()
        code = self._proc.exitcode
        while True:  # what it sent before it died still counts (a result written just before)
            try:
                self._handle(self._events.get_nowait())
            except (queue.Empty, EOFError, OSError, ValueError):
                break
        cur = self._current
        if self._draining:  # the shutdown stopped it: whatever still ran was interrupted, not an error
            if cur is not None:
                self._finish(Result(cur.trial_id, Outcome.INTERRUPTED.value, SHUTDOWN_MESSAGE, None, None,
                                    FailureReason.INTERRUPTED.value))
            self.replies.cancel_all()
            return
        log.error("worker process %s died (exit code %s)%s", self.worker_pid, code,
                  f" while running trial {cur.trial_id}" if cur else "")
        if cause is None:
            self.last_fault = {"kind": "died", "at": time.time(), "pid": self.worker_pid, "silent_s": None,
                               "detail": f"the worker process died (exit code {code})"}
        if cur is not None:
            self._finish(Result(cur.trial_id, Outcome.ERROR.value, cause or (
                f"the worker process died (exit code {code}) while running this trial; its log up to then is kept"),
                None, None))
        self.replies.cancel_all()
        self._fails += 1
        self.restarts += 1
        time.sleep(min(self.settings.worker_restart_delay_s * 2 ** (self._fails - 1), MAX_RESTART_DELAY_S))
        if not self._stopping.is_set() and not self._draining:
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
