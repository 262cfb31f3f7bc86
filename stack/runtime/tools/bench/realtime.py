"""The whole planning cycle, its DT part, and real-time factors of the simulated loop.

``planning_cycle`` replays the cycles of a recorded drive (no prediction, 3 m/s, s_bend:10011,
a drive that reaches its goal at 3 and 4 m/s):
each call runs one cycle (plan + DT + TVLQR) on that cycle's map and state, in order, so warm
starts chain as in the loop. ``dt_cycle`` times the DT part of the same cycles on its own: every
solver call one cycle made (the solve, and the nearer retry when it failed), on the problems the
replay recorded, so RRT's budget does not enter it. ``realtime_factors`` runs whole trials of the
same drive (no prediction and the zero-shot model, 3 and 4 m/s) and divides simulated by
wall-clock time of the loop, single process; with it, each configuration's DT failure rate.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import cycle

import numpy as np

from stack.control.transcription import DirectTranscription, TranscriptionProblem, TranscriptionResult
from stack.core import OccupancyGrid, State
from stack.core.config import StackConfig
from stack.runtime.control_cycle import ControlCycle
from stack.runtime.loop import LiveStatus
from stack.runtime.missions import MissionWorld, TrialSpec
from stack.runtime.trial import run_trial

DRIVE = TrialSpec(world=MissionWorld(generator="s_bend", seed=10011), v_max=3.0, prediction="none",
                  timeout_s=30.0, latency="budget")
REALTIME_MODES = ("none", "zero-shot")
REALTIME_SPEEDS = (3.0, 4.0)


def drive_spec(prediction: str, v_max: float) -> TrialSpec:
    """The reference drive with another prediction mode and speed limit."""
    return TrialSpec(world=DRIVE.world, v_max=v_max, prediction=prediction, timeout_s=DRIVE.timeout_s,
                     latency=DRIVE.latency)


def _recorded_cycles() -> list[tuple[OccupancyGrid, State, tuple[float, float], float]]:
    """(planning map, state, goal, t) of every replan of the reference drive."""
    frames: list[tuple[OccupancyGrid, State, tuple[float, float], float]] = []

    def keep(s: LiveStatus) -> None:
        if s.planning_map is not None and s.cycle is not None:
            frames.append((s.planning_map, _state_of(s), s.goal_xy, s.cycle.plan.t_s))

    run_trial(DRIVE, observer=keep)
    return frames


def _state_of(s: LiveStatus) -> State:
    return State(s.pose.x, s.pose.y, s.speed_mps, s.pose.yaw, s.steer_rad)


def _planning_cycle() -> Callable[[], object]:
    frames = _recorded_cycles()
    cc = ControlCycle(StackConfig(), np.random.default_rng(0))
    it = cycle(frames)

    def one() -> object:
        grid, state, goal, t = next(it)
        return cc.run(grid, state, goal, DRIVE.v_max, t)

    return one


class _Recording:
    """A DT solver that keeps every (problem, warm start) it was asked, by cycle."""

    def __init__(self, inner: DirectTranscription) -> None:
        self.inner = inner
        self.cycles: list[list[tuple[TranscriptionProblem, TranscriptionResult | None]]] = []

    def solve(self, problem: TranscriptionProblem,
              warm_start: TranscriptionResult | None = None) -> TranscriptionResult:
        if not self.cycles or self.cycles[-1][0][0].t0 != problem.t0:
            self.cycles.append([])
        self.cycles[-1].append((problem, warm_start))
        return self.inner.solve(problem, warm_start)


def _dt_cycle() -> Callable[[], object]:
    cc = ControlCycle(StackConfig(), np.random.default_rng(0))
    solver = cc.solver
    recording = _Recording(solver)
    cc.solver = recording  # type: ignore[assignment]  # duck-typed: the cycle only calls solve
    for grid, state, goal, t in _recorded_cycles():
        cc.run(grid, state, goal, DRIVE.v_max, t)
    it = cycle(recording.cycles)

    def one() -> object:
        return [solver.solve(problem, warm) for problem, warm in next(it)]

    return one


CASES: dict[str, Callable[[], Callable[[], object]]] = {"planning_cycle": _planning_cycle, "dt_cycle": _dt_cycle}


def realtime_factors(repeats: int = 3) -> dict[str, dict[str, float]]:
    """Per configuration (``loop_<mode>_<v>mps``): the median real-time factor of ``repeats``
    whole trials (simulated / wall-clock seconds of the loop; world, model and solver
    construction excluded), and over those trials the DT failure rate (failed / all solver
    calls), failed DT solves and solver calls per replanning cycle, and how many reached the goal."""
    out: dict[str, dict[str, float]] = {}
    for mode in REALTIME_MODES:
        for v in REALTIME_SPEEDS:
            results = [run_trial(drive_spec(mode, v)) for _ in range(repeats)]
            solves = sum(r.metrics.dt_solves for r in results)
            failures = sum(r.metrics.dt_failures for r in results)
            cycles = max(sum(r.metrics.replans for r in results), 1)
            out[f"loop_{mode.replace('-', '_')}_{v:g}mps"] = {
                "realtime_factor": float(np.median([r.metrics.realtime_factor for r in results])),
                "dt_failure_rate": failures / solves if solves else 0.0,
                "dt_failures_per_cycle": failures / cycles,
                "dt_solves_per_cycle": solves / cycles,
                "successes": float(sum(r.outcome.value == "success" for r in results)),
                "trials": float(repeats),
            }
    return out
