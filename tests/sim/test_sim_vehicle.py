"""SimVehicle: the Vehicle protocol over the single-track truth, stepping, reset, collisions."""

import math
from collections.abc import Callable

import numpy as np
import pytest

from stack.core import FREE, OCCUPIED, DriveCommand, OccupancyGrid, Pose2D, State
from stack.core.config import VehicleConfig
from stack.sim.sim_vehicle import SimVehicle
from stack.vehicle.interface import Vehicle

FRONT = VehicleConfig().length_m - VehicleConfig().rear_overhang_m  # bumper ahead of rear axle


def _corridor() -> OccupancyGrid:
    """20 m x 5 m free with a wall filling x >= 15 m."""
    data = np.full((100, 400), FREE, dtype=np.int8)
    data[:, 300:] = OCCUPIED
    return OccupancyGrid(data, 0.05)


def _drive(vehicle: Vehicle, command: DriveCommand, seconds: float, sim: SimVehicle) -> State:
    vehicle.send(command)
    for _ in range(round(seconds / 0.02)):  # the tracker's 50 Hz
        sim.step(0.02)
    return vehicle.state()


def test_protocol_send_and_state_reach_the_commanded_speed() -> None:
    car = SimVehicle(_corridor(), pose=Pose2D(1.0, 2.5, 0.0))
    command = DriveCommand(2.0, 0.0)
    s = _drive(car, command, 3.0, car)
    assert car.command == command
    assert s.v == pytest.approx(2.0, abs=1e-3)
    assert s.y == pytest.approx(2.5) and s.theta == pytest.approx(0.0)
    assert s.x > 1.0 + 2.0 * 2.0  # 3 s, accelerating at <= 2.5 m/s^2 for the first ~0.8 s
    assert not car.collided


def test_steering_follows_command_at_the_rate_limit() -> None:
    car = SimVehicle(_corridor(), pose=Pose2D(1.0, 2.5, 0.0), v=1.0)
    car.send(DriveCommand(1.0, 0.25))
    car.step(0.1)
    assert car.state().delta == pytest.approx(0.15)  # 1.5 rad/s for 0.1 s
    car.step(0.1)
    assert car.state().delta == pytest.approx(0.25)


def test_step_takes_whole_physics_steps_and_carries_the_remainder() -> None:
    car = SimVehicle(_corridor(), pose=Pose2D(1.0, 2.5, 0.0), physics_hz=200.0)
    assert car.step(0.0123) == 2
    assert car.time_s == pytest.approx(0.010)
    assert car.step(0.0077) == 2  # 0.0023 carried + 0.0077 = 2 steps
    assert car.time_s == pytest.approx(0.020)
    assert car.step(0.02) == 4


def test_driving_into_a_wall_latches_the_first_contact() -> None:
    gap = 1.0
    car = SimVehicle(_corridor(), pose=Pose2D(15.0 - FRONT - gap, 2.5, 0.0), v=2.0)
    assert car.clearance_m() == pytest.approx(gap, abs=1e-6)
    _drive(car, DriveCommand(2.0, 0.0), 1.0, car)
    assert car.collided and car.in_collision()
    assert car.collision_time_s == pytest.approx(gap / 2.0, abs=0.006)
    assert car.clearance_m() == 0.0


def test_hard_stop_through_the_vehicle() -> None:
    car = SimVehicle(_corridor(), pose=Pose2D(1.0, 2.5, 0.0), v=4.0)
    s = _drive(car, DriveCommand(4.0, 0.0, brake=True), 1.5, car)
    assert s.v == 0.0
    assert s.x - 1.0 == pytest.approx(4.0**2 / (2 * 9.0), rel=0.02)


def test_reset_restores_pose_speed_and_clears_collision() -> None:
    car = SimVehicle(_corridor(), pose=Pose2D(14.9, 2.5, 0.0))
    assert car.collided  # placed in the wall
    car.reset(Pose2D(3.0, 2.0, 0.5), v=1.5, delta=0.1)
    s = car.state()
    assert (s.x, s.y, s.theta, s.delta) == pytest.approx((3.0, 2.0, 0.5, 0.1))
    assert s.v == pytest.approx(1.5)
    assert not car.collided and car.time_s == 0.0
    assert car.command == DriveCommand(0.0, 0.0)


def test_true_state_is_the_cog_and_state_the_rear_axle() -> None:
    car = SimVehicle(_corridor(), pose=Pose2D(3.0, 2.0, math.pi / 2), v=1.0)
    t = car.true_state
    lr = car.params.lr_m
    assert (t.x, t.y) == pytest.approx((3.0, 2.0 + lr))
    assert car.pose() == Pose2D(car.state().x, car.state().y, car.state().theta)
    assert car.yaw_rate == t.yaw_rate


def test_bad_arguments_raise() -> None:
    car = SimVehicle(_corridor(), pose=Pose2D(3.0, 2.0, 0.0))
    with pytest.raises(ValueError):
        car.step(-1.0)
    with pytest.raises(ValueError):
        car.reset(Pose2D(3.0, 2.0, 0.0), v=-1.0)


def _interpreted_drive(monkeypatch: pytest.MonkeyPatch) -> Callable[..., int]:
    """``drive_kernel.drive`` as plain Python: its own source and every compiled function it calls
    (actuators, RK4 step, single-track model, footprint test) as their Python source (``py_func``)."""
    from stack.sim import drive_kernel, footprint_kernel, physics
    from stack.vehicle import single_track

    for module, names in ((drive_kernel, ("actuator_inputs", "rk4_step", "collides_at")),
                          (physics, ("constrain_inputs", "rhs", "kinematic_projection")),
                          (single_track, ("kinematic_slip",)),
                          (footprint_kernel, ("centre_distance", "lattice_hits"))):
        for name in names:
            monkeypatch.setattr(module, name, getattr(module, name).py_func)
    return drive_kernel.drive.py_func


@pytest.mark.parametrize("world", ["office:10004", "building_31"])
def test_the_compiled_drive_gives_its_interpreted_source_s_states_to_the_bit(world: str,
                                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    from stack.world.spec import load_world

    w = load_world(world)
    car = SimVehicle(w.grid, pose=w.start)
    car.step(0.0)  # compiled before the Python forms are patched into the kernels' modules
    interpreted = _interpreted_drive(monkeypatch)
    state, h = car.physics.state.copy(), car.physics.dt_s
    steps, collision_s = 0, None
    rng = np.random.default_rng(5)
    fast = 0
    for k in range(400):  # 8 s of random commands: full lock, reverse, brakes, speeds up to 6 m/s
        command = DriveCommand(float(rng.uniform(-1.0, 6.0)), float(rng.uniform(-0.5, 0.5)),
                               brake=bool(rng.random() < 0.1))
        car.send(command)
        n = car.step(0.02 if k % 7 else 0.0137)  # uneven periods carry a remainder
        check = collision_s is None
        hit = interpreted(car.params, car.actuators.params, state, n, h, command.steering_rad, command.speed_mps,
                          command.brake, car.collision.kernel, check)
        if check and hit:
            collision_s = (steps + hit) * h
        steps += n
        assert car.physics.state.tolist() == state.tolist()
        assert car.collision_time_s == collision_s
        fast += car.physics.state[3] > car.params.v_switch
    assert fast > 50  # the dynamic branch ran, not only the kinematic one
    assert car.collision_time_s is not None  # and the car hit a wall: the contact time was compared
