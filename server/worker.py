"""The worker process: hosts the runtime so that trials never block the API (STYLE.md, point 12).

Started with multiprocessing's *spawn* context by ``server.supervisor``; it owns the running
trial's mutable state and talks to the server only through two queues, in the typed messages of
``server.messages`` (the protocol is drawn there): requests in (Start, Abort, SetVMax, SetGoal,
End, Estop, Clear, Stop), replies (Ack, EstopAck, ErrorReply) and events (Ready, Started, Status,
Maps, Finished, Failed; Scene and View for the 3D view) out. A Start with ``vehicle="vesc"`` runs
on the car (server/hardware.py, wall clock); End finishes such a trial for the operator to judge
(its summary's outcome is then None). A request of an unknown type, or one that fails to apply,
is logged and answered with an ErrorReply.

A heartbeat thread sends ``Heartbeat`` every ``heartbeat_s``: the supervisor kills a worker that
has sent nothing for ``Settings.worker_hang_timeout_s`` (a stopped process, or one wedged in a C call
that holds the GIL; a main thread looping in Python lets the heartbeat run: in the simulator the car
then stands still, on the car the VESC ``Watchdog`` brakes). Before ``Ready`` the worker runs one
short warm-up trial (``warm_up``): what a first trial would load with the GIL held (torch's
libraries: one call of ~0.7 s on a loaded machine) is loaded while no watchdog runs and no car
waits, so a healthy worker's heartbeat does not stall for that long afterwards. The worker
ignores SIGINT and SIGTERM: a Ctrl-C or a group SIGTERM reaches the server, which drains the queue
and stops the worker with ``Stop`` so that its trial is recorded, not lost.

The main thread runs one trial at a time; a command thread applies requests to the trial's
``Controls`` at once. The server's e-stop latch does not come as a request: the tracking tick
reads it from shared memory (``server.safety_channel``), so no thread here has to wake for it; it
is acknowledged there, and as an ``EstopAck`` event, by the 50 Hz tick that first reads it (that
tick commands the brake), so the ack time is when the brake took effect. The worker exits
when the server process dies (a kill -9 leaves no orphan running trials).
"""

from __future__ import annotations

import logging
import math
import os
import queue
import signal
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from server.messages import (
    Abort,
    Ack,
    Clear,
    End,
    ErrorReply,
    Estop,
    EstopAck,
    Failed,
    Finished,
    Heartbeat,
    Maps,
    Outbox,
    Ready,
    Reply,
    SetGoal,
    SetVMax,
    Start,
    Started,
    Status,
    Stop,
)
from server.safety_channel import SafetyChannel
from stack.runtime.loop import Controls, LiveStatus

log = logging.getLogger(__name__)

MAP_PERIOD_S = 1.0  # maps go out at most this often (wall clock)
PATH_POINTS = 60  # the smoothed path is decimated to at most this many points
PARENT_POLL_S = 0.25  # how often the command thread looks whether the server process still lives
HEARTBEAT_S = 0.05  # default period of the heartbeat (the supervisor passes its own)
# The warm-up trial: a learned prediction mode (torch), the planner's compiled kernels (numba) and
# the DT solver (CasADi), on the smallest world; no log, no controls.
WARM_UP = {"world": {"generator": "straight", "seed": 1}, "prediction": "zero-shot", "timeout_s": 0.5}


class WorkerControls(Controls):
    """Controls whose e-stop reports the first tracking tick that reads it (and so brakes).

    With a ``SafetyChannel`` the latch is read from the server's shared memory at every read (the
    tick's), so an e-stop reaches the loop without a message, and the first tick that reads an
    engagement acknowledges it there; the local flag (``Start.estop``, an ``Estop`` request) still
    brakes on its own."""

    def __init__(self, on_brake: Callable[[], None], channel: SafetyChannel | None = None,
                 where: Callable[[], tuple[float, float]] = lambda: (0.0, 0.0)) -> None:
        self._on_brake = on_brake
        self._channel = channel
        self._where = where  # (trial time [s], speed [m/s]) for the acknowledgement
        self._estop = False
        self._unacked = False
        super().__init__()

    @property
    def estop(self) -> bool:
        shared, first = False, None
        if self._channel is not None:
            shared, first = self._channel.read_at_tick(*self._where())
        if (self._estop and self._unacked) or first is not None:  # this tick now commands the brake
            self._unacked = False
            self._on_brake()
        return self._estop or shared

    @estop.setter
    def estop(self, value: bool) -> None:
        self._unacked = bool(value)
        self._estop = bool(value)

    def brake_from_latch(self) -> bool:
        """Brake at once through the platform (Controls.brake_now) when the shared latch holds an
        engagement no one has acknowledged, then acknowledge it; True when this did. Without such
        a platform (the real car, whose watchdog brakes through the VESC; a trial still setting up)
        the loop's next tick brakes and acknowledges."""
        brake = self.brake_now
        if self._channel is None or brake is None or (gen := self._channel.unacknowledged()) is None:
            return False
        t_s, speed = brake()
        if not self._channel.acknowledge(gen, t_s, speed):
            return False
        self._on_brake()
        return True


def _r(x: float, nd: int = 3) -> float:
    return round(float(x), nd)


class _Trial:
    """The running trial as the worker sees it: its controls and what its observer last saw."""

    def __init__(self, trial_id: int, events: Outbox, view: Callable[[LiveStatus], None] | None = None,
                 channel: SafetyChannel | None = None) -> None:
        self.id = trial_id
        self.events = events
        self.view = view  # the 3D view's feed (server.view_feed.ViewFeed), when the server has a view
        self.pending_estop: list[int] = []  # Estop request seqs waiting for the brake tick
        self.lock = threading.Lock()
        self.last_t_s = 0.0
        self.last_speed = 0.0
        self.controls = WorkerControls(self._braked, channel, lambda: (self.last_t_s, self.last_speed))
        self._last_wall: float | None = None
        self._last_sim = 0.0
        self._replan_hz = 0.0
        self._rtf = 0.0
        self._maps_wall = -math.inf
        self._maps_sent: tuple[int, int] | None = None

    def _braked(self) -> None:
        with self.lock:
            seqs, self.pending_estop = self.pending_estop, []
        self.events.put(EstopAck(tuple(seqs), self.id, time.time(), braking=True, t_s=self.last_t_s,
                                 speed_mps=self.last_speed))

    def observe(self, s: LiveStatus) -> None:
        now = time.perf_counter()
        if self._last_wall is not None and now > self._last_wall:
            dt = now - self._last_wall
            a = 0.3  # smoothing of the measured rates
            self._replan_hz = (1 - a) * self._replan_hz + a / dt if self._replan_hz else 1.0 / dt
            rtf = (s.t_s - self._last_sim) / dt
            self._rtf = (1 - a) * self._rtf + a * rtf if self._rtf else rtf
        self._last_wall, self._last_sim = now, s.t_s
        self.last_t_s, self.last_speed = s.t_s, s.speed_mps
        path = None
        if s.cycle is not None and s.cycle.plan.path is not None:
            xy = s.cycle.plan.path.xy
            path = [[_r(x, 2), _r(y, 2)] for x, y in xy[:: max(1, math.ceil(len(xy) / PATH_POINTS))]]
        self.events.put(Status(
            trial_id=self.id, t_s=_r(s.t_s), wall=time.time(),
            pose={"x": _r(s.pose.x), "y": _r(s.pose.y), "yaw": _r(s.pose.yaw, 4)},
            speed_mps=_r(s.speed_mps), v_max=_r(s.v_max), goal=[_r(s.goal_xy[0]), _r(s.goal_xy[1])],
            distance_to_goal_m=_r(s.distance_to_goal_m), path=path,
            stage_ms={k: _r(v) for k, v in s.stage_ms.items()},
            replan_hz=_r(self._replan_hz, 2), realtime_factor=_r(self._rtf, 2),
            goal_yaw=None if s.goal_yaw is None else _r(s.goal_yaw, 4),
        ))
        self._send_maps(s, now)
        if self.view is not None:
            self.view(s)

    def _send_maps(self, s: LiveStatus, now: float) -> None:
        if s.observed_map is None or now - self._maps_wall < MAP_PERIOD_S:
            return
        ident = (id(s.observed_map), id(s.planning_map))
        if ident == self._maps_sent:
            return
        from stack.runtime.telemetry import encode_grid

        self._maps_wall, self._maps_sent = now, ident
        planning = s.planning_map if s.planning_map is not None and s.planning_map is not s.observed_map else None
        self.events.put(Maps(self.id, _r(s.t_s), encode_grid(s.observed_map),
                             encode_grid(planning) if planning is not None else None))


class _State:
    """What the command thread and the main thread share: the trial that requests refer to."""

    def __init__(self, channel: SafetyChannel | None = None) -> None:
        self.trial: _Trial | None = None
        self.channel = channel  # the server's e-stop latch (server.safety_channel), when it gave one


Jobs = queue.Queue[tuple[_Trial, Start] | None]  # None: stop


def _seqs(msg: object) -> tuple[int, ...]:
    """The request id of a message the worker cannot apply, where it has one, for the error reply."""
    seq = msg.get("seq") if isinstance(msg, dict) else getattr(msg, "seq", None)
    return (seq,) if isinstance(seq, int) and not isinstance(seq, bool) else ()


def apply_request(msg: object, events: Outbox, jobs: Jobs, state: _State) -> Reply | None:
    """Apply one request at once; the reply to send now (an e-stop's comes from the brake tick)."""
    trial = state.trial
    match msg:
        case Start():  # the trial exists from here on, so later requests always find it
            view = None
            if msg.view:
                from server.view_feed import ViewFeed

                view = ViewFeed(msg.trial_id, events, msg.log_path)
            trial = _Trial(msg.trial_id, events, view, state.channel)
            trial.controls.estop = msg.estop
            if state.channel is not None:
                state.channel.begin_trial(msg.trial_id)
            state.trial = trial
            jobs.put((trial, msg))
            return None
        case Stop():
            jobs.put(None)
            if trial is not None:
                trial.controls.interrupt = True  # ends as interrupted, in its log as in the database
            return None
        case Estop(seq=seq):
            if trial is None:
                return EstopAck((seq,), None, time.time(), braking=False)
            with trial.lock:
                trial.pending_estop.append(seq)
            trial.controls.estop = True
            return None
        case Clear(seq=seq):
            if trial is not None:
                trial.controls.estop = False
            return Ack((seq,), trial.id if trial else None, time.time(), applied=trial is not None)
        case Abort() | SetVMax() | SetGoal() | End():
            ok = trial is not None and msg.trial_id == trial.id
            if ok and trial is not None:
                c = trial.controls
                match msg:
                    case Abort():
                        c.abort = True
                    case SetVMax(value=value):
                        c.v_max = float(value)
                    case SetGoal(xy=(x, y), yaw=yaw):
                        c.goal_yaw = None if yaw is None else float(yaw)  # before the position: taken with it
                        c.goal_xy = (float(x), float(y))
                    case End():
                        c.end = True
            return Ack((msg.seq,), trial.id if trial else None, time.time(), applied=ok)
        case _:
            log.error("unknown request %r: answered with an error", msg)
            return ErrorReply(_seqs(msg), time.time(), f"unknown request {type(msg).__name__}: {msg!r:.200}")


def _command_thread(commands: Any, events: Outbox, jobs: Jobs, state: _State) -> None:
    import multiprocessing

    parent = multiprocessing.parent_process()
    while True:
        try:
            msg = commands.get(timeout=PARENT_POLL_S)
        except queue.Empty:
            if parent is not None and not parent.is_alive():
                log.warning("the server process died; the worker exits")
                os._exit(3)
            continue
        except Exception as exc:  # it did not unpickle: a class this worker does not have, a bad payload
            log.error("unreadable request: %s", exc)
            events.put(ErrorReply((), time.time(), f"unreadable request: {type(exc).__name__}: {exc}"))
            continue
        try:
            reply = apply_request(msg, events, jobs, state)
        except Exception as exc:  # a malformed request (fields of the wrong kind): answered, not fatal
            log.error("request %r failed:\n%s", msg, traceback.format_exc())
            reply = ErrorReply(_seqs(msg), time.time(), f"{type(exc).__name__}: {exc}")
        if reply is not None:
            events.put(reply)


def _loop_ended(state: _State, trial: _Trial) -> None:
    """Tell the e-stop route that this trial's loop sends nothing more (SafetyChannel.end_trial)."""
    if state.channel is not None:
        state.channel.end_trial(trial.id)


def _brake_thread(state: _State) -> None:
    """Brakes the running trial's car as soon as the latch engages (WorkerControls.brake_from_latch):
    it sleeps on the channel's semaphore, not on the GIL, and needs it only to brake."""
    channel = state.channel
    if channel is None:
        return
    while True:
        channel.wait_engaged(PARENT_POLL_S)
        trial = state.trial
        if trial is not None:
            try:
                trial.controls.brake_from_latch()
            except Exception:  # never let the brake path die; the tick still brakes
                log.error("the e-stop brake thread failed:\n%s", traceback.format_exc())


def _heartbeat_thread(events: Outbox, period_s: float) -> None:
    pid = os.getpid()
    while True:
        events.put(Heartbeat(pid, time.monotonic()))
        time.sleep(period_s)


def warm_up(home: Path) -> float:
    """Run the warm-up trial (WARM_UP); its wall time [s]. A failure is logged, not fatal: the first
    trial then loads what it needs, inside the set-up bound (server.hang_watch)."""
    from server.specs import spec_from_dict
    from stack.runtime.trial import run_trial

    t0 = time.perf_counter()
    try:
        run_trial(spec_from_dict(WARM_UP), home=home)
    except Exception as exc:  # e.g. a package without the shipped model
        log.warning("the warm-up trial failed (%s: %s); the first trial loads what it needs",
                    type(exc).__name__, exc)
    wall_s = time.perf_counter() - t0
    log.info("warm-up trial: %.2f s", wall_s)
    return wall_s


def worker_main(commands: Any, events: Any, log_level: int = logging.INFO, *, home: Path,
                heartbeat_s: float = HEARTBEAT_S, channel: SafetyChannel | None = None) -> None:
    """Entry point of the worker process (spawned by the supervisor); ``home`` is the server's data
    dir (Settings.home), whose models the trials' learned prediction modes name; ``channel`` the
    server's e-stop latch in shared memory."""
    logging.basicConfig(level=log_level, format="%(levelname)s worker %(name)s: %(message)s")
    for sig in (signal.SIGINT, signal.SIGTERM):  # the server stops the worker (Stop), after draining
        signal.signal(sig, signal.SIG_IGN)
    from server.specs import spec_from_dict
    from stack.runtime.trial import run_trial  # the heavy import happens before Ready

    warm_up(home)
    jobs: Jobs = queue.Queue()
    state = _State(channel)
    threading.Thread(target=_command_thread, args=(commands, events, jobs, state), daemon=True,
                     name="worker-commands").start()
    threading.Thread(target=_brake_thread, args=(state,), daemon=True, name="worker-brake").start()
    events.put(Ready(os.getpid()))
    threading.Thread(target=_heartbeat_thread, args=(events, heartbeat_s), daemon=True,
                     name="worker-heartbeat").start()
    while True:
        item = jobs.get()
        if item is None:
            return
        trial, job = item
        events.put(Started(trial.id, time.time()))
        try:
            if job.vehicle == "vesc":
                from server.hardware import run_vesc_job

                summary = run_vesc_job(job.spec, job.log_path, trial.controls, trial.observe, home=home)
            else:
                log_path = Path(job.log_path) if job.log_path else None
                summary = run_trial(spec_from_dict(job.spec), log_path=log_path, controls=trial.controls,
                                    observer=trial.observe, pace=float(job.pace), home=home).summary()
            _loop_ended(state, trial)
            events.put(Finished(trial.id, summary))
        except Exception as exc:  # bad input that passed the API's checks, or a bug: the trial is an error
            _loop_ended(state, trial)
            log.error("trial %d failed:\n%s", trial.id, traceback.format_exc())
            events.put(Failed(trial.id, f"{type(exc).__name__}: {exc}"))
        finally:
            if state.trial is trial:
                state.trial = None
