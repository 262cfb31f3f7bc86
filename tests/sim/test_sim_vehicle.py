"""SimVehicle: the Vehicle protocol over the single-track truth, stepping, reset, collisions."""

import math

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


class _PythonDrive:
    """The 200 Hz loop as plain Python, the form before stack/sim/drive_kernel.py: the model's
    functions' own Python source (``py_func``), the RK4 step and the footprint test as they were."""

    def __init__(self, car: SimVehicle) -> None:
        from stack.sim.actuators import actuator_inputs
        from stack.vehicle.single_track import constrain_inputs, rhs

        self.car = car
        self.state = car.physics.state.tolist()
        self.inputs, self.constrain, self.rhs = actuator_inputs.py_func, constrain_inputs.py_func, rhs.py_func
        self.steps = 0
        self.collision_s: float | None = None

    def _step(self, sv: float, a: float) -> None:
        p, h = self.car.params, self.car.physics.dt_s
        hh = 0.5 * h
        s = self.state
        x, y, d, v, yaw, r, b = s
        sv, a = self.constrain(p, d, v, sv, a)
        k1 = self.rhs(p, d, v, yaw, r, b, sv, a)
        k2 = self.rhs(p, d + hh * k1[2], v + hh * k1[3], yaw + hh * k1[4], r + hh * k1[5], b + hh * k1[6], sv, a)
        k3 = self.rhs(p, d + hh * k2[2], v + hh * k2[3], yaw + hh * k2[4], r + hh * k2[5], b + hh * k2[6], sv, a)
        k4 = self.rhs(p, d + h * k3[2], v + h * k3[3], yaw + h * k3[4], r + h * k3[5], b + h * k3[6], sv, a)
        w = h / 6.0
        s[0] = x + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        s[1] = y + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        d = d + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        v = v + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
        yaw = yaw + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
        d = min(max(d, p.delta_min), p.delta_max)
        s[2], s[3] = d, v
        if not -math.pi <= yaw < math.pi:
            yaw = (yaw + math.pi) % (2.0 * math.pi) - math.pi
        s[4] = yaw
        if v < p.v_switch:
            beta = math.atan(p.lr_m * math.tan(d) / p.wheelbase_m)
            s[5], s[6] = v * math.cos(beta) * math.tan(d) / p.wheelbase_m, beta
        else:
            s[5] = r + w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            s[6] = b + w * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])

    def _collides(self, x: float, y: float, yaw: float) -> bool:
        check = self.car.collision
        off = check.footprint.centre_offset_m
        cx, cy = x + off * math.cos(yaw) - check._ox, y + off * math.sin(yaw) - check._oy
        col = math.floor((check._c * cx + check._s * cy) * check._inv_res) + 1
        row = math.floor((-check._s * cx + check._c * cy) * check._inv_res) + 1
        d = check._dist_m
        inside = 0 <= row < d.shape[0] and 0 <= col < d.shape[1]
        if inside and float(d[row, col]) > check._fast_radius_m:
            return False
        c, s = math.cos(yaw), math.sin(yaw)
        body = check._lattice
        wx = (x - check._ox) + c * body[:, 0] - s * body[:, 1]
        wy = (y - check._oy) + s * body[:, 0] + c * body[:, 1]
        gx = (check._c * wx + check._s * wy) * check._inv_res + 1.0
        gy = (-check._s * wx + check._c * wy) * check._inv_res + 1.0
        cols = np.clip(np.floor(gx).astype(np.intp), 0, d.shape[1] - 1)
        rows = np.clip(np.floor(gy).astype(np.intp), 0, d.shape[0] - 1)
        return bool((d[rows, cols] == 0.0).any())

    def step(self, command: DriveCommand, n: int) -> None:
        s, h, lr = self.state, self.car.physics.dt_s, self.car.params.lr_m
        ap = self.car.actuators.params
        for _ in range(n):
            sv, a = self.inputs(ap, command.steering_rad, command.speed_mps, command.brake, s[2],
                                s[3] * math.cos(s[6]), h)
            self._step(sv, a)
            self.steps += 1
            rear_x, rear_y = s[0] - lr * math.cos(s[4]), s[1] - lr * math.sin(s[4])
            if self.collision_s is None and self._collides(rear_x, rear_y, s[4]):
                self.collision_s = self.steps * h


@pytest.mark.parametrize("world", ["office:10004", "building_31"])
def test_the_compiled_drive_gives_the_python_loops_states_to_the_bit(world: str) -> None:
    from stack.world.spec import load_world

    w = load_world(world)
    car = SimVehicle(w.grid, pose=w.start)
    ref = _PythonDrive(car)
    rng = np.random.default_rng(5)
    fast = 0
    for k in range(400):  # 8 s of random commands: full lock, reverse, brakes, speeds up to 6 m/s
        command = DriveCommand(float(rng.uniform(-1.0, 6.0)), float(rng.uniform(-0.5, 0.5)),
                               brake=bool(rng.random() < 0.1))
        car.send(command)
        n = car.step(0.02 if k % 7 else 0.0137)  # uneven periods carry a remainder
        ref.step(command, n)
        assert car.physics.state.tolist() == ref.state
        assert car.collision_time_s == ref.collision_s
        fast += car.physics.state[3] > car.params.v_switch
    assert fast > 50  # the dynamic branch ran, not only the kinematic one
    assert car.collision_time_s is not None  # and the car hit a wall: the contact time was compared
