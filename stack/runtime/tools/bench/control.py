"""Control bench cases: the DT solve (warm and cold, IPOPT and Fatrop) and TVLQR (Sec. IV-B-2).

The scene: a straight 3 m wide corridor along +x with disc obstacles (radius 0.3 m) every 4 m,
alternating 0.6 m left and right of the centreline, so that the straight line to every horizon
point passes within 0.3 m of a disc and the DT has to bend it. A *drive* is recorded once in
setup: every T = 0.2 s the robot advances 0.2 s along its latest DT trajectory and asks for the
horizon point 6 m ahead on the centreline (2 s at 3 m/s, v_max 4 m/s). Each timed call solves
the next recorded cycle, so the percentiles cover the drive:

``dt_solve``        warm-started from the previous cycle's result (as the loop runs), with the
                    configured solver (Fatrop by default)
``dt_solve_cold``   the same problems from the straight-line guess
``dt_solve_ipopt``, ``dt_solve_ipopt_cold``   the same with IPOPT, for the solver comparison
``tvlqr``           50 Hz gains along each cycle's trajectory
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np

from stack.control import DirectTranscription, TranscriptionProblem, TranscriptionResult, tvlqr
from stack.core import DistanceField, Pose2D, State
from stack.core.config import TranscriptionConfig, VehicleConfig
from stack.vehicle import bicycle

RESOLUTION_M = 0.05
CYCLES = 40
CONTROL_INTERVAL_S = 0.2
V_MAX = 4.0
LOOKAHEAD_M = 6.0
PATH_SPEED = 3.0


def corridor_field() -> DistanceField:
    """Distance field of a 40 x 3 m corridor (walls at y = +-1.5) with alternating discs."""
    origin = Pose2D(-2.0, -2.0, 0.0)
    h, w = int(4.0 / RESOLUTION_M), int(44.0 / RESOLUTION_M)
    cx = origin.x + (np.arange(w) + 0.5) * RESOLUTION_M
    cy = origin.y + (np.arange(h) + 0.5) * RESOLUTION_M
    gx, gy = np.meshgrid(cx, cy)
    d = 1.5 - np.abs(gy)
    for i, x in enumerate(np.arange(4.0, 41.0, 4.0)):
        y = 0.6 if i % 2 == 0 else -0.6
        d = np.minimum(d, np.hypot(gx - x, gy - y) - 0.3)
    return DistanceField(np.maximum(d, 0.0).astype(np.float32), RESOLUTION_M, origin)


def record_drive(solver: DirectTranscription) -> list[tuple[TranscriptionProblem, TranscriptionResult]]:
    """(problem, previous result) for every cycle of the drive."""
    field = corridor_field()
    wheelbase = VehicleConfig().wheelbase_m
    state = State(0.0, 0.0, 2.0, 0.0, 0.0)
    problem = TranscriptionProblem(state, State(LOOKAHEAD_M, 0.0, PATH_SPEED, 0.0, 0.0), field, V_MAX)
    prev = solver.solve(problem)
    cycles = []
    for c in range(1, CYCLES + 1):
        tr = prev.trajectory
        tau = c * CONTROL_INTERVAL_S - tr.t0
        j = min(int(tau / tr.dt), len(tr.inputs) - 1)
        x = bicycle.rk4_step(tr.states[j], tr.inputs[j], tau - j * tr.dt, wheelbase)
        problem = TranscriptionProblem(State.from_array(x),
                                       State(x[0] + LOOKAHEAD_M, 0.0, PATH_SPEED, 0.0, 0.0), field,
                                       V_MAX, t0=c * CONTROL_INTERVAL_S)
        cycles.append((problem, prev))
        res = solver.solve(problem, warm_start=prev)
        prev = res if res.ok else prev
    return cycles


def _dt_case(solver_name: str, warm: bool, compile: str = "cached") -> Callable[[], Callable[[], object]]:
    def setup() -> Callable[[], object]:
        solver = DirectTranscription(TranscriptionConfig(solver=solver_name, compile=compile))
        cycles = itertools.cycle(record_drive(solver))

        def run() -> object:
            problem, prev = next(cycles)
            return solver.solve(problem, warm_start=prev if warm else None)

        return run

    return setup


def _tvlqr_setup() -> Callable[[], object]:
    trajectories = itertools.cycle([prev.trajectory for _, prev in record_drive(DirectTranscription())])
    return lambda: tvlqr(next(trajectories))


CASES: dict[str, Callable[[], Callable[[], object]]] = {
    "dt_solve": _dt_case(TranscriptionConfig().solver, warm=True),
    "dt_solve_cold": _dt_case(TranscriptionConfig().solver, warm=False),
    # the same solves in CasADi's virtual machine (TranscriptionConfig.compile = "off")
    "dt_solve_uncompiled": _dt_case(TranscriptionConfig().solver, warm=True, compile="off"),
    "dt_solve_ipopt": _dt_case("ipopt", warm=True),
    "dt_solve_ipopt_cold": _dt_case("ipopt", warm=False),
    "tvlqr": _tvlqr_setup,
}
