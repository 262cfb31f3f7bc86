"""The hang watchdog's rule (server/hang_watch.py) with explicit times, and the first tick's time as
the worker's shared memory carries it (server/safety_channel.py): the plain timeout whenever a
trial drives or none runs, the set-up bound only between a trial's dispatch and its first tick;
neither the watchdog nor the e-stop waits on the shared memory's lock."""

from __future__ import annotations

import math
import multiprocessing as mp
import time

from hypothesis import given
from hypothesis import strategies as st

from server.hang_watch import HangWatch
from server.safety_channel import SafetyChannel

TIMEOUT_S, SETUP_S = 0.4, 5.0


def watch(seen: float = 100.0) -> HangWatch:
    return HangWatch(TIMEOUT_S, SETUP_S, seen=seen)


def test_idle_a_worker_silent_past_the_timeout_is_hung() -> None:
    w = watch()
    assert w.check(100.39, None) is None
    hang = w.check(100.41, None)
    assert hang is not None and hang.phase == "idle" and hang.allowed_s == TIMEOUT_S
    assert math.isclose(hang.silent_s, 0.41)


def test_in_set_up_the_set_up_bound_applies_and_a_stopped_worker_is_still_caught() -> None:
    w = watch()
    w.dispatched(7)
    assert w.check(100.41, None) is None  # a long C call in set-up: the car is at rest
    assert w.check(104.99, None) is None
    hang = w.check(105.01, None)  # stopped in set-up: caught at the set-up bound
    assert hang is not None and hang.phase == "setup" and hang.allowed_s == SETUP_S


def test_from_the_first_tick_the_plain_timeout_counts_from_that_tick_at_the_latest() -> None:
    w = watch()
    w.dispatched(7)
    first_tick = 101.5  # set-up was silent 1.5 s, then the loop ticked
    assert w.check(101.6, first_tick) is None  # the heartbeat that follows the long call is on its way
    hang = w.check(first_tick + 0.41, first_tick)  # stopped right after its first tick
    assert hang is not None and hang.phase == "driving" and hang.allowed_s == TIMEOUT_S


def test_a_driving_trial_gets_the_plain_timeout_from_its_last_message() -> None:
    w = watch()
    w.dispatched(7)
    w.heard(110.0)
    assert w.check(110.39, 101.0) is None
    hang = w.check(110.41, 101.0)
    assert hang is not None and hang.phase == "driving"


def test_an_unreadable_tick_counts_as_driving() -> None:
    w = watch()
    w.dispatched(7)
    hang = w.check(100.41, -math.inf)  # the lock was held (a worker stopped inside a tick)
    assert hang is not None and hang.phase == "driving"


def test_after_the_trial_ends_the_plain_timeout_applies_again() -> None:
    w = watch()
    w.dispatched(7)
    w.ended()
    hang = w.check(100.41, None)
    assert hang is not None and hang.phase == "idle"


@given(seen=st.floats(0, 1e4), silence=st.floats(0, 100), tick_after=st.floats(0, 100),
       dispatched=st.booleans())
def test_a_car_that_moved_never_gets_more_than_the_timeout(seen: float, silence: float, tick_after: float,
                                                           dispatched: bool) -> None:
    """Whenever a trial has ticked (or none runs), a worker silent for more than the timeout since
    its last message and since the first tick is hung; none is ever hung before the timeout."""
    w = watch(seen)
    if dispatched:
        w.dispatched(1)
    first_tick = seen + tick_after
    now = seen + silence
    if now < first_tick:  # the tick cannot lie in the future
        return
    hang = w.check(now, first_tick)
    if now - max(seen, first_tick) > TIMEOUT_S:
        assert hang is not None
    if silence <= TIMEOUT_S:
        assert hang is None


# ---------------------------------------------------------------- the first tick in shared memory


def test_the_channel_carries_the_first_ticks_time_for_its_trial_only() -> None:
    ch = SafetyChannel(mp.get_context("spawn"))
    assert ch.first_tick(3) is None
    ch.begin_trial(3)
    assert ch.first_tick(3) is None
    before = time.monotonic()
    ch.read_at_tick(0.0, 0.0)
    first = ch.first_tick(3)
    assert first is not None and before <= first <= time.monotonic()
    ch.read_at_tick(0.02, 0.1)
    assert ch.first_tick(3) == first  # the first tick's time, not the latest
    assert ch.first_tick(4) is None  # the next trial, dispatched but not begun in the worker
    ch.begin_trial(4)
    assert ch.first_tick(4) is None


def test_the_watchdog_never_waits_on_the_channels_lock() -> None:
    """A worker stopped (or killed) inside a tick keeps the lock: the watchdog reads 'driving'."""
    ch = SafetyChannel(mp.get_context("spawn"))
    ch.begin_trial(3)
    ch._lock.acquire()
    try:
        assert ch.first_tick(3) == -math.inf
    finally:
        ch._lock.release()


def test_the_estop_engages_even_when_a_dead_worker_kept_the_lock() -> None:
    """A worker killed inside a tick never releases the lock: the e-stop route (on the event loop)
    must still engage the latch, and its next tick, in a new worker or this one, reads it."""
    ch = SafetyChannel(mp.get_context("spawn"))
    ch.begin_trial(3)
    ch._lock.acquire()  # held for good, as by a killed worker
    generation = ch.engage()
    assert generation == 1 and ch.loop_state() == (3, False, False) and ch.ack(generation) is None
    ch._lock.release()
    assert ch.read_at_tick(0.5, 1.2) == (True, generation)
    ack = ch.ack(generation)
    assert ack is not None and (ack.generation, ack.t_s, ack.speed_mps) == (generation, 0.5, 1.2)
    ch.release()
    assert ch.read_at_tick(0.52, 1.1) == (False, None)
