"""The e-stop's own channel between the server and the worker: a few words of shared memory.

The e-stop must not queue behind anything (docs/reliability.md): not behind status traffic in the
server, not behind the command queue's feeder thread, not behind the worker's command thread
waiting for the GIL while the simulation computes. So the latch is not a message: the server
writes it here (from the event loop, in microseconds) and the worker's 50 Hz tracking tick reads
it here before it commands anything; the tick that first reads an engagement writes its
acknowledgement back here (trial time, speed, wall clock), where the e-stop route reads it.

Words (float64, guarded by one process-shared lock so that a word pair is never read torn):

    ENGAGED      1.0 while the latch is engaged (the server writes it)
    GENERATION   counts engagements (the server bumps it on each)
    TRIAL        the trial the worker's loop runs (-1: none yet)
    TICKED       when that trial's loop first ticked (time.monotonic(), 0.0 before): until then the
                 car is at rest (its first tick brakes), and the hang watchdog allows set-up its longer
                 bound (server.hang_watch)
    ACK_GEN      the engagement the worker last acknowledged
    ACK_T, ACK_SPEED, ACK_WALL   the acknowledging tick: trial time [s], speed [m/s], time.time()
    ENDED        the trial whose loop last ended (-1: none): it commands nothing more, so an
                 e-stop then has no tick to wait for (the loop's end braked: SimPlatform.close,
                 OnboardPlatform.close)

The worker does not wait for a tick either where its platform can brake at once
(Controls.brake_now, the simulator): a thread there sleeps on ``wake`` (a semaphore that each
engagement releases), brakes, and acknowledges (``acknowledge``); the first of it and the tick to
read an engagement acknowledges it.

The server side never waits long for the lock: a worker stopped (SIGSTOP) or killed while it held
it (for the microseconds of a tick's read) would otherwise block the e-stop route, on the event
loop, for good. After ``SERVER_LOCK_WAIT_S`` it reads and writes without the lock: the words are
single aligned float64 stores, and the worker writes an acknowledgement's fields before its
generation, so at worst a tick reads an engagement one tick late.

The ordinary messages (``Estop``, ``Clear``, ``EstopAck`` in server.messages) still flow: the
acknowledgement goes out on the event queue too, for the stream and the logs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

ENGAGED, GENERATION, TRIAL, TICKED, ACK_GEN, ACK_T, ACK_SPEED, ACK_WALL, ENDED = range(9)
WORDS = 9
SERVER_LOCK_WAIT_S = 0.005  # the longest the server side waits for the lock before going on without it


@dataclass(frozen=True, slots=True)
class BrakeAck:
    """The tick that read an engagement (``generation``) and commanded the brake."""

    generation: int
    t_s: float  # the trial's time at that tick [s]
    speed_mps: float
    wall: float  # [s since the epoch]


class SafetyChannel:
    """Shared by the supervisor and the worker it spawns (passed as a Process argument)."""

    def __init__(self, ctx: Any) -> None:
        self._lock = ctx.Lock()
        self._wake = ctx.Semaphore(0)  # released at each engagement (the worker's brake thread waits on it)
        self._words = ctx.RawArray("d", WORDS)
        self._words[TRIAL] = self._words[ENDED] = -1.0

    # ------------------------------------------------------------------ server side

    @contextmanager
    def _server_lock(self) -> Iterator[None]:
        """The lock if it comes within SERVER_LOCK_WAIT_S, else nothing (see the module docstring)."""
        held = self._lock.acquire(True, SERVER_LOCK_WAIT_S)
        try:
            yield
        finally:
            if held:
                self._lock.release()

    def engage(self) -> int:
        """Engage the latch; the generation this engagement is acknowledged under."""
        with self._server_lock():
            w = self._words
            w[GENERATION] += 1.0
            w[ENGAGED] = 1.0
            gen = int(w[GENERATION])
        self._wake.release()
        return gen

    def release(self) -> None:
        with self._server_lock():
            self._words[ENGAGED] = 0.0

    def loop_state(self) -> tuple[int, bool, bool]:
        """(the trial the worker's loop runs or ran last, whether it has ticked, whether it ended)."""
        with self._server_lock():
            w = self._words
            return int(w[TRIAL]), bool(w[TICKED]), int(w[ENDED]) == int(w[TRIAL]) >= 0

    def ack(self, generation: int) -> BrakeAck | None:
        """The acknowledgement of ``generation`` (or of a later engagement), if a tick wrote one."""
        with self._server_lock():
            w = self._words
            if int(w[ACK_GEN]) < generation:
                return None
            return BrakeAck(int(w[ACK_GEN]), w[ACK_T], w[ACK_SPEED], w[ACK_WALL])

    def first_tick(self, trial_id: int) -> float | None:
        """When ``trial_id``'s loop first ticked (time.monotonic()), None before (or for another
        trial); -inf when the lock is not free at once: the watchdog must never wait on it (a
        worker stopped or killed inside a tick keeps it), and "driving" is the safe answer."""
        if not self._lock.acquire(False):
            return -math.inf
        try:
            ticked = self._words[TICKED]
            return ticked if int(self._words[TRIAL]) == trial_id and ticked else None
        finally:
            self._lock.release()

    # ------------------------------------------------------------------ worker side

    def begin_trial(self, trial_id: int) -> None:
        """A trial's loop is about to run: it has not ticked yet."""
        with self._lock:
            self._words[TRIAL], self._words[TICKED] = float(trial_id), 0.0

    def end_trial(self, trial_id: int) -> None:
        """A trial's loop returned (or raised): it sends no more commands."""
        with self._lock:
            self._words[ENDED] = float(trial_id)

    def wait_engaged(self, timeout_s: float) -> bool:
        """Sleep (without the GIL) until an engagement or ``timeout_s``; True when woken by one."""
        return bool(self._wake.acquire(True, timeout_s))

    def unacknowledged(self) -> int | None:
        """The engagement in force that no one has acknowledged yet, or None."""
        with self._lock:
            w = self._words
            gen = int(w[GENERATION])
            return gen if w[ENGAGED] and int(w[ACK_GEN]) < gen else None

    def acknowledge(self, generation: int, t_s: float, speed_mps: float) -> bool:
        """Acknowledge ``generation`` once the brake is commanded (after it, not before); False when
        it was already acknowledged (by the tick) or released meanwhile."""
        with self._lock:
            w = self._words
            if not w[ENGAGED] or int(w[ACK_GEN]) >= generation:
                return False
            self._write_ack(generation, t_s, speed_mps)
            return True

    def read_at_tick(self, t_s: float, speed_mps: float) -> tuple[bool, int | None]:
        """Called by the tracking tick before it commands: (engaged, the generation it is the first
        to read, which it now acknowledges here, or None)."""
        with self._lock:
            w = self._words
            if not w[TICKED]:
                w[TICKED] = time.monotonic()
            if not w[ENGAGED]:
                return False, None
            gen = int(w[GENERATION])
            if int(w[ACK_GEN]) >= gen:
                return True, None
            self._write_ack(gen, t_s, speed_mps)
            return True, gen

    def _write_ack(self, generation: int, t_s: float, speed_mps: float) -> None:
        """Under the lock: the fields first, the generation last (the server may read unlocked)."""
        w = self._words
        w[ACK_T], w[ACK_SPEED], w[ACK_WALL] = t_s, speed_mps, time.time()
        w[ACK_GEN] = float(generation)
