"""``SimVehicle``: the simulated car behind the ``Vehicle`` protocol.

A ``DriveCommand`` (speed, steering, brake) goes through the actuators (``sim.actuators``) into
the single-track truth (``vehicle.single_track``) stepped at ``physics_hz``
(``sim.physics``); the car's footprint is checked against its world's ground-truth grid
(``sim.collision``) after every physics step, and the first contact is latched.

Frames: ``state()`` and ``pose()`` are the paper's rear-axle values in the world frame
(``State`` x, y, v, theta, delta; v the forward speed); ``true_state`` is the full single-track
state at the centre of gravity. Time is simulated seconds since the last ``reset``.
"""

from __future__ import annotations

import math

from stack.core import ConfigError, DriveCommand, OccupancyGrid, Pose2D, State
from stack.core.config import SingleTrackConfig, VehicleConfig
from stack.sim.actuators import Actuators
from stack.sim.collision import CollisionChecker, Footprint
from stack.sim.drive_kernel import drive
from stack.sim.physics import SingleTrackPhysics
from stack.vehicle.single_track import (
    YAW,
    YAW_RATE,
    SingleTrackParams,
    SingleTrackState,
    X,
    Y,
    from_state,
    to_state,
)

_STOP = DriveCommand(0.0, 0.0, brake=False)


class SimVehicle:
    """A simulated car in a ground-truth world; implements ``stack.vehicle.Vehicle``."""

    def __init__(self, grid: OccupancyGrid, *, vehicle: VehicleConfig | None = None,
                 single_track: SingleTrackConfig | None = None, physics_hz: float = 200.0,
                 pose: Pose2D | None = None, v: float = 0.0,
                 unknown_is_obstacle: bool = False) -> None:
        self.vehicle = vehicle if vehicle is not None else VehicleConfig()
        self.single_track = single_track if single_track is not None else SingleTrackConfig()
        self.params = SingleTrackParams.from_config(self.single_track, self.vehicle)
        self.physics = SingleTrackPhysics(self.params, physics_hz)
        self.actuators = Actuators(self.vehicle, self.single_track)
        self._actuator_params = self.actuators.params
        self.collision = CollisionChecker(grid, Footprint.from_config(self.vehicle),
                                          unknown_is_obstacle=unknown_is_obstacle)
        self.reset(pose if pose is not None else Pose2D(0.0, 0.0, 0.0), v)

    # ------------------------------------------------------------------ Vehicle protocol

    def send(self, command: DriveCommand) -> None:
        """Apply ``command`` from now on (held until the next one)."""
        self._command = command

    def state(self) -> State:
        """The true rear-axle state in the paper's order (x, y, v, theta, delta)."""
        return to_state(self.physics.snapshot(), self.params)

    # ------------------------------------------------------------------ simulation

    def reset(self, pose: Pose2D, v: float = 0.0, delta: float = 0.0) -> None:
        """Place the car at rear-axle ``pose`` rolling at forward speed ``v`` [m/s] with steering
        ``delta`` [rad], stopped command, time 0 and no collision."""
        if not (math.isfinite(v) and v >= 0):
            raise ConfigError(f"SimVehicle.reset: v must be finite and >= 0, got {v!r}")
        self.physics.set_state(from_state(State(pose.x, pose.y, v, pose.yaw, delta), self.params))
        self._command = _STOP
        self._time_s = 0.0
        self._debt_s = 0.0
        self._steps = 0
        self._collision_s: float | None = None
        if self.collision.collides(pose):
            self._collision_s = 0.0

    def step(self, dt_s: float) -> int:
        """Advance by the whole physics steps that fit into ``dt_s`` plus the remainder carried
        over from earlier calls; returns the number of physics steps taken."""
        if not (math.isfinite(dt_s) and dt_s >= 0):
            raise ValueError(f"SimVehicle.step: dt_s must be finite and >= 0, got {dt_s!r}")
        h = self.physics.dt_s
        self._debt_s += dt_s
        n = int(self._debt_s / h + 1e-9)
        self._debt_s = max(0.0, self._debt_s - n * h)
        cmd = self._command
        check = self._collision_s is None
        hit = drive(self.params, self._actuator_params, self.physics.state, n, h, float(cmd.steering_rad),
                    float(cmd.speed_mps), bool(cmd.brake), self.collision.kernel, check)
        if check and hit:
            self._collision_s = (self._steps + hit) * h
        self._steps += n
        self._time_s = self._steps * h
        return n

    @property
    def time_s(self) -> float:
        """Simulated time since the last reset (whole physics steps) [s]."""
        return self._time_s

    @property
    def command(self) -> DriveCommand:
        """The command being applied."""
        return self._command

    @property
    def true_state(self) -> SingleTrackState:
        """The full single-track state (CoG reference)."""
        return self.physics.snapshot()

    def pose(self) -> Pose2D:
        """The true rear-axle pose (the footprint's reference) [m, rad]."""
        s = self.physics.state
        lr = self.params.lr_m
        yaw = s[YAW]
        return Pose2D(s[X] - lr * math.cos(yaw), s[Y] - lr * math.sin(yaw), yaw)

    @property
    def yaw_rate(self) -> float:
        """The true yaw rate [rad/s]."""
        return self.physics.state[YAW_RATE]

    @property
    def collided(self) -> bool:
        """Whether the footprint has touched an obstacle since the last reset."""
        return self._collision_s is not None

    @property
    def collision_time_s(self) -> float | None:
        """Simulated time of the first contact since the last reset [s], or None."""
        return self._collision_s

    def in_collision(self) -> bool:
        """Whether the footprint overlaps an obstacle now."""
        return self.collision.collides(self.pose())

    def clearance_m(self) -> float:
        """Distance from the footprint to the nearest obstacle now [m] (0 in contact)."""
        return self.collision.clearance_m(self.pose())
