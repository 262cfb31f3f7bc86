"""vehicle "vesc" through the REST API: settings, requests, and a hardware trial end to end with
the VESC emulator on the other end of a pty and an emulated mapper feeding the bridge.

The worker is a spawned process: it opens the emulator's pty (given through Settings.vesc_port)
and the mapper bridge (the port in the test's racecar.toml); the emulator and the mapper live in
this process. Timings are loose (a shared 2-core machine): the 100 ms brake bound is measured in
tests/vehicle/test_safety.py, not here.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from car_world import GAIN, GOAL, LOOSE, START, room
from fastapi.testclient import TestClient
from netwait import free_port
from server_helpers import AUTH, make_settings, wait_done, wait_for

from server.app import create_app
from server.settings import Settings
from stack.core import ConfigError
from stack.core.errors import VehicleLinkError
from stack.runtime.bridge.replay import EmulatedMapper
from stack.vehicle.vesc import PacketId, VescEmulator


def write_config(path: Path, bridge_port: int) -> Path:
    path.write_text(LOOSE.format(port=bridge_port))
    return path


# ---------------------------------------------------------------- settings and requests (no worker)


def test_settings_from_the_environment(tmp_path: Path) -> None:
    cfg = write_config(tmp_path / "car.toml", 9000)
    s = Settings.from_env({"PREDNAV_HOME": str(tmp_path), "PREDNAV_VESC_PORT": "/dev/ttyACM0",
                           "PREDNAV_HARDWARE_CONFIG": str(cfg)})
    assert s.vesc_configured and s.vesc_port == "/dev/ttyACM0" and s.hardware_config == cfg.resolve()
    assert not Settings(home=tmp_path).vesc_configured
    assert Settings.from_env({"PREDNAV_HOME": str(tmp_path)}, vesc_port="/dev/x").vesc_configured
    with pytest.raises(ConfigError, match="vesc_port"):
        Settings(home=tmp_path, vesc_port=" ")


def test_without_a_vesc_trials_say_how_to_configure_one(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path / "home", start_worker=False))) as api:
        r = api.post("/api/trials", json={"vehicle": "vesc", "goal": GOAL}, headers=AUTH)
        assert r.status_code == 422
        assert "no VESC configured" in r.json()["detail"] and "PREDNAV_VESC_PORT" in r.json()["detail"]
        info = api.get("/api/hardware").json()
        assert info["configured"] is False and "--vesc-port" in info["detail"]
        assert api.get("/api/trials").json()["total"] == 0


def test_hardware_requests_are_checked_and_queued(tmp_path: Path) -> None:
    device = tmp_path / "ttyFAKE"
    device.write_text("")
    settings = make_settings(tmp_path / "home", start_worker=False, vesc_port=str(device),
                             hardware_config=write_config(tmp_path / "car.toml", 9001))
    with TestClient(create_app(settings)) as api:
        info = api.get("/api/hardware").json()
        assert info["configured"] and info["vesc_port"] == str(device) and info["bridge"] == "127.0.0.1:9001"
        for body, match in [({"world": "straight:1", "goal": GOAL}, "'world'"), ({}, "needs 'goal'"),
                            ({"goal": GOAL, "realtime": False}, "real time"),
                            ({"goal": GOAL, "prediction": "oracle"}, "ground truth"),
                            ({"goal": GOAL, "v_max": 10}, "ceiling")]:
            r = api.post("/api/trials", json={"vehicle": "vesc", **body}, headers=AUTH)
            assert r.status_code == 422 and match in r.json()["detail"], (body, r.text)
        r = api.post("/api/trials", json={"vehicle": "vesc", "goal": GOAL, "v_max": 1.5, "name": "hall"},
                     headers=AUTH)
        assert r.status_code == 201, r.text
        t = r.json()
        assert (t["vehicle"], t["world"], t["state"], t["realtime"], t["awaiting_outcome"]) == \
            ("vesc", "hardware", "queued", True, False)
        assert t["config"]["goal_xy"] == GOAL and t["config"]["hardware"]["vesc"]["port"] == str(device)
        assert t["config"]["hardware"]["safety"]["mapper_lost_s"] == 2.0
        r = api.post(f"/api/trials/{t['id']}/end", headers=AUTH)
        assert r.status_code == 409 and "queued" in r.json()["detail"]
        sim = api.post("/api/trials", json={"world": "straight:1"}, headers=AUTH).json()
        r = api.post(f"/api/trials/{sim['id']}/end", headers=AUTH)
        assert r.status_code == 409 and "simulated" in r.json()["detail"]
        device.unlink()
        r = api.post("/api/trials", json={"vehicle": "vesc", "goal": GOAL}, headers=AUTH)
        assert r.status_code == 422 and "does not exist" in r.json()["detail"]


# ---------------------------------------------------------------- end to end through the worker


@dataclass
class Car:
    api: TestClient
    emulator: VescEmulator
    bridge: tuple[str, int]


@pytest.fixture
def car(tmp_path: Path) -> Iterator[Car]:
    port = free_port()
    with VescEmulator(tau_s=0.1, firmware_timeout_s=0.3) as emu:
        settings = make_settings(tmp_path / "home", vesc_port=emu.port,
                                 hardware_config=write_config(tmp_path / "car.toml", port))
        with TestClient(create_app(settings)) as api:
            wait_for(lambda: api.get("/api/health").json()["worker"]["ready"], 60, "worker ready")
            yield Car(api, emu, ("127.0.0.1", port))


def connect_mapper(car: Car) -> EmulatedMapper:
    """The mapper connects once the trial's bridge listens (it is opened when the trial starts)."""
    def attempt() -> EmulatedMapper | None:
        try:
            return EmulatedMapper(car.emulator, room(), START, car.bridge).start()
        except VehicleLinkError:
            return None
    return wait_for(attempt, 20, "the trial's mapper bridge", 0.02)


def brakes_after(emu: VescEmulator, t: float) -> int:
    return sum(1 for r in emu.commands(PacketId.SET_CURRENT_BRAKE) if r.t_s > t)


def test_hardware_trial_started_estopped_ended_and_judged(car: Car) -> None:
    api, emu = car.api, car.emulator
    r = api.post("/api/trials", json={"vehicle": "vesc", "goal": GOAL, "v_max": 1.5, "timeout_s": 60}, headers=AUTH)
    assert r.status_code == 201, r.text
    tid = r.json()["id"]
    mapper = connect_mapper(car)
    try:
        wait_for(lambda: emu.snapshot().erpm > 0.3 * GAIN, 15, "the car driving")
        s = wait_for(lambda: (s := api.get("/api/status").json())["trial_id"] == tid and s.get("pose") and s, 5,
                     "a live snapshot")
        assert (s["state"], s["vehicle"], s["realtime"], s["estop"]) == ("running", "vesc", True, False)
        assert api.get(f"/api/trials/{tid}").json()["state"] == "running"

        t_estop = time.monotonic()
        e = api.post("/api/estop", headers=AUTH).json()
        assert e["engaged"] and e["acknowledged"] and e["braking"] and e["trial_id"] == tid, e
        wait_for(lambda: brakes_after(emu, t_estop) > 0 and emu.snapshot().braking, 1.0, "brake frames at the VESC")
        wait_for(lambda: abs(emu.snapshot().erpm) < 1.0, 3.0, "the car stopped")
        n = brakes_after(emu, t_estop)
        wait_for(lambda: brakes_after(emu, t_estop) > n, 1.0, "the brake held (latched)")
        assert emu.snapshot().braking and api.get("/api/status").json()["estop"] is True

        assert api.post("/api/estop/clear", headers=AUTH).json()["engaged"] is False
        wait_for(lambda: emu.snapshot().erpm > 0.2 * GAIN, 8, "the car driving again after the clear")

        r = api.post(f"/api/trials/{tid}/end", headers=AUTH)
        assert r.status_code == 200, r.text
        t = wait_done(api, tid, 10)
    finally:
        mapper.close()
    assert t["outcome"] is None and t["automatic_outcome"] is None and t["awaiting_outcome"] is True, t
    assert "ended by the operator" in t["message"] and "awaiting the operator's outcome" in t["message"]
    assert t["metrics"]["replans"] > 0 and t["metrics"]["max_speed_mps"] > 0.3 and t["has_log"]
    wait_for(lambda: emu.snapshot().braking, 1.0, "the car left braked")
    assert api.get("/api/status").json()["state"] == "idle"

    r = api.put(f"/api/trials/{tid}/outcome", json={"outcome": "success", "notes": "stopped short of the door"},
                headers=AUTH)
    assert r.status_code == 200, r.text
    t = api.get(f"/api/trials/{tid}").json()
    assert (t["outcome"], t["operator_outcome"], t["automatic_outcome"]) == ("success", "success", None)
    assert t["notes"] == "stopped short of the door" and t["awaiting_outcome"] is False
    assert t["outcome_recorded_at"] is not None
    assert [x["id"] for x in api.get("/api/trials", params={"vehicle": "vesc", "outcome": "success"})
            .json()["items"]] == [tid]


def test_automatic_outcomes_of_hardware_trials_are_stored(car: Car) -> None:
    api = car.api
    # no mapper connects: no pose for mapper_lost_s (2 s) ends the trial as an error
    tid = api.post("/api/trials", json={"vehicle": "vesc", "goal": GOAL}, headers=AUTH).json()["id"]
    t = wait_done(api, tid, 20)
    assert (t["outcome"], t["automatic_outcome"], t["awaiting_outcome"]) == ("error", "error", False), t
    assert "no pose from the mapper" in t["message"]
    # aborted while it waits for its mapper
    tid = api.post("/api/trials", json={"vehicle": "vesc", "goal": GOAL}, headers=AUTH).json()["id"]
    wait_for(lambda: api.get("/api/status").json()["trial_id"] == tid, 10, "the trial running")
    wait_for(lambda: api.post(f"/api/trials/{tid}/abort", headers=AUTH).status_code == 200, 5, "abort delivered")
    t = wait_done(api, tid, 10)
    assert (t["outcome"], t["automatic_outcome"], t["awaiting_outcome"]) == ("aborted", "aborted", False), t
    assert car.emulator.snapshot().braking
