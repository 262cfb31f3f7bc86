"""The whole planning cycle, and real-time factors of the simulated loop.

``planning_cycle`` replays the cycles of a recorded drive (no prediction, 3 m/s, s_bend:10011,
a drive that reaches its goal at 3 and 4 m/s):
each call runs one cycle (plan + DT + TVLQR) on that cycle's map and state, in order, so warm
starts chain as in the loop. ``realtime_factors`` runs whole trials and divides simulated by
wall-clock time of the loop, single process.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import cycle

import numpy as np

from stack.core import OccupancyGrid, State
from stack.core.config import StackConfig
from stack.runtime.control_cycle import ControlCycle
from stack.runtime.loop import LiveStatus
from stack.runtime.missions import MissionWorld, TrialSpec
from stack.runtime.trial import run_trial

DRIVE = TrialSpec(world=MissionWorld(generator="s_bend", seed=10011), v_max=3.0, prediction="none",
                  timeout_s=30.0, latency="budget")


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


CASES: dict[str, Callable[[], Callable[[], object]]] = {"planning_cycle": _planning_cycle}


def realtime_factors(repeats: int = 3) -> dict[str, float]:
    """Simulated seconds per wall-clock second of the loop (median of ``repeats`` whole trials;
    world and solver construction excluded), by configuration."""
    out: dict[str, float] = {}
    for label, spec in (("loop_none_3mps", DRIVE),
                        ("loop_none_4mps", TrialSpec(world=DRIVE.world, v_max=4.0, timeout_s=30.0,
                                                     latency="budget"))):
        factors = [run_trial(spec).metrics.realtime_factor for _ in range(repeats)]
        out[label] = float(np.median(factors))
    return out
