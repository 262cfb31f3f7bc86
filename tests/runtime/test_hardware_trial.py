"""A hardware trial end to end: the VESC emulator behind a pty, a fake mapper over the socket.

The fake mapper (EmulatedMapper) integrates the emulated motor's speed and servo into a pose and
sends it with a fully known 10 m x 6 m room, so the loop closes through the real bytes: plan ->
track -> mux -> VESC frames -> emulated motor -> odometry -> bridge -> plan. A room whose far half
is unknown checks that the metrics come from the maps the car plans on, as in simulation.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from stack.core import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, Pose2D
from stack.core.config import BridgeConfig, HardwareConfig, SafetyConfig, VescConfig
from stack.core.interfaces import Prediction
from stack.runtime import hardware_trial
from stack.runtime.bridge.mapper_bridge import MapperBridge
from stack.runtime.bridge.replay import EmulatedMapper
from stack.runtime.control_cycle import ControlCycle
from stack.runtime.hardware_trial import HardwareControls, HardwareTrialResult, HardwareTrialSpec, run_hardware_trial
from stack.runtime.outcome import Outcome
from stack.runtime.telemetry import read_records
from stack.vehicle.vesc import EmulatorFault, PacketId, VescEmulator, VescVehicle

START = Pose2D(1.0, 3.0, 0.0)
GAIN = 4614.0  # ERPM per m/s (racecar default)


def room() -> OccupancyGrid:
    data = np.full((120, 200), FREE, dtype=np.int8)
    data[:3, :] = data[-3:, :] = data[:, :3] = data[:, -3:] = OCCUPIED
    return OccupancyGrid(data, 0.05)


@dataclass
class Rig:
    emulator: VescEmulator
    car: VescVehicle
    bridge: MapperBridge
    mapper: EmulatedMapper
    hardware: HardwareConfig


def half_unknown_room() -> OccupancyGrid:
    """The room with everything beyond x = 2 m unknown to the mapper (the goal lies there)."""
    data = room().data.copy()
    data[:, 40:] = UNKNOWN
    return OccupancyGrid(data, 0.05)


@contextlib.contextmanager
def make_rig(grid: OccupancyGrid) -> Iterator[Rig]:
    # The 100 ms stall/silence bound is measured in tests/vehicle/test_safety.py. This machine is
    # shared (2 cores, other jobs): a loop tick or a reply can be late by ~100 ms here, which on
    # the car would rightly trip the watchdog, so these flow tests use loose deadlines.
    hw = HardwareConfig(vesc=VescConfig(link_timeout_s=0.4),
                        safety=SafetyConfig(loop_deadline_s=0.4, brake_bound_s=0.5, mapper_lost_s=0.8),
                        bridge=BridgeConfig(port=0))
    with VescEmulator(tau_s=0.1, firmware_timeout_s=0.3) as emu, MapperBridge(hw.bridge) as bridge:
        car = VescVehicle(hw.vesc, port=emu.port).open()
        with EmulatedMapper(emu, grid, START, bridge.address) as mapper:
            yield Rig(emu, car, bridge, mapper, hw)
        car.close()


@pytest.fixture
def rig() -> Iterator[Rig]:
    with make_rig(room()) as r:
        yield r


def start_trial(rig: Rig, spec: HardwareTrialSpec, controls: HardwareControls, log: Path | None = None,
                statuses: list | None = None) -> tuple[threading.Thread, list[HardwareTrialResult]]:
    out: list[HardwareTrialResult] = []

    def go() -> None:
        out.append(run_hardware_trial(spec, hardware=rig.hardware, log_path=log, controls=controls,
                                      observer=statuses.append if statuses is not None else None,
                                      vehicle=rig.car, map_source=rig.bridge))

    th = threading.Thread(target=go, daemon=True)
    th.start()
    return th, out


def wait_for(cond, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.01)
    return bool(cond())


def test_started_estopped_ended(rig: Rig, tmp_path: Path) -> None:
    controls, statuses = HardwareControls(), []
    th, out = start_trial(rig, HardwareTrialSpec(goal_xy=(8.5, 3.0), v_max=1.5, timeout_s=20.0), controls,
                          tmp_path / "trial.jsonl", statuses)
    assert wait_for(lambda: rig.emulator.snapshot().erpm > 0.5 * GAIN, 5.0), f"the car never started: {out}"
    assert rig.emulator.snapshot().erpm <= 1.5 * GAIN * 1.02  # v_max holds at the motor
    controls.estop = True
    t_estop = time.monotonic()
    assert wait_for(lambda: rig.emulator.snapshot().braking, 0.5)
    brakes = [r.t_s for r in rig.emulator.commands(PacketId.SET_CURRENT_BRAKE) if r.t_s > t_estop]
    assert brakes and brakes[0] - t_estop < 0.1  # through the watchdog thread, not the 5 Hz planner
    assert wait_for(lambda: abs(rig.emulator.snapshot().erpm) < 1.0, 2.0)
    time.sleep(0.3)
    assert rig.emulator.snapshot().braking and abs(rig.emulator.snapshot().erpm) < 1.0  # latched
    controls.end = True
    th.join(timeout=5.0)
    assert not th.is_alive() and out
    res = out[0]
    assert res.outcome is None and not res.goal_reached and res.message == "ended by the operator"
    assert res.metrics.replans > 0 and res.metrics.path_length_m > 0.05 and res.metrics.max_speed_mps > 0.3
    assert statuses and statuses[-1].observed_map is not None
    kinds = {r["kind"] for r in read_records(tmp_path / "trial.jsonl")}
    assert {"header", "map", "plan", "poses", "result"} <= kinds
    assert rig.emulator.snapshot().braking  # the car is left braked


def test_drives_to_the_goal_by_odometry(rig: Rig) -> None:
    controls = HardwareControls()
    th, out = start_trial(rig, HardwareTrialSpec(goal_xy=(4.0, 3.0), v_max=1.5, timeout_s=15.0), controls)
    th.join(timeout=20.0)
    assert out, "the trial did not end"
    res = out[0]
    assert res.goal_reached and res.outcome is None, res.message
    assert res.metrics.time_to_goal_s is not None and res.summary()["outcome"] is None
    assert rig.mapper.pose.distance_to(4.0, 3.0) < 1.0
    assert wait_for(lambda: abs(rig.emulator.snapshot().erpm) < 1.0, 2.0)


def test_abort_is_aborted_and_braked(rig: Rig) -> None:
    controls = HardwareControls()
    th, out = start_trial(rig, HardwareTrialSpec(goal_xy=(8.5, 3.0), v_max=1.5), controls)
    assert wait_for(lambda: rig.emulator.snapshot().erpm > 0.3 * GAIN, 5.0)
    controls.abort = True
    th.join(timeout=5.0)
    assert out and out[0].outcome == Outcome.ABORTED
    assert wait_for(lambda: rig.emulator.snapshot().braking, 0.5)


def test_unplugged_vesc_ends_in_error_and_the_firmware_brakes(rig: Rig) -> None:
    controls = HardwareControls()
    th, out = start_trial(rig, HardwareTrialSpec(goal_xy=(8.5, 3.0), v_max=1.5), controls)
    assert wait_for(lambda: rig.emulator.snapshot().erpm > 0.3 * GAIN, 5.0)
    rig.emulator.inject(EmulatorFault.UNPLUG)
    th.join(timeout=5.0)
    assert out and out[0].outcome == Outcome.ERROR
    assert "VESC link closed" in out[0].message
    assert wait_for(lambda: rig.emulator.snapshot().timed_out and rig.emulator.snapshot().braking, 1.0)


def test_silent_mapper_brakes_then_ends_in_error(rig: Rig) -> None:
    controls = HardwareControls()
    th, out = start_trial(rig, HardwareTrialSpec(goal_xy=(8.5, 3.0), v_max=1.5), controls)
    assert wait_for(lambda: rig.emulator.snapshot().erpm > 0.3 * GAIN, 5.0)
    rig.mapper.paused = True
    assert wait_for(lambda: rig.emulator.snapshot().braking, 0.6)  # pose_timeout_s 0.3
    th.join(timeout=5.0)
    assert out and out[0].outcome == Outcome.ERROR and "no pose from the mapper" in out[0].message


def test_a_planner_that_raises_ends_the_trial_as_error_and_braked(rig: Rig, monkeypatch) -> None:
    calls = []

    def boom(self, *args, **kwargs):
        calls.append(threading.current_thread().name)
        raise RuntimeError("planner exploded")

    monkeypatch.setattr(ControlCycle, "run", boom)
    th, out = start_trial(rig, HardwareTrialSpec(goal_xy=(8.5, 3.0), v_max=1.5), HardwareControls())
    th.join(timeout=10.0)
    assert out and out[0].outcome == Outcome.ERROR, out
    assert "planner exploded" in out[0].message and "Traceback" in out[0].message
    assert calls == ["planner"]  # on the background thread; its error reached the loop's
    assert wait_for(lambda: rig.emulator.snapshot().braking, 1.0)


def test_spec_rejects_ground_truth_modes() -> None:
    with pytest.raises(ValueError, match="ground truth"):
        replace(HardwareTrialSpec(goal_xy=(1.0, 1.0)), prediction="oracle")


class FreeFill:
    """A stand-in predictor: every unknown cell of the observed map is predicted free."""

    name = "free-fill"

    def predict(self, observed: OccupancyGrid, pose: Pose2D) -> Prediction:
        data = observed.data.copy()
        data[data == UNKNOWN] = FREE
        return Prediction(observed.with_data(data), None)


def test_shares_and_latencies_come_from_the_maps_it_plans_on(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(hardware_trial, "make_predictor", lambda *args, **kwargs: FreeFill())
    controls = HardwareControls()
    with make_rig(half_unknown_room()) as r:
        th, out = start_trial(r, HardwareTrialSpec(goal_xy=(8.5, 3.0), v_max=1.0, timeout_s=20.0), controls,
                              tmp_path / "trial.jsonl")
        assert wait_for(lambda: r.emulator.snapshot().erpm > 0.3 * GAIN, 5.0), f"the car never started: {out}"
        time.sleep(1.0)
        controls.end = True
        th.join(timeout=5.0)
    assert out, "the trial did not end"
    res = out[0]
    assert res.outcome is None and res.message == "ended by the operator", res.message
    m = res.metrics
    # the plans reach into the unknown half (the goal is there): unknown on the observed map, predicted
    # on the planning map; the same knots, since the stand-in predicts every unknown cell
    assert m.replans > 0 and 0.0 < m.unknown_share <= 1.0
    assert m.predicted_share == pytest.approx(m.unknown_share)
    assert {"predict", "plan_cycle", "rrt", "dt_solve"} <= set(m.stage_latency)
    assert 0.0 < m.min_clearance_m < 3.0  # measured on the observed map (walls 2-3 m away)
    summary = res.summary()
    assert summary["unknown_share"] == round(m.unknown_share, 4) and "plan_cycle" in summary["stage_latency_ms"]
    records = list(read_records(tmp_path / "trial.jsonl"))
    maps = [rec for rec in records if rec["kind"] == "map"]
    assert maps and {"grid", "stamp", "predict_ms"} <= set(maps[0])
    assert any(rec["kind"] == "prediction" for rec in records)  # the planning map differs from the observed
    assert records[-1]["kind"] == "result" and records[-1]["unknown_share"] == summary["unknown_share"]
