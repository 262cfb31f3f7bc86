"""The entry point of a trial on the real car: run_hardware_trial (the server's ``vehicle = vesc`` path).

It opens what the caller did not pass: the VESC (VescVehicle on HardwareConfig.vesc.port) and
the mapper bridge (MapperBridge on HardwareConfig.bridge), builds the predictor and runs the
autonomy loop (stack/runtime/loop.py, the same loop as ``run_trial``'s) on the car's platform
and the wall clock (stack/runtime/onboard.py), with the same Controls / observer seams. Opening
the VESC or the bridge fails before anything moves (VehicleLinkError); a bad spec raises
ConfigError. The spec, controls and result are defined in stack/runtime/hardware_spec.py.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from stack.core import UNKNOWN, OccupancyGrid
from stack.core.config import HardwareConfig, StackConfig
from stack.core.interfaces import MapSource
from stack.runtime.bridge.mapper_bridge import MapperBridge
from stack.runtime.hardware_spec import HardwareControls, HardwareTrialResult, HardwareTrialSpec
from stack.runtime.latency import LatencyRecorder
from stack.runtime.loop import AutonomyLoop, Controls, LiveStatus
from stack.runtime.onboard import CarPlatform, WallClock
from stack.runtime.predictors import make_predictor
from stack.runtime.recorder import TrialRecorder
from stack.runtime.telemetry import TelemetryWriter
from stack.vehicle.interface import Vehicle
from stack.vehicle.vesc import VescVehicle, load_hardware_config

log = logging.getLogger(__name__)

__all__ = ["HardwareControls", "HardwareTrialResult", "HardwareTrialSpec", "hardware_config", "load_hardware_config",
           "run_hardware_trial"]


def hardware_config(spec: HardwareTrialSpec, base: StackConfig | None = None) -> StackConfig:
    """The stack config of a hardware trial: ``base`` with the trial's v_max and timeout."""
    cfg = base or StackConfig()
    return dataclasses.replace(
        cfg,
        smoothing=dataclasses.replace(cfg.smoothing, v_max=max(spec.v_max, cfg.smoothing.v_min + 1e-3)),
        loop=dataclasses.replace(cfg.loop, timeout_s=spec.timeout_s),
    )


def run_hardware_trial(spec: HardwareTrialSpec, *, hardware: HardwareConfig | None = None,
                       base_config: StackConfig | None = None, log_path: Path | None = None,
                       controls: Controls | None = None, observer: Callable[[LiveStatus], None] | None = None,
                       vehicle: Vehicle | None = None, map_source: MapSource | None = None,
                       home: Path | None = None) -> HardwareTrialResult:
    """Run one trial on the car until it ends; the car is braked when this returns.

    ``hardware`` None reads the shipped racecar.toml. ``vehicle`` / ``map_source`` None open the
    VESC and start the bridge from ``hardware`` (and close them at the end); tests pass an
    emulator-backed VescVehicle and their own bridge. ``controls`` may be a HardwareControls
    (``end`` finishes the trial for the operator to judge). ``home`` is the data dir whose models
    a learned ``spec.prediction`` names (None: the shipped model only).
    """
    hw = hardware if hardware is not None else load_hardware_config()
    config = hardware_config(spec, base_config)
    # No ground truth on the car: learned modes and "none" ignore the truth grid they are given.
    predictor = make_predictor(spec.prediction, OccupancyGrid.filled((1, 1), UNKNOWN), config, home=home)
    controls = controls if controls is not None else HardwareControls()
    with contextlib.ExitStack() as owned:
        if vehicle is None:
            vehicle = owned.enter_context(VescVehicle(hw.vesc, wheelbase_m=config.vehicle.wheelbase_m))
        if map_source is None:
            map_source = owned.enter_context(MapperBridge(hw.bridge))
        telemetry = owned.enter_context(TelemetryWriter(log_path)) if log_path is not None else None
        clock = WallClock()
        latency = LatencyRecorder(config.loop.latency, config.loop.compute_scale)
        recorder = TrialRecorder(telemetry, observer, latency, post=clock.post)
        recorder.header(spec=dataclasses.asdict(spec), world="hardware", source="vesc", goal=list(spec.goal_xy),
                        model=predictor.name, hardware=dataclasses.asdict(hw))
        platform = CarPlatform(vehicle, map_source, config, hw.safety, controls, spec.v_max)
        loop = AutonomyLoop(platform, clock, recorder, predictor=predictor, config=config,
                            planner_rng=np.random.default_rng(spec.seed), v_max=spec.v_max, goal_xy=spec.goal_xy,
                            timeout_s=spec.timeout_s, controls=controls)
        result = loop.run()
    log.info("hardware trial %s: %s (%s)", spec.name or "-",
             result.outcome.value if result.outcome is not None else "for the operator", result.message)
    return result
