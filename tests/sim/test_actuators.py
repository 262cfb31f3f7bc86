"""Actuators: steering rate and bounds, speed response and its acceleration bounds, brake."""

import math

import pytest

from stack.core import DriveCommand
from stack.core.config import SingleTrackConfig, VehicleConfig
from stack.sim.actuators import Actuators
from stack.vehicle.single_track import GRAVITY

ACT = Actuators()
VC = VehicleConfig()
DT = 0.005


def test_steering_rate_is_limited() -> None:
    sv, _ = ACT.inputs(DriveCommand(1.0, 0.3), 0.0, 1.0, DT)
    assert sv == VC.steer_rate_max  # 0.3 rad away: 60 rad/s wanted, 1.5 allowed
    sv, _ = ACT.inputs(DriveCommand(1.0, -0.3), 0.0, 1.0, DT)
    assert sv == VC.steer_rate_min


def test_steering_arrives_without_overshoot() -> None:
    sv, _ = ACT.inputs(DriveCommand(1.0, 0.101), 0.1, 1.0, DT)
    assert 0.1 + sv * DT == pytest.approx(0.101)


def test_steering_command_clipped_to_bounds() -> None:
    delta = 0.0
    for _ in range(400):  # 2 s: far longer than 0.3 rad / 1.5 rad/s
        sv, _ = ACT.inputs(DriveCommand(1.0, 1.0), delta, 1.0, DT)
        assert VC.steer_rate_min <= sv <= VC.steer_rate_max
        delta += sv * DT
    assert delta == pytest.approx(VC.delta_max)


def test_speed_first_order_response_within_accel_bounds() -> None:
    tau = SingleTrackConfig().speed_tau_s
    _, a = ACT.inputs(DriveCommand(2.1, 0.0), 0.0, 2.0, DT)
    assert a == pytest.approx(0.1 / tau)  # small error: proportional
    _, a = ACT.inputs(DriveCommand(8.0, 0.0), 0.0, 0.0, DT)
    assert a == VC.accel_max
    _, a = ACT.inputs(DriveCommand(0.0, 0.0), 0.0, 4.0, DT)
    assert a == VC.accel_min
    # integrated, the speed approaches the command with time constant tau
    v = 1.0
    for _ in range(int(tau / DT)):
        v += ACT.inputs(DriveCommand(1.2, 0.0), 0.0, v, DT)[1] * DT
    assert v == pytest.approx(1.2 - 0.2 * math.exp(-1), abs=2e-3)


def test_commanded_speed_clamped_to_reverse_limit_and_ceiling() -> None:
    _, a = ACT.inputs(DriveCommand(-3.0, 0.0), 0.0, -VC.v_reverse_max, DT)
    assert a == 0.0  # reversing no faster than v_reverse_max
    _, a = ACT.inputs(DriveCommand(-0.5, 0.0), 0.0, 0.0, DT)
    assert a < 0.0  # from a standstill a reverse command backs up
    v_ceiling = VC.v_ceiling
    _, a = ACT.inputs(DriveCommand(100.0, 0.0), 0.0, v_ceiling, DT)
    assert a == 0.0


def test_brake_is_the_friction_limited_full_stop() -> None:
    _, a = ACT.inputs(DriveCommand(5.0, 0.1, brake=True), 0.0, 4.0, DT)
    st = SingleTrackConfig()
    assert a == -min(st.mu * GRAVITY, st.brake_decel_max)
    slippery = Actuators(single_track=SingleTrackConfig(mu=0.5))
    assert slippery.inputs(DriveCommand(0.0, 0.0, brake=True), 0.0, 4.0, DT)[1] == pytest.approx(
        -0.5 * GRAVITY)


def test_brake_stops_without_reversing_from_either_direction() -> None:
    for v0 in (0.3, -0.3):
        v = v0
        for _ in range(200):  # 1 s: far longer than the stop takes
            v += ACT.inputs(DriveCommand(0.0, 0.0, brake=True), 0.0, v, DT)[1] * DT
            assert v * v0 >= -1e-12  # never crosses zero
        assert v == pytest.approx(0.0, abs=1e-12)
    _, a = ACT.inputs(DriveCommand(0.0, 0.0, brake=True), 0.0, -2.0, DT)
    st = SingleTrackConfig()
    assert a == min(st.mu * GRAVITY, st.brake_decel_max)  # backing up, the brake pushes forward


def test_non_finite_command_counts_as_zero() -> None:
    sv, a = ACT.inputs(DriveCommand(math.nan, math.inf), 0.1, 1.0, DT)
    assert sv < 0  # back towards straight
    assert a < 0  # slowing down
