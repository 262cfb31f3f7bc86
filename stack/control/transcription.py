"""Direct transcription from the current state to the horizon point (Sec. IV-B-2, eq. 4).

After Basescu & Moore 2020 (direct NMPC, one free knot spacing): N knots x_k, N-1 inputs u_k held
over each interval, one dt, minimising  J = sum_k u_k' R_c u_k + dt  subject to

    x_{k+1} = RK4(x_k, u_k, dt)         one classical RK4 step of the bicycle per interval
    x_0 = x(now),  |x_{N-1} - x_goal| <= delta_f componentwise (heading: cos(th - th_g) >= cos tol)
    u, v in [v_min, v_max], delta, dt within their bounds,  d(x_k, y_k) >= r_obs (k >= 1)

(with ``clearance_per_speed_s`` = c > 0, a deviation: d(x_k, y_k) >= r_obs + c v_k, README).
Deviations on by default (README, docs/deviations.md): J also holds the knots to the smoothed path
where it runs through mapped space, + path_weight * sum_k e_k^2 with e_k the knot's signed offset
from it (a second window parameter, window.py ``path_offset_values``); and when the horizon point
is the trial's goal the last knot keeps only the position box, with a heading within 90 degrees.

RK4, not Hermite-Simpson: the inputs are piecewise constant (the tracker holds u between
knots, Trajectory stores N-1 inputs), which is what an RK4 step integrates exactly to 4th order;
Hermite-Simpson would add N-1 midpoint states and a piecewise-linear input for no gain at N = 10.
The defect is the same ``bicycle.rk4_step`` the tests and TVLQR use. The heading condition in
cosine form is smooth and needs no angle wrap. With ``check_midpoints`` the clearance is also
required at each interval's RK4 half step (a point of stage k only, so the structure holds).

The solver is built once per config and reused: the start state, goal heading and the local
clearance window (window.py) are parameters; the box bounds (v_max, goal box, window box) are
the solver's lbx/ubx inputs. Variables are ordered stage-wise (x_k with dt as a sixth state,
u_k) and constraints as [gap_k, path_k], so Fatrop's structure detection accepts the same NLP.

Measured on this 2-core machine with ``prednav bench`` (stack/runtime/tools/bench/control.py: a 40-cycle
receding-horizon drive through a corridor with alternating discs, horizon point 6 m ahead,
v_max 4 m/s; 60 timed calls after warm-up; the machine is shared: a run under heavier load
read warm p50/p99 Fatrop 6.0/9.8 ms vs IPOPT 9.7/14.3 ms, the same ratio):

    solver  start  iterations p50 (max)  p50 / p95 / p99 [ms]
    Fatrop  warm    9 (17)               4.2 / 5.9 / 6.9
    Fatrop  cold   14.5                  5.8 / 6.9 / 7.0
    IPOPT   warm    8.5 (14)             6.5 / 8.9 / 10.0   (primal + duals, mu_init 1e-4)
    IPOPT   cold   14                    9.2 / 11.0 / 11.3

Fatrop is the default (``TranscriptionConfig.solver``): about 1.5x faster per solve at equal
iteration counts (its Riccati-based linear algebra on the stage structure). It takes no dual
warm start and reports failures only as a numeric flag (SOLVER_ERROR unless at the iteration
limit), and it loops on NaN parameters, so non-finite windows are refused before the call; IPOPT
stays selectable and is tested alongside it. ``expand=True`` on the whole NLP was 3-4x slower
than this MX graph (SX call nodes copy the 4096-value window into every interpolant derivative
call), so the dynamics are expanded SX functions and the interpolant is one MX call per point.
A failed solve returns a status and the braking fallback (fallback.py); it never raises.
Each solve starts from the smoothed path the horizon point lies on when the problem carries it
(guess.py, ``TranscriptionConfig.initial_guess``): the previous solution shifted in time failed
2.6x as many solvable problems on real-building drives (docs/bench/dt.md).
"""

from __future__ import annotations

import contextlib
import enum
import fcntl
import logging
import math
import os
import pathlib
import shlex
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import casadi as ca
import cv2
import numpy as np
from numpy.typing import NDArray

from stack.control.fallback import brake_along
from stack.control.guess import along_path, straight
from stack.control.window import ClearanceWindow, extract_window, path_offset_values
from stack.core import ConfigError, DistanceField, Path, State, Trajectory
from stack.core.config import TranscriptionConfig, VehicleConfig
from stack.vehicle import bicycle

log = logging.getLogger(__name__)

JIT_NAME = "prednav_dt_nlp"  # TranscriptionConfig.compile = "cached": the generated source's name
NX = 6  # stage state: [x, y, v, theta, delta, dt]
NU = 2

_Option = bool | int | float | str
_SolverOptions = dict[str, _Option | list[bool] | dict[str, _Option]]  # nlpsol's opts


class SolveStatus(enum.Enum):
    SUCCESS = "success"
    INFEASIBLE = "infeasible"
    ITERATION_LIMIT = "iteration_limit"
    NUMERICAL_ERROR = "numerical_error"  # NaN/Inf in the iterates or the answer
    SOLVER_ERROR = "solver_error"  # CasADi raised or returned an unknown status


_UNIFIED = {
    "SOLVER_RET_SUCCESS": SolveStatus.SUCCESS,
    "SOLVER_RET_INFEASIBLE": SolveStatus.INFEASIBLE,
    "SOLVER_RET_LIMITED": SolveStatus.ITERATION_LIMIT,
    "SOLVER_RET_NAN": SolveStatus.NUMERICAL_ERROR,
}
# CasADi leaves many IPOPT outcomes as SOLVER_RET_UNKNOWN; the solver's own status says more.
_RETURN = {
    "Infeasible_Problem_Detected": SolveStatus.INFEASIBLE,
    "Restoration_Failed": SolveStatus.INFEASIBLE,
    "Maximum_Iterations_Exceeded": SolveStatus.ITERATION_LIMIT,
    "Maximum_CpuTime_Exceeded": SolveStatus.ITERATION_LIMIT,
    "Maximum_WallTime_Exceeded": SolveStatus.ITERATION_LIMIT,
    "Invalid_Number_Detected": SolveStatus.NUMERICAL_ERROR,
}


@dataclass(frozen=True, slots=True)
class TranscriptionProblem:
    """One cycle's problem: from the current state to the horizon point."""

    start: State  # current state; knot 0 is fixed to it
    goal: State  # horizon point: position, heading, path speed, delta = atan(L kappa)
    field: DistanceField  # clearance field of the planning map
    v_max: float  # the trial's speed limit [m/s]
    t0: float = 0.0  # loop time of ``start`` [s]; becomes Trajectory.t0
    reference: Path | None = None  # the smoothed path the horizon point lies on (for the guess)
    reference_s: tuple[float, float] | None = None  # its arc lengths at the car and at ``goal`` [m]
    # ``goal`` is the trial's goal (the horizon reaches past it): the last knot need only reach
    # it, at any speed within the bounds and heading within 90 degrees of the path's (a deviation,
    # TranscriptionConfig.free_goal_arrival)
    at_goal: bool = False
    # the path-offset term (TranscriptionConfig.path_weight) holds only the knots whose guess lies
    # on ``reference`` up to this arc length [m]: the part of the path through mapped space
    # (runtime/control_cycle.py); None: all of it
    reference_seen_s: float | None = None
    # the last knot keeps the position box only (any speed within the bounds, heading within 90
    # degrees of the goal's), as at the trial's goal: the retry of TranscriptionConfig.retry_free_arrival
    free_arrival: bool = False


@dataclass(frozen=True, slots=True)
class TranscriptionResult:
    """A solve's outcome; ``trajectory`` is the solution, or the braking fallback when not ok."""

    status: SolveStatus
    trajectory: Trajectory
    iterations: int
    solve_time_s: float  # wall time of the solver call [s]
    cost: float  # J at the answer (nan for a fallback)
    message: str  # the solver's own return status or the exception text
    primal: NDArray[np.float64] | None = None  # stage-wise variables, for warm starts
    multipliers: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None  # (lam_x, lam_g)

    @property
    def ok(self) -> bool:
        return self.status is SolveStatus.SUCCESS


@dataclass(frozen=True, slots=True)
class _NLP:
    """The symbolic NLP and its constraint layout, as ``_build_nlp`` makes it."""

    problem: dict[str, ca.MX]  # nlpsol's {"x", "p", "f", "g"}
    lbg: NDArray[np.float64]  # (G,) lower bounds of the constraints g
    ubg: NDArray[np.float64]  # (G,) upper bounds
    equality: list[bool]  # (G,) row is an equality (lbg == ubg), for Fatrop
    clearance_rows: NDArray[np.intp]  # rows of g that are clearance constraints
    clearance_knots: NDArray[np.float64]  # the knot of each clearance row (k, or k + 0.5 for a midpoint)
    heading_row: int  # the row of the final heading condition cos(theta - theta_goal) >= cos tol


def circle_offsets(vehicle: VehicleConfig, circles: int) -> NDArray[np.float64]:
    """Where along the car's axis, ahead of the rear axle [m], the DT requires its clearance:
    the footprint's centre (one circle, the paper), else the centres of ``circles`` equal slices
    of the footprint. Each circle keeps TranscriptionConfig.obstacle_radius_m, so the footprint
    keeps that radius less a slice's circumradius: with the default 0.55 x 0.30 m car 0.04 m at
    a corner for one circle, 0.15 m for two."""
    slice_m = vehicle.length_m / circles
    return vehicle.centre_offset_m + slice_m * (np.arange(circles, dtype=np.float64) + 0.5 - 0.5 * circles)


def signed_values(window: ClearanceWindow) -> NDArray[np.float64]:
    """The window's values in the interpolant's order, negative inside obstacles.

    The distance field is 0 throughout an obstacle, so a guess that starts inside one (a straight
    line through a box) sees no gradient there; the depth of each inside sample (its distance to
    the nearest free sample) is subtracted so the constraint always points the way out.
    """
    v = window.values_m
    inside = (v <= 0.0).astype(np.uint8)
    if inside.any():
        depth = cv2.distanceTransform(inside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        v = v - depth * window.spacing_m
    return np.ascontiguousarray(v).ravel(order="C")


def jit_cache_dir() -> pathlib.Path:
    """Where compiled DT objects are kept: $PREDNAV_JIT_CACHE, else $XDG_CACHE_HOME/prednav/jit,
    else ~/.cache/prednav/jit (a cache: deleting it costs one compile)."""
    if os.environ.get("PREDNAV_JIT_CACHE"):
        return pathlib.Path(os.environ["PREDNAV_JIT_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(pathlib.Path.home() / ".cache")
    return pathlib.Path(base) / "prednav" / "jit"


@contextlib.contextmanager
def _jit_lock(on: bool) -> Iterator[None]:
    """One process at a time builds a compiled DT: CasADi writes the source to the cwd under one
    name (JIT_NAME.c), which a second process must not rewrite or remove in the middle."""
    if not on:
        yield
        return
    try:
        jit_cache_dir().mkdir(parents=True, exist_ok=True)
        f = open(jit_cache_dir() / ".lock", "a")  # noqa: SIM115 (held across the yield)
    except OSError:
        yield
        return
    with f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _jit_options(config: TranscriptionConfig, directory: str) -> dict[str, Any] | None:
    """nlpsol's options that compile the NLP's functions through control/jit_cc.py; None without a
    C compiler. Compiled, a DT solve takes a third of the time at -O1, the same iterates to the bit
    (docs/bench/dt.md)."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        log.warning("DT: no C compiler (%s) for TranscriptionConfig.compile = 'cached': it runs uncompiled", cc)
        return None
    front = pathlib.Path(__file__).with_name("jit_cc.py")
    command = " ".join(shlex.quote(a) for a in (sys.executable, str(front), str(jit_cache_dir()), cc))
    # the same name in every process: CasADi prefixes the generated symbols with it, so the source
    # (JIT_NAME.c, written to the cwd) is the same and jit_cc.py finds its object cached
    return {"jit": True, "compiler": "shell", "jit_cleanup": False, "jit_temp_suffix": False, "jit_name": JIT_NAME,
            "jit_options": {"compiler": command, "linker": cc, "flags": list(config.compile_flags), "cleanup": False,
                            "directory": directory + "/", "verbose": False}}


class DirectTranscription:
    """The DT solver, built once per (config, vehicle); call ``solve`` every control cycle."""

    def __init__(self, config: TranscriptionConfig | None = None,
                 vehicle: VehicleConfig | None = None) -> None:
        self.config = config if config is not None else TranscriptionConfig()
        self.vehicle = vehicle if vehicle is not None else VehicleConfig()
        config = self.config
        self._n = config.knots
        self._nw = NX * self._n + NU * (self._n - 1)
        nlp = self._build_nlp()
        self._lbg, self._ubg = nlp.lbg, nlp.ubg
        self._clearance_rows, self._clearance_knots = nlp.clearance_rows, nlp.clearance_knots
        self._heading_row = nlp.heading_row
        jit_dir = tempfile.mkdtemp(prefix="prednav-dt-jit-") if config.compile == "cached" else None
        self._jit = _jit_options(config, jit_dir) if jit_dir is not None else None
        with _jit_lock(self._jit is not None):
            self._cold = self._make_solver(nlp.problem, nlp.equality, warm=False)
            self._warm = self._make_solver(nlp.problem, nlp.equality, warm=True)
            if jit_dir is not None:  # the libraries are loaded: their files may go
                shutil.rmtree(jit_dir, ignore_errors=True)
                pathlib.Path(f"{JIT_NAME}.c").unlink(missing_ok=True)

    @property
    def compiled(self) -> bool:
        """Whether the NLP's functions run as compiled C (``TranscriptionConfig.compile``)."""
        return self._jit is not None

    # ------------------------------------------------------------------ building

    def _build_nlp(self) -> _NLP:
        cfg, veh, n = self.config, self.vehicle, self._n
        cells = cfg.window_cells
        xs, us = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        wheelbase = veh.wheelbase_m

        def f(x: ca.SX, u: ca.SX) -> ca.SX:
            return ca.vertcat(x[2] * ca.cos(x[3]), x[2] * ca.sin(x[3]), u[0],
                              x[2] * ca.tan(x[4]) / wheelbase, u[1])

        def rk4(x: ca.SX, u: ca.SX, h: ca.SX) -> ca.SX:
            k1 = f(x, u)
            k2 = f(x + h / 2 * k1, u)
            k3 = f(x + h / 2 * k2, u)
            k4 = f(x + h * k3, u)
            return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

        step = ca.Function("step", [xs, us], [ca.vertcat(rk4(xs[:5], us, xs[5]), xs[5])])
        # Clearance is required at the footprint's centre, ``centre`` ahead of the rear axle: the
        # car's circumradius there (~0.31 m) lies inside the 0.35 m obstacle radius, whereas at the
        # rear axle the front bumper would stick out ~0.47 m. With footprint_circles = m > 1 (an
        # option, off: measured, TranscriptionConfig) at the centres of m slices of the footprint.
        offsets = circle_offsets(veh, cfg.footprint_circles)

        def circle_xy(x: ca.SX) -> list[ca.SX]:
            return [ca.vertcat(x[0] + a * ca.cos(x[3]), x[1] + a * ca.sin(x[3])) for a in offsets]

        at_centre = ca.Function("at_centre", [xs], [ca.horzcat(*circle_xy(xs))])
        half = ca.Function("half", [xs, us], [ca.horzcat(*circle_xy(rk4(xs[:5], us, xs[5] / 2)))])
        grid = [np.arange(cells, dtype=np.float64)] * 2
        lut = ca.interpolant("clearance", "linear", grid)

        p_x0 = ca.MX.sym("x0", 5)
        p_th = ca.MX.sym("theta_goal")
        p_org = ca.MX.sym("origin", 2)
        p_inv = ca.MX.sym("inv_spacing")
        p_vals = ca.MX.sym("window", cells * cells)
        p_ref = ca.MX.sym("path_offset", cells * cells if cfg.path_weight > 0 else 0)
        p_kw = ca.MX.sym("path_knots", n - 1 if cfg.path_weight > 0 else 0)  # 1: knot k follows the path
        X = [ca.MX.sym(f"X{k}", NX) for k in range(n)]
        U = [ca.MX.sym(f"U{k}", NU) for k in range(n - 1)]
        Rc = np.diag(cfg.input_weights)

        def clearance(xy: ca.MX) -> ca.MX:
            """(m, 1) clearance at the m circle centres, the columns of xy (2, m)."""
            return ca.vertcat(*[lut((xy[:, i] - p_org) * p_inv, p_vals) for i in range(xy.shape[1])])

        g: list[ca.MX] = []
        lbg: list[float] = []
        ubg: list[float] = []
        eq: list[bool] = []
        clearance_rows: list[int] = []
        clearance_knots: list[float] = []  # the knot (k, or k + 0.5 for a midpoint) of each row

        def add(expr: ca.MX, lo: float, hi: float, *, knot: float | None = None) -> None:
            size = expr.numel()
            if knot is not None:
                clearance_rows.extend(range(len(lbg), len(lbg) + size))
                clearance_knots.extend([knot] * size)
            g.append(expr)
            lbg.extend([lo] * size)
            ubg.extend([hi] * size)
            eq.extend([lo == hi] * size)

        cost = X[0][5]
        r_obs = cfg.obstacle_radius_m
        per_speed = cfg.clearance_per_speed_s  # 0: the paper's fixed radius (no speed term at all)
        for k in range(n):
            if k < n - 1:
                add(X[k + 1] - step(X[k], U[k]), 0.0, 0.0)  # gap-closing first (Fatrop's layout)
                cost = cost + ca.mtimes([U[k].T, Rc, U[k]])
            if k == 0:
                add(X[0][:5] - p_x0, 0.0, 0.0)
            else:
                if cfg.path_weight > 0:  # the path-offset term (a deviation, TranscriptionConfig)
                    cost = cost + cfg.path_weight * p_kw[k - 1] * lut((X[k][:2] - p_org) * p_inv, p_ref) ** 2
                d_k = clearance(at_centre(X[k]))
                add(d_k - per_speed * X[k][2] if per_speed else d_k, r_obs, ca.inf, knot=k)
            if cfg.check_midpoints and 0 < k < n - 1:
                d_h = clearance(half(X[k], U[k]))
                v_h = X[k][2] + 0.5 * X[k][5] * U[k][0]
                add(d_h - per_speed * v_h if per_speed else d_h, r_obs, ca.inf, knot=k + 0.5)
            if cfg.lateral_accel_max > 0 and k > 0:  # the friction circle's lateral part (a deviation)
                lateral = X[k][2] ** 2 * ca.tan(X[k][4]) / wheelbase
                add(lateral, -cfg.lateral_accel_max, cfg.lateral_accel_max)
            if k == n - 1:
                heading_row = len(lbg)
                add(ca.cos(X[k][3] - p_th), math.cos(cfg.final_tolerance[3]), ca.inf)
        w = ca.vertcat(*[v for k in range(n) for v in ([X[k], U[k]] if k < n - 1 else [X[k]])])
        p = ca.vertcat(p_x0, p_th, p_org, p_inv, p_vals, p_ref, p_kw)
        nlp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*g)}
        return _NLP(nlp, np.array(lbg), np.array(ubg), eq, np.array(clearance_rows, dtype=np.intp),
                    np.array(clearance_knots), heading_row)

    def _make_solver(self, nlp: dict[str, ca.MX], equality: list[bool], *, warm: bool) -> ca.Function:
        cfg = self.config
        if cfg.solver == "ipopt":
            ipopt: dict[str, _Option] = {"print_level": 0, "sb": "yes", "max_iter": cfg.max_iterations}
            if warm:
                ipopt.update(warm_start_init_point="yes", mu_init=1e-4, warm_start_bound_push=1e-6,
                             warm_start_mult_bound_push=1e-6, warm_start_slack_bound_push=1e-6)
            opts: _SolverOptions = {"print_time": False, "error_on_fail": False, "ipopt": ipopt}
        else:
            fatrop: dict[str, _Option] = {"print_level": 0, "max_iter": cfg.max_iterations}
            if warm:
                fatrop.update(mu_init=1e-4, bound_push=1e-4)
            opts = {"print_time": False, "error_on_fail": False, "structure_detection": "auto",
                    "equality": equality, "fatrop": fatrop}
        name = f"dt_{cfg.solver}_{'warm' if warm else 'cold'}"
        if self._jit is not None:
            try:
                return ca.nlpsol(name, cfg.solver, nlp, {**opts, **self._jit})
            except RuntimeError as exc:  # no working compiler: the same NLP in CasADi's virtual machine
                log.warning("DT: compiling the NLP failed, it runs uncompiled (slower): %s", str(exc)[-300:])
                self._jit = None
        return ca.nlpsol(name, cfg.solver, nlp, opts)

    # ------------------------------------------------------------------ solving

    def solve(self, problem: TranscriptionProblem,
              warm_start: TranscriptionResult | None = None) -> TranscriptionResult:
        """Solve one cycle; ``warm_start`` is the previous cycle's result (shifted to ``t0``)."""
        veh = self.vehicle
        if not veh.v_min <= problem.v_max <= veh.v_ceiling:
            raise ConfigError(f"TranscriptionProblem.v_max must be in [{veh.v_min}, {veh.v_ceiling}], "
                              f"got {problem.v_max}")
        x_start, x_goal = problem.start.as_array(), problem.goal.as_array()
        if not (np.all(np.isfinite(x_start)) and np.all(np.isfinite(x_goal))):
            raise ConfigError("TranscriptionProblem: start and goal must be finite")
        previous = warm_start.trajectory if warm_start is not None else None
        w0, warm = self._guess(problem, warm_start)
        return self._solve_from(problem, w0, warm, previous,
                                warm_start.multipliers if warm and warm_start is not None else None)

    def _guess(self, problem: TranscriptionProblem,
               warm_start: TranscriptionResult | None) -> tuple[NDArray[np.float64], bool]:
        """The initial guess, and whether it is a warm start (solved with the warm solver's
        small initial barrier).

        ``initial_guess = "path"``: the smoothed path when the problem carries one, else as
        "shifted": the previous solution shifted to ``t0``, else a straight line. Measured on
        1,315 recorded solves of 14 real-building drives (known map, 3 m/s; docs/bench/dt.md):
        from the path 18 solves failed that another guess solves (47 from the shifted guess) and
        20 ran into the iteration limit (39); successful solves took p50 / p99 / max 15 / 42 / 67
        iterations (11 / 45 / 97). The shifted guess is the previous answer coasting past its
        end: after a replan it lies off the new path (within 0.1 m of it in none of those solves).
        """
        if (self.config.initial_guess == "path" and problem.reference is not None
                and problem.reference_s is not None):
            return self._cold_guess(problem), False
        if warm_start is not None and warm_start.primal is not None:
            return self._shifted(warm_start, problem), warm_start.ok
        return self._cold_guess(problem), False

    def _cold_guess(self, problem: TranscriptionProblem) -> NDArray[np.float64]:
        x_start, x_goal = problem.start.as_array(), problem.goal.as_array()
        if problem.reference is not None and problem.reference_s is not None:
            return self._pack(*along_path(problem.reference, problem.reference_s, x_start, problem.v_max,
                                          self._reachable_speed(problem), self.config, self.vehicle))
        return self._pack(*straight(x_start, x_goal, problem.v_max, self.config, self.vehicle))

    def _solve_from(self, problem: TranscriptionProblem, w0: NDArray[np.float64], warm: bool,
                    previous: Trajectory | None,
                    multipliers: tuple[NDArray[np.float64], NDArray[np.float64]] | None) -> TranscriptionResult:
        cfg, veh = self.config, self.vehicle
        x_start, x_goal = problem.start.as_array(), problem.goal.as_array()
        x_goal[2] = self._reachable_speed(problem)
        w0 = w0.copy()
        w0[:5] = x_start
        # The window depends on the problem only (not on the guess), so that a warm start
        # changes the path to the answer, not the answer.
        window = extract_window(problem.field, np.vstack([x_start[:2], x_goal[:2]]), cfg.window_cells,
                                cfg.window_margin_m)
        free_arrival = (problem.at_goal and cfg.free_goal_arrival) or problem.free_arrival
        lbx, ubx = self._bounds(x_goal, problem.v_max, window.origin_xy, window.upper_xy,
                                window.spacing_m, free_speed=free_arrival)
        w0 = np.clip(w0, lbx, ubx)
        # Capped just above the obstacle radius: in free space the constraint is then flat. Uncapped,
        # the distance field's ridge along a corridor's centreline (d = w/2 - |x|, a kink exactly
        # where the path runs) enters the barrier's gradient and stalls both solvers.
        cap = cfg.obstacle_radius_m + cfg.field_cap_margin_m + cfg.clearance_per_speed_s * problem.v_max
        params = np.concatenate([x_start, [x_goal[3]], window.origin_xy, [1.0 / window.spacing_m],
                                 np.minimum(signed_values(window), cap), *self._path_offset(problem, window, w0)])
        # Bilinear interpolation on the window's spacing h overestimates a convex distance by up
        # to ~h^2 / (8 r) near a point obstacle at r; the bound is raised by that much.
        lbg = self._lbg.copy()
        r_obs = cfg.obstacle_radius_m
        bound = r_obs + window.spacing_m**2 / (8.0 * r_obs)
        lbg[self._clearance_rows] = bound
        if free_arrival:
            lbg[self._heading_row] = 0.0  # within 90 degrees of the path's heading: not backwards
        # Stopped closer than r_obs (a braking stop beside a wall), every problem would be
        # infeasible from knot 1 on: the first start_relax_knots only keep the clearance the
        # start has (deviation from the paper, README). Moving (v >= v_min), a start that close
        # still fails and the car brakes, as before.
        if x_start[2] < veh.v_min:
            a = circle_offsets(veh, cfg.footprint_circles)
            d0 = float(problem.field.at(np.stack([x_start[0] + a * math.cos(x_start[3]),
                                                  x_start[1] + a * math.sin(x_start[3])], axis=1)).min())
            if d0 < bound + cfg.clearance_per_speed_s * veh.v_min:
                early = self._clearance_rows[self._clearance_knots <= cfg.start_relax_knots]
                lbg[early] = max(d0 - 0.01 - cfg.clearance_per_speed_s * veh.v_min, 0.0)
        if not np.all(np.isfinite(params)):
            # Fatrop loops on NaN parameters instead of failing; never hand it any.
            log.warning("DT skipped: the clearance window holds non-finite values")
            return self._fallback(problem, previous, SolveStatus.NUMERICAL_ERROR, 0, 0.0,
                                  "non-finite clearance window")
        args = {"x0": w0, "p": params, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": self._ubg}
        if warm and multipliers is not None and cfg.solver == "ipopt":
            args["lam_x0"], args["lam_g0"] = multipliers
        solver = self._warm if warm else self._cold
        t_start = time.perf_counter()
        try:
            sol = solver(**args)
            stats = solver.stats()
        except RuntimeError as exc:  # CasADi raises RuntimeError for everything it rejects
            log.warning("DT solver raised: %s", exc)
            return self._fallback(problem, previous, SolveStatus.SOLVER_ERROR, 0,
                                  time.perf_counter() - t_start, str(exc))
        elapsed = time.perf_counter() - t_start
        message = str(stats.get("return_status"))
        status = _RETURN.get(message) or _UNIFIED.get(str(stats.get("unified_return_status")),
                                                     SolveStatus.SOLVER_ERROR)
        iterations = int(stats.get("iter_count", 0))
        if status is SolveStatus.SOLVER_ERROR and iterations >= cfg.max_iterations:
            status = SolveStatus.ITERATION_LIMIT  # Fatrop reports only a numeric flag
        if stats.get("success"):
            status = SolveStatus.SUCCESS  # includes IPOPT's "Solved_To_Acceptable_Level"
        w = np.asarray(sol["x"]).ravel()
        if status is SolveStatus.SUCCESS and not np.all(np.isfinite(w)):
            status = SolveStatus.NUMERICAL_ERROR
        if status is not SolveStatus.SUCCESS:
            log.info("DT solve failed: %s (%s, %d iterations)", status.value, message, iterations)
            return self._fallback(problem, previous, status, iterations, elapsed, message)
        return TranscriptionResult(
            status, self._trajectory(w, problem.t0), iterations, elapsed, float(sol["f"]), message,
            primal=w, multipliers=(np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()))

    def _path_offset(self, problem: TranscriptionProblem, window: ClearanceWindow,
                     w0: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The path-offset parameters: the reference's signed offset over the window, and which
        knots it holds (those whose guess lies on the reference within ``reference_seen_s``);
        no knot when the problem carries no reference."""
        cfg, n = self.config, self._n
        if cfg.path_weight <= 0:
            return np.zeros(0), np.zeros(0)
        ref, s_range = problem.reference, problem.reference_s
        if ref is None or s_range is None:
            return np.zeros(cfg.window_cells**2), np.zeros(n - 1)
        if problem.reference_seen_s is None:
            held = np.ones(n - 1)
        else:  # the arc length of each knot's nearest path sample
            knots = np.array([w0[sl][:2] for sl in self._state_slices()[1:]])
            gap = np.hypot(knots[:, None, 0] - ref.xy[None, :, 0], knots[:, None, 1] - ref.xy[None, :, 1])
            held = (ref.s[np.argmin(gap, axis=1)] <= problem.reference_seen_s).astype(np.float64)
        if not held.any():  # the term is 0 whatever the window holds: skip the window (~3-9 ms)
            return np.zeros(cfg.window_cells**2), held
        s0, s1 = s_range
        inner = (ref.s > s0) & (ref.s < s1)
        ends = np.stack([np.interp([s0, s1], ref.s, ref.xy[:, 0]), np.interp([s0, s1], ref.s, ref.xy[:, 1])], axis=1)
        xy = np.vstack([ends[:1], ref.xy[inner], ends[1:]])
        return path_offset_values(xy, window, cfg.path_cap_m), held

    def _reachable_speed(self, problem: TranscriptionProblem) -> float:
        """The goal speed, clamped to what the acceleration bounds reach from the start's speed
        over the distance to the goal (along the path when the problem carries it, else the
        straight line, which the drive is at least as long as).

        v(s) ignores the car's speed: stopped 1.2 m before the goal, the path still asks for
        v_max there, which no trajectory reaches (every such cycle failed). Measured on the
        failed solves of two depot drives: 38 of 105 solve with the clamp, none without.
        """
        veh = self.vehicle
        start, goal = problem.start, problem.goal
        if problem.reference_s is not None:
            dist = max(problem.reference_s[1] - problem.reference_s[0], 0.0)
        else:
            dist = math.hypot(goal.x - start.x, goal.y - start.y)
        v0 = max(start.v, 0.0)
        tol = self.config.final_tolerance[2]  # the goal box is v_goal +- tol: keep it inside reach
        hi = math.sqrt(v0**2 + 2.0 * veh.accel_max * dist) - tol
        lo = math.sqrt(max(v0**2 + 2.0 * veh.accel_min * dist, 0.0)) + tol
        return float(np.clip(goal.v, lo, max(hi, lo)))

    def _fallback(self, problem: TranscriptionProblem, previous: Trajectory | None,
                  status: SolveStatus, iterations: int, elapsed: float,
                  message: str) -> TranscriptionResult:
        traj = brake_along(problem.start, previous, self.vehicle, knots=self._n, t0=problem.t0)
        return TranscriptionResult(status, traj, iterations, elapsed, math.nan, message)

    # ------------------------------------------------------------------ layout helpers

    def _state_slices(self) -> list[slice]:
        return [slice((NX + NU) * k, (NX + NU) * k + NX) for k in range(self._n)]

    def _trajectory(self, w: NDArray[np.float64], t0: float) -> Trajectory:
        n = self._n
        states = np.array([w[s][:5] for s in self._state_slices()])
        inputs = np.array([w[(NX + NU) * k + NX:(NX + NU) * (k + 1)] for k in range(n - 1)])
        return Trajectory(states, inputs, float(w[5]), t0)

    def _pack(self, states: NDArray[np.float64], inputs: NDArray[np.float64],
              dt: float) -> NDArray[np.float64]:
        w = np.empty(self._nw)
        for k, s in enumerate(self._state_slices()):
            w[s] = np.append(states[k], dt)
            if k < self._n - 1:
                w[s.stop:s.stop + NU] = inputs[k]
        return w

    def _bounds(self, x_goal: NDArray[np.float64], v_max: float, lo_xy: NDArray[np.float64],
                hi_xy: NDArray[np.float64], h: float, *, free_speed: bool = False
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        cfg, veh = self.config, self.vehicle
        tol = np.asarray(cfg.final_tolerance)
        lo_state = np.array([lo_xy[0] + h, lo_xy[1] + h, veh.v_min, -np.inf, veh.delta_min, cfg.dt_min_s])
        hi_state = np.array([hi_xy[0] - h, hi_xy[1] - h, v_max, np.inf, veh.delta_max, cfg.dt_max_s])
        lbx, ubx = np.empty(self._nw), np.empty(self._nw)
        slices = self._state_slices()
        for k, s in enumerate(slices):
            lbx[s], ubx[s] = lo_state, hi_state
            if k < self._n - 1:
                lbx[s.stop:s.stop + NU] = veh.accel_min, veh.steer_rate_min
                ubx[s.stop:s.stop + NU] = veh.accel_max, veh.steer_rate_max
        # Goal box on x, y, v, delta (heading is the cosine constraint); the goal speed and
        # steering are clamped into their bounds first so that the box is never empty by itself.
        goal = x_goal.copy()
        goal[2] = np.clip(goal[2], veh.v_min, v_max)
        goal[4] = np.clip(goal[4], veh.delta_min, veh.delta_max)
        last = slices[-1]
        for i in (0, 1, 4) if free_speed else (0, 1, 2, 4):
            lbx[last.start + i] = max(lbx[last.start + i], goal[i] - tol[i])
            ubx[last.start + i] = min(ubx[last.start + i], goal[i] + tol[i])
        # Knot 0 is pinned by an equality constraint; widen its box so it never conflicts.
        first = slices[0]
        lbx[first.start:first.start + 5] = -np.inf
        ubx[first.start:first.start + 5] = np.inf
        return lbx, ubx

    def _shifted(self, previous: TranscriptionResult, problem: TranscriptionProblem) -> NDArray[np.float64]:
        """Warm guess: the previous solution re-sampled from the new t0, extended past its end."""
        traj = previous.trajectory
        tau = max(problem.t0 - traj.t0, 0.0)
        n, dt, wheelbase = self._n, traj.dt, self.vehicle.wheelbase_m
        states = np.empty((n, 5))
        inputs = np.zeros((n - 1, NU))  # past the previous end: coast (zero input)
        for k in range(n):
            t = tau + k * dt
            if t < traj.duration_s:
                j = min(int(t / dt + 1e-9), n - 2)
                states[k] = bicycle.rk4_step(traj.states[j], traj.inputs[j], t - j * dt, wheelbase)
                if k < n - 1:
                    inputs[k] = traj.inputs[j]
            else:
                states[k] = bicycle.rk4_step(traj.states[-1], np.zeros(NU), t - traj.duration_s, wheelbase)
        states[:, 2] = np.clip(states[:, 2], self.vehicle.v_min, problem.v_max)
        return self._pack(states, inputs, dt)
