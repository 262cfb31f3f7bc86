"""The e-stop brakes the simulated car at once, not at the loop's next tick (issue 22).

In the simulator the 50 Hz tick runs between the replan's computations, so an e-stop that waited
for it waited for the replan in progress. The worker's brake thread sleeps on the safety channel's
semaphore and brakes through ``Controls.brake_now`` (SimPlatform.brake_now) as soon as the latch
engages; a tick that computed a drive command before the latch engaged must not overwrite that
brake (SimPlatform.send re-reads the latch under the same lock)."""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading
from typing import Any

from netwait import wait_for

from server.messages import EstopAck
from server.safety_channel import SafetyChannel
from server.worker import _brake_thread, _State, _Trial
from stack.core import DriveCommand
from stack.core.config import StackConfig
from stack.runtime.latency import LatencyRecorder
from stack.runtime.simulated import SimPlatform
from stack.world.spec import load_world


class _Events:
    """The worker's outbox as the supervisor would drain it."""

    def __init__(self) -> None:
        self.q: queue.Queue[Any] = queue.Queue()

    def put(self, msg: Any) -> None:
        self.q.put(msg)

    def acks(self) -> list[EstopAck]:
        out = []
        while not self.q.empty():
            msg = self.q.get()
            if isinstance(msg, EstopAck):
                out.append(msg)
        return out


def _driving_trial(channel: SafetyChannel, events: _Events, speed: float = 2.0) -> tuple[_Trial, SimPlatform]:
    trial = _Trial(7, events, None, channel)
    channel.begin_trial(7)
    platform = SimPlatform(load_world("straight:1"), StackConfig(), 0, LatencyRecorder("budget"), trial.controls)
    platform.vehicle.reset(platform.vehicle.pose(), v=speed)
    platform.send(DriveCommand(speed, 0.0), 3.0)
    platform.vehicle.step(0.1)
    assert platform.vehicle.state().v > 1.0 and not platform.vehicle.command.brake
    return trial, platform


def test_the_channel_wakes_on_an_engagement_and_is_acknowledged_once() -> None:
    ch = SafetyChannel(mp.get_context("spawn"))
    assert not ch.wait_engaged(0.01)  # nothing engaged: it times out
    assert ch.unacknowledged() is None
    gen = ch.engage()
    assert ch.wait_engaged(1.0)
    assert ch.unacknowledged() == gen
    assert ch.acknowledge(gen, 1.5, 2.0)
    assert not ch.acknowledge(gen, 1.6, 1.9)  # once only
    assert ch.unacknowledged() is None
    assert ch.read_at_tick(1.6, 1.9) == (True, None)  # the tick sees the latch, but does not acknowledge again
    ack = ch.ack(gen)
    assert ack is not None and (ack.t_s, ack.speed_mps) == (1.5, 2.0)
    ch.release()
    gen2 = ch.engage()
    ch.release()
    assert not ch.acknowledge(gen2, 2.0, 0.0)  # released before anyone braked: nothing to acknowledge


def test_brake_from_the_latch_brakes_the_car_and_acknowledges_with_its_speed() -> None:
    ch = SafetyChannel(mp.get_context("spawn"))
    events = _Events()
    trial, platform = _driving_trial(ch, events)
    assert not trial.controls.brake_from_latch()  # not engaged: nothing happens
    assert not platform.vehicle.command.brake
    gen = ch.engage()
    v = platform.vehicle.state().v
    assert trial.controls.brake_from_latch()
    assert platform.vehicle.command.brake
    ack = ch.ack(gen)
    assert ack is not None and abs(ack.speed_mps - v) < 1e-9 and ack.t_s == platform.vehicle.time_s
    assert len(events.acks()) == 1  # the stream and the logs hear of it too
    # a tick that computed a drive command before the latch engaged sends the brake instead
    sent = platform.send(DriveCommand(2.0, 0.1), 3.0)
    assert sent.brake and platform.vehicle.command.brake
    platform.vehicle.step(1.0)
    assert platform.vehicle.state().v < 0.01  # 2 m/s braked to rest within a second


def test_the_brake_thread_brakes_while_the_loop_is_busy_elsewhere() -> None:
    """No tick runs here at all (the test thread stands for a replan in progress): the brake
    thread alone commands the brake and acknowledges the engagement."""
    ch = SafetyChannel(mp.get_context("spawn"))
    events = _Events()
    trial, platform = _driving_trial(ch, events)
    state = _State(ch)
    state.trial = trial
    threading.Thread(target=_brake_thread, args=(state,), daemon=True).start()
    gen = ch.engage()
    ack = wait_for(lambda: ch.ack(gen), 10.0, "the brake thread's acknowledgement", 0.001)
    assert platform.vehicle.command.brake
    assert ack.speed_mps > 1.0  # the speed it braked from
    ch.release()
    platform.send(DriveCommand(2.0, 0.0), 3.0)  # cleared: the loop drives again
    assert not platform.vehicle.command.brake
    gen2 = ch.engage()  # and a second engagement brakes again
    wait_for(lambda: ch.ack(gen2), 10.0, "the second acknowledgement", 0.001)
    assert platform.vehicle.command.brake


def test_without_a_platform_brake_the_tick_acknowledges() -> None:
    """A trial still setting up (or the real car, whose watchdog brakes through the VESC) has no
    ``brake_now``: the brake thread leaves the engagement to the loop's next tick."""
    ch = SafetyChannel(mp.get_context("spawn"))
    events = _Events()
    trial = _Trial(8, events, None, ch)
    ch.begin_trial(8)
    gen = ch.engage()
    assert not trial.controls.brake_from_latch()
    assert ch.ack(gen) is None
    assert trial.controls.estop  # the tick reads it ...
    assert ch.ack(gen) is not None  # ... and acknowledges


def test_the_channel_says_when_the_trials_loop_ended() -> None:
    """Between a loop's end and its result no tick comes: the e-stop route must not wait for one
    (it answered "not acknowledged" after 0.5 s in the soak before this)."""
    ch = SafetyChannel(mp.get_context("spawn"))
    assert ch.loop_state() == (-1, False, False)
    ch.begin_trial(5)
    ch.read_at_tick(0.0, 0.0)
    assert ch.loop_state() == (5, True, False)
    ch.end_trial(5)
    assert ch.loop_state() == (5, True, True)
    ch.begin_trial(6)  # the next trial's loop has not ended
    assert ch.loop_state() == (6, False, False)


def test_the_simulated_car_brakes_when_its_loop_ends() -> None:
    ch = SafetyChannel(mp.get_context("spawn"))
    _, platform = _driving_trial(ch, _Events())
    platform.close()
    assert platform.vehicle.command.brake


def test_a_closed_platform_is_not_kept_alive_by_the_controls() -> None:
    import gc
    import weakref

    ch = SafetyChannel(mp.get_context("spawn"))
    trial, platform = _driving_trial(ch, _Events())
    platform.close()
    assert trial.controls.brake_now is None
    ref = weakref.ref(platform)
    gc.disable()  # freed by reference counting alone, not by a later full collection
    try:
        del platform
        assert ref() is None
    finally:
        gc.enable()
