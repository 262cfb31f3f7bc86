"""The real-car path with the VESC emulator on a pty (the worker opens it, as on the car): the
serial link lost mid-trial (``unplug``) and the worker hung mid-trial (SIGSTOP). In both the car
brakes without the server's help: the VESC's firmware command timeout (``timeout_msec``, here
0.3 s) fires when commands stop. The trial ends as ``error``, nothing is left ``running``, rows
and the latch are kept. Timings are loose (a shared machine); docs/reliability.md has the figures."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from car_world import GAIN, GOAL, LOOSE, START, room
from fastapi.testclient import TestClient
from fault_helpers import AUTH, TOKEN, alive, check_invariants, committed_rows, wait_for
from netwait import free_port

from server.app import create_app
from server.settings import Settings
from stack.core.errors import VehicleLinkError
from stack.runtime.bridge.replay import EmulatedMapper
from stack.vehicle.vesc import VescEmulator

FIRMWARE_TIMEOUT_S = 0.3




@dataclass
class Car:
    api: TestClient
    emulator: VescEmulator
    bridge: tuple[str, int]
    db: Path


@pytest.fixture
def car(tmp_path: Path) -> Iterator[Car]:
    port = free_port()
    (tmp_path / "car.toml").write_text(LOOSE.format(port=port))
    with VescEmulator(tau_s=0.1, firmware_timeout_s=FIRMWARE_TIMEOUT_S) as emu:
        settings = Settings(home=tmp_path / "home", token=TOKEN, vesc_port=emu.port,
                            hardware_config=tmp_path / "car.toml")
        with TestClient(create_app(settings)) as api:
            wait_for(lambda: api.get("/api/health").json()["worker"]["ready"], 60, "worker ready")
            yield Car(api, emu, ("127.0.0.1", port), settings.db_path)


def drive(car: Car) -> tuple[int, EmulatedMapper]:
    """A hardware trial, its mapper connected, the car driving."""
    r = car.api.post("/api/trials", json={"vehicle": "vesc", "goal": GOAL, "v_max": 1.5, "timeout_s": 60},
                     headers=AUTH)
    assert r.status_code == 201, r.text

    def attempt() -> EmulatedMapper | None:
        try:
            return EmulatedMapper(car.emulator, room(), START, car.bridge).start()
        except VehicleLinkError:
            return None
    mapper = wait_for(attempt, 20, "the trial's mapper bridge", 0.02)
    wait_for(lambda: car.emulator.snapshot().erpm > 0.3 * GAIN, 15, "the car driving")
    return int(r.json()["id"]), mapper


def stopped_after(emu: VescEmulator, t0: float, timeout_s: float) -> float:
    """Seconds from t0 (monotonic) until the emulated motor brakes (firmware timeout or a brake frame)."""
    snap = wait_for(lambda: (s := emu.snapshot()).braking and s, timeout_s, "the car braking", 0.005)
    return snap.t_s - t0


def test_serial_link_loss_brakes_the_car_and_ends_the_trial_as_error(car: Car) -> None:
    tid, mapper = drive(car)
    before = committed_rows(car.db)
    try:
        t0 = time.monotonic()
        car.emulator.inject("unplug")
        braked_s = stopped_after(car.emulator, t0, 2.0)
        print(f"link lost -> braking at the VESC after {braked_s * 1e3:.0f} ms "
              f"(firmware timeout {FIRMWARE_TIMEOUT_S} s)")
        assert car.emulator.snapshot().timed_out
        wait_for(lambda: abs(car.emulator.snapshot().erpm) < 1.0, 5, "the car stopped")
        t = wait_for(lambda: (t := car.api.get(f"/api/trials/{tid}").json())["state"] == "done" and t, 20,
                     "the trial to end")
    finally:
        mapper.close()
    assert t["automatic_outcome"] == "error", t
    wait_for(lambda: car.api.get("/api/status").json()["state"] == "idle", 10, "idle")
    check_invariants(car.db, before, estop=False, api_estop=car.api.get("/api/status").json()["estop"])


def test_hung_worker_on_the_car_is_braked_by_the_vesc_and_killed(car: Car) -> None:
    tid, mapper = drive(car)
    before = committed_rows(car.db)
    pid = car.api.get("/api/health").json()["worker"]["pid"]
    try:
        t0 = time.monotonic()
        os.kill(pid, signal.SIGSTOP)
        braked_s = stopped_after(car.emulator, t0, 2.0)
        print(f"worker stopped -> braking at the VESC after {braked_s * 1e3:.0f} ms (firmware timeout)")
        wait_for(lambda: not alive(pid), 5, "the hung worker killed")
        t = wait_for(lambda: (t := car.api.get(f"/api/trials/{tid}").json())["state"] == "done" and t, 10,
                     "the trial to end")
        assert t["automatic_outcome"] == "error" and "declared hung" in t["message"], t
        assert "firmware command timeout" in t["message"]
        wait_for(lambda: abs(car.emulator.snapshot().erpm) < 1.0, 5, "the car stopped")
    finally:
        if alive(pid):
            os.kill(pid, signal.SIGCONT)
        mapper.close()
    wait_for(lambda: car.api.get("/api/health").json()["worker"]["ready"], 60, "a new worker")
    check_invariants(car.db, before, estop=False, api_estop=car.api.get("/api/status").json()["estop"])
