"""Safety between the autonomy loop and the car: a priority command mux, the e-stop latch, a watchdog.

CommandMux (after the racecar's ackermann_cmd_mux): every source holds its latest command;
the highest-priority source that holds one drives the car, operator e-stop > safety (the
watchdog) > autonomy. E-stop and safety hold a brake until they are released (the e-stop latch:
it brakes until cleared). Every command sent is capped at the trial's v_max forwards and at
``v_reverse_max`` backwards (the recovery manoeuvre); with no source the car brakes. The mux
is the only writer to the vehicle, so nothing bypasses the priorities.

Watchdog: a thread that every ``watchdog_period_s`` checks that the loop ticked within
``loop_deadline_s`` (the loop calls ``kick()`` each tracking tick) and that the link monitor has
no fault (a silent, closed or faulted VESC link). On the first failure it engages the mux's
safety source with the reason and stays tripped until ``reset()``. The brake therefore goes out
at most ``loop_deadline_s + watchdog_period_s`` (+ scheduling) after a stall, and
``link_timeout_s + watchdog_period_s`` after the link goes quiet; SafetyConfig and
HardwareConfig keep both under ``brake_bound_s`` (100 ms). It also mirrors an e-stop flag (the
operator's Controls.estop) into the latch, so an e-stop reaches the car even if the loop hangs.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from enum import IntEnum
from typing import Protocol

from stack.core import DriveCommand
from stack.core.config import SafetyConfig
from stack.vehicle.interface import Vehicle

log = logging.getLogger(__name__)


class Source(IntEnum):
    """Command sources; a higher value wins."""

    AUTONOMY = 0
    SAFETY = 1
    ESTOP = 2


class CommandMux:
    """Selects what the car gets from the sources by priority; thread-safe."""

    def __init__(self, vehicle: Vehicle, v_max: float, v_reverse_max: float = 1.0) -> None:
        self.vehicle = vehicle
        self.v_reverse_max = float(v_reverse_max)
        self._lock = threading.Lock()
        self._v_max = 0.0
        self.v_max = v_max
        self._held: dict[Source, DriveCommand] = {}
        self._reasons: dict[Source, str] = {}
        self.output: DriveCommand = DriveCommand(0.0, 0.0, brake=True)
        self.output_source: Source | None = None

    @property
    def v_max(self) -> float:
        """The speed cap on every command [m/s]."""
        return self._v_max

    @v_max.setter
    def v_max(self, value: float) -> None:
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"v_max must be a positive number, got {value!r}")
        self._v_max = float(value)

    def submit(self, source: Source, command: DriveCommand) -> DriveCommand:
        """Hold ``command`` for ``source`` and send what wins; returns what was sent."""
        with self._lock:
            self._held[source] = command
            return self._apply()

    def engage(self, source: Source, reason: str) -> DriveCommand:
        """Make ``source`` hold a brake (e-stop, watchdog) until ``release``."""
        if source == Source.AUTONOMY:
            raise ValueError("autonomy submits commands; only SAFETY and ESTOP engage a brake")
        with self._lock:
            self._held[source] = DriveCommand(0.0, self.output.steering_rad, brake=True)
            self._reasons[source] = reason
            log.warning("%s engaged: %s", source.name.lower(), reason)
            return self._apply()

    def release(self, source: Source) -> DriveCommand:
        """Drop ``source``'s command; the next source in priority (or a brake) takes over."""
        with self._lock:
            self._held.pop(source, None)
            self._reasons.pop(source, None)
            return self._apply()

    def engaged(self, source: Source) -> bool:
        with self._lock:
            return source in self._held

    def reason(self, source: Source) -> str | None:
        with self._lock:
            return self._reasons.get(source)

    @property
    def estopped(self) -> bool:
        return self.engaged(Source.ESTOP)

    def _apply(self) -> DriveCommand:
        if self._held:
            source = max(self._held)
            cmd = self._held[source]
        else:
            source, cmd = None, DriveCommand(0.0, self.output.steering_rad, brake=True)
        if not cmd.brake:
            cmd = DriveCommand(min(max(cmd.speed_mps, -self.v_reverse_max), self._v_max),
                               cmd.steering_rad)
        self.output, self.output_source = cmd, source
        self.vehicle.send(cmd)
        return cmd


class LinkMonitor(Protocol):
    """Something whose link can fail (VescVehicle)."""

    def link_fault(self) -> str | None:
        """Why the link cannot be trusted now, or None."""
        ...


class Watchdog:
    """Brakes through the mux when the loop stalls or the link fails; runs in its own thread."""

    def __init__(self, mux: CommandMux, config: SafetyConfig | None = None, *, link: LinkMonitor | None = None,
                 estop_flag: Callable[[], bool] | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.mux = mux
        self.config = config if config is not None else SafetyConfig()
        self.link = link
        self.estop_flag = estop_flag
        self._clock = clock
        self._last_kick: float | None = None  # the loop check is armed by the first kick
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="watchdog", daemon=True)
        self.reason: str | None = None
        self.tripped_at: float | None = None  # clock time of the trip [s]

    @property
    def tripped(self) -> bool:
        return self.reason is not None

    def kick(self) -> None:
        """The loop's heartbeat: call it every tracking tick."""
        self._last_kick = self._clock()

    def disarm(self) -> None:
        """Stop expecting kicks (the loop ends or waits on purpose)."""
        self._last_kick = None

    def start(self) -> Watchdog:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)

    def __enter__(self) -> Watchdog:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def reset(self) -> None:
        """Clear a trip (the operator decided to go on) and release the safety brake."""
        self.reason = self.tripped_at = None
        self._last_kick = None
        self.mux.release(Source.SAFETY)

    def check(self) -> str | None:
        """One check (the thread calls this every period); returns the trip reason, if any."""
        now = self._clock()
        if self.estop_flag is not None:
            flag = bool(self.estop_flag())
            if flag and not self.mux.estopped:
                self.mux.engage(Source.ESTOP, "operator e-stop")
            elif not flag and self.mux.estopped:
                self.mux.release(Source.ESTOP)
                log.info("e-stop cleared")
        if self.tripped:
            return self.reason
        kick = self._last_kick
        reason = None
        if kick is not None and now - kick > self.config.loop_deadline_s:
            reason = f"control loop missed its deadline: no tick for {(now - kick) * 1e3:.0f} ms"
        elif self.link is not None:
            fault = self.link.link_fault()
            if fault is not None:
                reason = f"link: {fault}"
        if reason is not None:
            self.reason, self.tripped_at = reason, now
            self.mux.engage(Source.SAFETY, reason)
        return reason

    def _run(self) -> None:
        period = self.config.watchdog_period_s
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                self.check()
            except Exception:  # a failing check must not kill the watchdog: brake and go on
                log.exception("watchdog check failed")
                if not self.tripped:
                    self.reason, self.tripped_at = "watchdog check raised", self._clock()
                    self.mux.engage(Source.SAFETY, self.reason)
            next_t += period
            delay = next_t - time.monotonic()
            if delay < 0:
                next_t = time.monotonic()
            self._stop.wait(max(delay, 0.0))
