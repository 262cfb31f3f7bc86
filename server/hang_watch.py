"""The hang watchdog's rule: when a silent worker is declared hung (docs/reliability.md).

A worker that sends nothing (its heartbeat thread included) for ``timeout_s`` is hung, with one
exception: a trial's set-up, from its dispatch until its loop's first tracking tick, when the car
is at rest (the loop has commanded nothing yet). Set-up may hold the GIL in one C call for longer
than the timeout on a loaded machine (a map world's distance field for the collision check and its
route solves: 0.1-0.25 s each at a load average of 10), which stops the heartbeat thread with it;
a car that has not moved needs no brake, so the allowed silence is then ``setup_timeout_s``. From
the first tick on, the plain timeout counts again, from that tick at the latest, so that the tick
which ends a long set-up is not itself taken for a hang. The first tick's time comes from the
worker's shared memory (server.safety_channel), not from a message: a message would wait for the
worker's GIL, which is what a long step holds.

Pure: times are arguments (``time.monotonic()`` of this host: the worker writes the tick's time on
the same clock).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Phase = Literal["idle", "setup", "driving"]


@dataclass(frozen=True, slots=True)
class Hang:
    """A worker declared hung: how long it had sent nothing, and what its trial was doing."""

    silent_s: float  # since the last message read from it [s]
    phase: Phase  # idle: no trial; setup: dispatched, the car at rest; driving: its loop had ticked
    allowed_s: float  # the silence allowed in that phase [s]


@dataclass(slots=True)
class HangWatch:
    """The watchdog's state for one worker process."""

    timeout_s: float  # the allowed silence while a trial drives, or with no trial (Settings.worker_hang_timeout_s)
    setup_timeout_s: float  # the allowed silence in a trial's set-up (Settings.worker_setup_timeout_s)
    seen: float  # when the supervisor last read anything from the worker [s, monotonic]
    trial_id: int | None = None  # the trial dispatched to it and not yet ended

    def heard(self, now: float) -> None:
        self.seen = now

    def dispatched(self, trial_id: int) -> None:
        """A trial was handed to the worker: its set-up starts (until its first tick)."""
        self.trial_id = trial_id

    def ended(self) -> None:
        """The trial is over (or the worker died): no set-up is in progress."""
        self.trial_id = None

    def phase(self, first_tick: float | None) -> Phase:
        """``first_tick``: when the trial's loop first ticked [s, monotonic], None before."""
        if self.trial_id is None:
            return "idle"
        return "setup" if first_tick is None else "driving"

    def check(self, now: float, first_tick: float | None) -> Hang | None:
        """The hang, if the worker is hung at ``now``; ``first_tick`` as for ``phase`` (-inf when
        it cannot be read at once: driving, the safe side)."""
        phase = self.phase(first_tick)
        silent_s = now - self.seen
        if phase == "setup":
            return Hang(silent_s, phase, self.setup_timeout_s) if silent_s > self.setup_timeout_s else None
        counted_from = max(self.seen, first_tick) if phase == "driving" and first_tick is not None else self.seen
        if now - counted_from > self.timeout_s:
            return Hang(silent_s, phase, self.timeout_s)
        return None
