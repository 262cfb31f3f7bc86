"""Bench cases for the simulator's car: one physics step and footprint collision checks.

``physics_step`` is one RK4 step of the single-track truth at 200 Hz, mid-corner at 3 m/s (the
dynamic branch). ``sim_vehicle_step`` is one physics step as ``SimVehicle`` takes it
(actuators + physics + per-step collision check, far from walls). ``collision_check`` is the
footprint test next to a wall, where the fast path cannot decide and the lattice is sampled;
``clearance`` is the footprint's clearance at the same spot.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from stack.core import FREE, OCCUPIED, DriveCommand, OccupancyGrid, Pose2D, State
from stack.core.config import SingleTrackConfig, VehicleConfig

if TYPE_CHECKING:
    from stack.sim.collision import CollisionChecker


def _corridor() -> OccupancyGrid:
    """A 20 m x 10 m room at 0.05 m with a wall filling x >= 15 m."""
    data = np.full((200, 400), FREE, dtype=np.int8)
    data[:, 300:] = OCCUPIED
    return OccupancyGrid(data, 0.05)


def _physics_step() -> Callable[[], object]:
    from stack.sim.physics import SingleTrackPhysics
    from stack.vehicle.single_track import SingleTrackParams, from_state

    params = SingleTrackParams.from_config(SingleTrackConfig(), VehicleConfig())
    physics = SingleTrackPhysics(params, 200.0, from_state(State(0.0, 0.0, 3.0, 0.0, 0.2), params))
    step = physics.step
    return lambda: step(0.0, 0.0)


def _sim_vehicle_step() -> Callable[[], object]:
    from stack.sim.sim_vehicle import SimVehicle

    car = SimVehicle(_corridor(), pose=Pose2D(5.0, 3.0, 0.0), v=1.0)  # circles within the room
    car.send(DriveCommand(1.0, 0.1))
    return lambda: car.step(car.physics.dt_s)


def _checker_near_wall() -> tuple[CollisionChecker, Pose2D]:
    from stack.sim.collision import CollisionChecker, Footprint

    vc = VehicleConfig()
    checker = CollisionChecker(_corridor(), Footprint.from_config(vc))
    return checker, Pose2D(15.0 - (vc.length_m - vc.rear_overhang_m) - 0.03, 5.0, 0.0)


def _collision_check() -> Callable[[], object]:
    checker, pose = _checker_near_wall()
    return lambda: checker.collides(pose)


def _clearance() -> Callable[[], object]:
    checker, pose = _checker_near_wall()
    return lambda: checker.clearance_m(pose)


CASES: dict[str, Callable[[], Callable[[], object]]] = {
    "physics_step": _physics_step,
    "sim_vehicle_step": _sim_vehicle_step,
    "collision_check": _collision_check,
    "clearance": _clearance,
}
