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
    TICKED       1.0 once that trial's loop has ticked (it brakes from its first tick otherwise)
    ACK_GEN      the engagement the worker last acknowledged
    ACK_T, ACK_SPEED, ACK_WALL   the acknowledging tick: trial time [s], speed [m/s], time.time()

The ordinary messages (``Estop``, ``Clear``, ``EstopAck`` in server.messages) still flow: the
acknowledgement goes out on the event queue too, for the stream and the logs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

ENGAGED, GENERATION, TRIAL, TICKED, ACK_GEN, ACK_T, ACK_SPEED, ACK_WALL = range(8)
WORDS = 8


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
        self._words = ctx.RawArray("d", WORDS)
        self._words[TRIAL] = -1.0

    # ------------------------------------------------------------------ server side

    def engage(self) -> int:
        """Engage the latch; the generation this engagement is acknowledged under."""
        with self._lock:
            w = self._words
            w[GENERATION] += 1.0
            w[ENGAGED] = 1.0
            return int(w[GENERATION])

    def release(self) -> None:
        with self._lock:
            self._words[ENGAGED] = 0.0

    def loop_state(self) -> tuple[int, bool]:
        """(the trial the worker's loop runs, whether it has ticked)."""
        with self._lock:
            return int(self._words[TRIAL]), bool(self._words[TICKED])

    def ack(self, generation: int) -> BrakeAck | None:
        """The acknowledgement of ``generation`` (or of a later engagement), if a tick wrote one."""
        with self._lock:
            w = self._words
            if int(w[ACK_GEN]) < generation:
                return None
            return BrakeAck(int(w[ACK_GEN]), w[ACK_T], w[ACK_SPEED], w[ACK_WALL])

    # ------------------------------------------------------------------ worker side

    def begin_trial(self, trial_id: int) -> None:
        """A trial's loop is about to run: it has not ticked yet."""
        with self._lock:
            self._words[TRIAL], self._words[TICKED] = float(trial_id), 0.0

    def read_at_tick(self, t_s: float, speed_mps: float) -> tuple[bool, int | None]:
        """Called by the tracking tick before it commands: (engaged, the generation it is the first
        to read, which it now acknowledges here, or None)."""
        with self._lock:
            w = self._words
            w[TICKED] = 1.0
            if not w[ENGAGED]:
                return False, None
            gen = int(w[GENERATION])
            if int(w[ACK_GEN]) >= gen:
                return True, None
            w[ACK_T], w[ACK_SPEED], w[ACK_WALL] = t_s, speed_mps, time.time()
            w[ACK_GEN] = float(gen)
            return True, gen
