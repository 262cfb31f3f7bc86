"""Backing and turning out of a dead stop (RecoveryConfig; not in the paper, README "Deviations").

The paper's pipeline only drives forward. A braking stop near a wall, askew in front of a
doorway, or at the end of a dead-end corridor that the plan now leaves backwards can leave no
forward trajectory that meets the DT's clearance and turning limits (turning radius ~1.1 m),
and every later cycle fails the same way. A real car backs up, or turns in several moves.

The manoeuvre is a sequence of constant-steering arcs, reverse first, then alternating
direction. Each arc is chosen among ``RecoveryConfig.steering_candidates`` on the latest
planning map's clearance field: the car's footprint is swept along it (kinematic bicycle) and
it is admissible up to the first pose where the footprint would come closer to an obstacle
than ``margin_m`` (or than it already is, when it starts closer), if that leaves at least
``min_arc_m``. While the heading is within ``heading_tolerance_rad`` of the direction to the
plan's horizon point, one reverse arc is made, the one that ends with the most clearance at the
footprint centre; otherwise arcs turn towards that direction (a K-turn: in reverse the wheels
point away from the turn) until the tolerance or ``max_arcs`` is reached. Why sweep instead of
retracing the driven trail: backing along a curve swings the front outwards, and the first
trial that retraced its trail put its front corner into the wall it had stopped next to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stack.core import FREE, UNKNOWN, DistanceField, DriveCommand, OccupancyGrid, State, wrap_angle
from stack.core.config import RecoveryConfig, VehicleConfig


def footprint_points(vehicle: VehicleConfig, x: NDArray[np.float64], y: NDArray[np.float64],
                     theta: NDArray[np.float64], per_side: int = 5) -> NDArray[np.float64]:
    """(P, K, 2) points on the perimeter of the footprint at P rear-axle poses [m]."""
    rear, front = -vehicle.rear_overhang_m, vehicle.length_m - vehicle.rear_overhang_m
    half = 0.5 * vehicle.width_m
    along = np.linspace(rear, front, per_side)
    across = np.linspace(-half, half, 3)
    local = np.concatenate([np.stack([along, np.full_like(along, -half)], 1),
                            np.stack([along, np.full_like(along, half)], 1),
                            np.stack([np.full_like(across, rear), across], 1),
                            np.stack([np.full_like(across, front), across], 1)])
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    px = x[:, None] + c * local[:, 0] - s * local[:, 1]
    py = y[:, None] + s * local[:, 0] + c * local[:, 1]
    return np.stack([px, py], axis=-1)


def free_under_footprint(grid: OccupancyGrid, state: State, vehicle: VehicleConfig, grow_m: float) -> OccupancyGrid:
    """``grid`` with its unknown cells inside the footprint at ``state`` (rear-axle pose), grown
    by ``grow_m`` on every side, set free; occupied cells stay occupied."""
    half = 0.5 * vehicle.width_m + grow_m
    rear, front = -vehicle.rear_overhang_m - grow_m, vehicle.length_m - vehicle.rear_overhang_m + grow_m
    rows, cols = np.nonzero(grid.data == UNKNOWN)
    xy = grid.cell_to_world(rows, cols)
    c, s = math.cos(state.theta), math.sin(state.theta)
    along = c * (xy[:, 0] - state.x) + s * (xy[:, 1] - state.y)
    across = -s * (xy[:, 0] - state.x) + c * (xy[:, 1] - state.y)
    inside = (along >= rear) & (along <= front) & (np.abs(across) <= half)
    if not inside.any():
        return grid
    data = grid.data.copy()
    data[rows[inside], cols[inside]] = FREE
    return grid.with_data(data)


def arc(state: State, delta: float, distance_m: float, wheelbase_m: float, *, reverse: bool = True,
        step_m: float = 0.05) -> NDArray[np.float64]:
    """(P, 3) rear-axle poses (x, y, theta) driving ``distance_m`` at constant steering ``delta``,
    backwards when ``reverse``; the first pose is the start."""
    s = np.linspace(0.0, distance_m, max(2, int(math.ceil(distance_m / step_m)) + 1))
    if reverse:
        s = -s
    kappa = math.tan(delta) / wheelbase_m
    theta = state.theta + kappa * s
    if abs(kappa) < 1e-9:
        x = state.x + s * math.cos(state.theta)
        y = state.y + s * math.sin(state.theta)
    else:
        x = state.x + (np.sin(theta) - math.sin(state.theta)) / kappa
        y = state.y - (np.cos(theta) - math.cos(state.theta)) / kappa
    return np.stack([x, y, theta], axis=1)


@dataclass(frozen=True, slots=True)
class Arc:
    """One move of the manoeuvre."""

    delta: float  # steering [rad]
    length_m: float
    reverse: bool


class Recovery:
    """The manoeuvre in progress: arcs chosen one after another, each followed open-loop on
    odometry (turn the wheels at standstill, drive the arc's length, slow into its end)."""

    def __init__(self, config: RecoveryConfig, vehicle: VehicleConfig) -> None:
        self.config = config
        self.vehicle = vehicle
        self._field: DistanceField | None = None
        self._target: float | None = None  # heading to turn to [rad]; None: one reverse arc
        self._arc: Arc | None = None
        self._planned: list[Arc] = []  # the searched manoeuvre's arcs still to drive
        self._latest: DistanceField | None = None  # the latest planning map's clearance (watch)
        self._checked: DistanceField | None = None  # the field the arc in progress was last checked on
        self.aborted = 0  # manoeuvres stopped because the latest map closed the arc in progress
        self._arcs = 0
        self._last_xy = (0.0, 0.0)
        self._travelled = 0.0
        self._deadline_s = 0.0

    @property
    def active(self) -> bool:
        return self._arc is not None

    def start(self, field: DistanceField, state: State, t: float,
              towards_xy: tuple[float, float] | None = None, planned: list[Arc] | None = None) -> bool:
        """Begin at ``state`` (time ``t``): the ``planned`` arcs (stack/control/manoeuvre.py)
        when given, else turning towards the point ``towards_xy`` if the car points more than
        the tolerance away from it; False if no first arc is admissible."""
        self._field = field
        self._target = None
        self._planned = list(planned or [])
        if self._planned:
            self._arcs = 0
            return self._begin(state, t, reverse=self._planned[0].reverse)
        if towards_xy is not None:
            bearing = math.atan2(towards_xy[1] - state.y, towards_xy[0] - state.x)
            if abs(wrap_angle(bearing - state.theta)) > self.config.heading_tolerance_rad:
                self._target = bearing
        self._arcs = 0
        return self._begin(state, t, reverse=True) or (
            self._target is not None and self._begin(state, t, reverse=False))

    def watch(self, field: DistanceField) -> None:
        """The latest planning map's clearance: the rest of the arc in progress is checked on it
        whenever it changes, and the manoeuvre stops where it no longer keeps the margin (arcs
        are driven open-loop, and a wall seen on the way was free space when they were chosen)."""
        self._latest = field

    def _still_clear(self, state: State, current: Arc, remaining: float) -> bool:
        field = self._latest
        if field is None or field is self._checked or remaining <= 0.05:
            return True
        self._checked = field
        poses = arc(state, current.delta, remaining, self.vehicle.wheelbase_m, reverse=current.reverse)
        pts = footprint_points(self.vehicle, poses[:, 0], poses[:, 1], poses[:, 2])
        clear = field.at(pts.reshape(-1, 2)).reshape(pts.shape[:2]).min(axis=1)
        return bool((clear[1:] >= min(self.config.margin_m, clear[0]) - 1e-3).all())

    def command(self, state: State, t: float) -> DriveCommand | None:
        """The command at ``state``; None once the manoeuvre is over."""
        current = self._arc
        if current is None:
            return None
        cfg, veh = self.config, self.vehicle
        self._travelled += math.hypot(state.x - self._last_xy[0], state.y - self._last_xy[1])
        self._last_xy = (state.x, state.y)
        remaining = current.length_m - self._travelled
        if not self._still_clear(state, current, remaining):
            self._arc, self._planned = None, []
            self.aborted += 1
            return None
        if remaining <= 0.02 or t > self._deadline_s:
            if abs(state.v) > cfg.stopped_speed_mps:
                return DriveCommand(0.0, current.delta, brake=True)  # stop before the next move
            if not self._continue(state, t, reverse=not current.reverse):
                self._arc = None
                return None
            current = self._arc
            assert current is not None
            remaining = current.length_m
        if abs(state.delta - current.delta) > 0.02 and self._travelled < 0.02:
            return DriveCommand(0.0, current.delta)  # turn the wheels before moving
        speed = min(cfg.speed_mps, math.sqrt(2.0 * abs(veh.accel_min) * max(remaining, 0.0)))
        return DriveCommand(-speed if current.reverse else speed, current.delta)

    def _continue(self, state: State, t: float, reverse: bool) -> bool:
        """Start the next arc: the next planned one, or (greedy) if the heading is still off and
        arcs are left."""
        if self._planned:
            return self._begin(state, t, reverse)
        if self._target is None or self._arcs >= self.config.max_arcs:
            return False
        if abs(wrap_angle(self._target - state.theta)) <= self.config.heading_tolerance_rad:
            return False
        return self._begin(state, t, reverse)

    def _begin(self, state: State, t: float, reverse: bool) -> bool:
        assert self._field is not None
        chosen = self._planned.pop(0) if self._planned else self.choose(self._field, state, reverse, self._target)
        if chosen is None:
            return False
        self._arc = chosen
        self._checked = None  # check the new arc on the latest map at its first command
        self._arcs += 1
        self._last_xy = (state.x, state.y)
        self._travelled = 0.0
        self._deadline_s = t + 2.0 * chosen.length_m / self.config.speed_mps + 1.0
        return True

    def choose(self, field: DistanceField, state: State, reverse: bool,
               target: float | None = None) -> Arc | None:
        """The best admissible arc from ``state``: the most heading gained towards ``target``,
        or (no target) the most clearance at its end; None if none is admissible."""
        cfg, veh = self.config, self.vehicle
        centre = veh.centre_offset_m
        best: tuple[tuple[float, ...], Arc] | None = None
        for delta in cfg.steering_candidates:
            delta = float(np.clip(delta, veh.delta_min, veh.delta_max))
            poses = arc(state, delta, cfg.distance_m, veh.wheelbase_m, reverse=reverse)
            pts = footprint_points(veh, poses[:, 0], poses[:, 1], poses[:, 2])
            clear = field.at(pts.reshape(-1, 2)).reshape(pts.shape[:2]).min(axis=1)
            bad = np.nonzero(clear[1:] < min(cfg.margin_m, clear[0]) - 1e-3)[0]
            last = int(bad[0]) if bad.size else len(poses) - 1  # last admissible pose
            length = cfg.distance_m * last / (len(poses) - 1)
            if length < cfg.min_arc_m:
                continue
            end = poses[last]
            if target is not None:
                gain = abs(wrap_angle(target - state.theta)) - abs(wrap_angle(target - end[2]))
                key: tuple[float, ...] = (round(gain, 3), length)
            else:
                c_end = float(field.at(np.array([[end[0] + centre * math.cos(end[2]),
                                                  end[1] + centre * math.sin(end[2])]]))[0])
                key = (round(c_end, 3), -abs(delta))
            if best is None or key > best[0]:
                best = (key, Arc(delta, length, reverse))
        if best is None or (target is not None and best[0][0] <= 0.0):
            return None
        return best[1]
