"""A reverse-capable manoeuvre onto the planned path: Hybrid A* over constant-steering arcs.

Not in the paper (README "Deviations"). The paper's pipeline only drives forward; the greedy
recovery of ``stack.control.recovery`` backs up or turns towards the plan's horizon point one
arc at a time. On real buildings that was not enough: with no prediction, 49 of 120
development routes ended ``recovery_exhausted`` (docs/results.md, "Real buildings"), the car
standing askew at the end of a dead-end branch or at a wall's end, the RRT path valid, and every
DT solve failing because no forward trajectory from that pose reaches the path within the DT's
clearance and turning limits (1.1 m radius).

This module searches for the whole manoeuvre at once, as Hybrid A* does (Dolgov, Thrun,
Montemerlo, Diebel 2010, "Path planning for autonomous vehicles in unknown semi-structured
environments"): nodes are rear-axle poses (x, y, theta) binned on ``search_cell_m`` and
``search_heading_bins``; an expansion drives ``search_step_m`` forward or in reverse at each of
``RecoveryConfig.steering_candidates``; an arc is admissible when the swept footprint keeps
``margin_m`` (or the start's own clearance, when it starts closer) on the planning map's clearance
field. Cost: length, x ``reverse_cost`` in reverse, plus ``switch_cost`` per change of direction
and a penalty for arcs that end closer than ``comfort_m`` to an obstacle. The goal set is every
pose on the path ahead (from ``search_skip_m`` past the car on: the path's first metre is the lead-in
along the car's own heading, planning/planner.py, and being aligned with it is no progress)
whose footprint centre lies within ``align_offset_m`` of it, heading
within ``align_heading_rad`` of its tangent, with at least ``goal_clearance_m`` at the centre:
from there the DT starts on its own reference. The heuristic (distance to the path plus the
heading error times the turning radius) is not admissible; the search is a weighted one and
stops after ``search_expansions``.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stack.control.recovery import Arc, footprint_points
from stack.core import DistanceField, State, wrap_angle
from stack.core.config import RecoveryConfig, VehicleConfig

SAMPLES_PER_ARC = 4  # footprint checks along one expansion (plus its start, checked before)
PATH_AHEAD_M = 10.0  # only this much of the path (from the car's projection on) is a goal


@dataclass(frozen=True, slots=True)
class _Primitives:
    delta: NDArray[np.float64]  # (P,) steering of each primitive [rad]
    reverse: NDArray[np.bool_]  # (P,)
    end: NDArray[np.float64]  # (P, 3) end pose in the start's frame (x, y, dtheta)
    body: NDArray[np.float64]  # (P, S, K, 2) footprint points along the arc, start frame [m]


def _primitives(config: RecoveryConfig, vehicle: VehicleConfig) -> _Primitives:
    """Every (steering, direction) arc of ``search_step_m`` in the frame of its start pose."""
    deltas, reverses, ends, bodies = [], [], [], []
    s = np.linspace(0.0, config.search_step_m, SAMPLES_PER_ARC + 1)[1:]
    for reverse in (False, True):
        for delta in config.steering_candidates:
            d = float(np.clip(delta, vehicle.delta_min, vehicle.delta_max))
            ss = -s if reverse else s
            kappa = math.tan(d) / vehicle.wheelbase_m
            th = kappa * ss
            if abs(kappa) < 1e-9:
                x, y = ss, np.zeros_like(ss)
            else:
                x, y = np.sin(th) / kappa, (1.0 - np.cos(th)) / kappa
            deltas.append(d)
            reverses.append(reverse)
            ends.append([x[-1], y[-1], th[-1]])
            bodies.append(footprint_points(vehicle, x, y, th))
    return _Primitives(np.asarray(deltas), np.asarray(reverses), np.asarray(ends), np.asarray(bodies))


def _path_ahead(path_xy: NDArray[np.float64], xy: NDArray[np.float64], skip_m: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(M, 2) path points from ``skip_m`` past the one nearest ``xy`` on, up to PATH_AHEAD_M,
    and their tangent headings (M,) [rad]."""
    i = int(np.argmin(np.hypot(*(path_xy - xy).T)))
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path_xy[i:], axis=0).T))])
    k = min(int(np.searchsorted(along, skip_m)), max(len(along) - 2, 0))
    n = int(np.searchsorted(along, skip_m + PATH_AHEAD_M)) + 1
    pts = path_xy[i + k:i + n]
    if len(pts) < 2:
        pts = path_xy[-2:]
    d = np.diff(pts, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    return pts, np.append(heading, heading[-1])


def plan_manoeuvre(field: DistanceField, state: State, path_xy: NDArray[np.float64],
                   config: RecoveryConfig, vehicle: VehicleConfig, *,
                   goal_clearance_m: float) -> list[Arc] | None:
    """The moves that take the car from ``state`` (at rest) onto ``path_xy`` (N, 2) [m] aligned
    with it (see the module docstring); None when the search finds none within its budget."""
    prim = _primitives(config, vehicle)
    off = vehicle.centre_offset_m
    radius = vehicle.wheelbase_m / math.tan(max(abs(vehicle.delta_max), 1e-3))
    centre0 = np.array([state.x + off * math.cos(state.theta), state.y + off * math.sin(state.theta)])
    pts, tangent = _path_ahead(np.asarray(path_xy, dtype=np.float64), centre0, config.search_skip_m)

    start_fp = footprint_points(vehicle, np.array([state.x]), np.array([state.y]), np.array([state.theta]))
    floor = min(config.margin_m, float(field.at(start_fp.reshape(-1, 2)).min())) - 1e-3

    def goal_terms(ends: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(E,) distance of each end's footprint centre to the path, and heading error [rad]."""
        cx = ends[:, 0] + off * np.cos(ends[:, 2])
        cy = ends[:, 1] + off * np.sin(ends[:, 2])
        d = np.hypot(cx[:, None] - pts[None, :, 0], cy[:, None] - pts[None, :, 1])
        j = np.argmin(d, axis=1)
        err = np.abs(np.angle(np.exp(1j * (ends[:, 2] - tangent[j]))))
        return d[np.arange(len(ends)), j], err

    def heuristic(dist: float, err: float) -> float:
        return dist + radius * err

    cell, bins = config.search_cell_m, config.search_heading_bins

    def key(x: float, y: float, th: float) -> tuple[int, int, int]:
        return (round(x / cell), round(y / cell), int(round(wrap_angle(th) / (2 * math.pi) * bins)) % bins)

    start = (state.x, state.y, state.theta)
    d0, e0 = goal_terms(np.array([start]))
    nodes: list[tuple[tuple[float, float, float], int, int]] = [(start, -1, -1)]  # pose, parent, primitive
    best_g = {key(*start): 0.0}
    heap = [(heuristic(float(d0[0]), float(e0[0])), 0.0, 0)]
    expansions = 0
    while heap and expansions < config.search_expansions:
        _, g, idx = heapq.heappop(heap)
        (x, y, th), _, last = nodes[idx]
        if g > best_g.get(key(x, y, th), math.inf) + 1e-9:
            continue
        expansions += 1
        c, s = math.cos(th), math.sin(th)
        body = prim.body
        wx = x + c * body[..., 0] - s * body[..., 1]
        wy = y + s * body[..., 0] + c * body[..., 1]
        clear = field.at(np.stack([wx.ravel(), wy.ravel()], axis=1)).reshape(body.shape[:3])
        least = clear.min(axis=(1, 2))
        ends = np.stack([x + c * prim.end[:, 0] - s * prim.end[:, 1],
                         y + s * prim.end[:, 0] + c * prim.end[:, 1], th + prim.end[:, 2]], axis=1)
        dist, err = goal_terms(ends)
        centre_clear = field.at(np.stack([ends[:, 0] + off * np.cos(ends[:, 2]),
                                          ends[:, 1] + off * np.sin(ends[:, 2])], axis=1))
        for p in np.flatnonzero(least >= floor):
            step = config.search_step_m * (config.reverse_cost if prim.reverse[p] else 1.0)
            if last >= 0 and prim.reverse[p] != prim.reverse[last]:
                step += config.switch_cost
            step += config.search_step_m * max(0.0, config.comfort_m - float(least[p])) / config.comfort_m
            g2 = g + step
            end = (float(ends[p, 0]), float(ends[p, 1]), float(ends[p, 2]))
            nodes.append((end, idx, int(p)))
            if (dist[p] <= config.align_offset_m and err[p] <= config.align_heading_rad
                    and centre_clear[p] >= goal_clearance_m):
                return _moves(nodes, len(nodes) - 1, prim, config.search_step_m)
            k = key(*end)
            if g2 < best_g.get(k, math.inf):
                best_g[k] = g2
                heapq.heappush(heap, (g2 + heuristic(float(dist[p]), float(err[p])), g2, len(nodes) - 1))
    return None


def _moves(nodes: list[tuple[tuple[float, float, float], int, int]], idx: int, prim: _Primitives,
           step_m: float) -> list[Arc]:
    """The primitives from the start to node ``idx``, consecutive equal ones merged."""
    chain: list[int] = []
    while nodes[idx][1] >= 0:
        chain.append(nodes[idx][2])
        idx = nodes[idx][1]
    moves: list[Arc] = []
    for p in reversed(chain):
        d, r = float(prim.delta[p]), bool(prim.reverse[p])
        if moves and moves[-1].delta == d and moves[-1].reverse == r:
            moves[-1] = Arc(d, moves[-1].length_m + step_m, r)
        else:
            moves.append(Arc(d, step_m, r))
    return moves
