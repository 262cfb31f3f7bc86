"""The entry point of a trial on the real car: run_hardware_trial (the server's ``vehicle = vesc`` path).

It opens what the caller did not pass: the VESC (VescVehicle on HardwareConfig.vesc.port) and
the mapper bridge (MapperBridge on HardwareConfig.bridge), builds the predictor and runs a
HardwareLoop with the same Controls / observer seams as ``run_trial``. Opening the VESC or the
bridge fails before anything moves (VehicleLinkError); a bad spec raises ConfigError.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
from collections.abc import Callable
from pathlib import Path

from stack.core import UNKNOWN, OccupancyGrid
from stack.core.config import HardwareConfig, StackConfig
from stack.core.interfaces import MapSource
from stack.runtime.bridge.mapper_bridge import MapperBridge
from stack.runtime.hardware import HardwareControls, HardwareLoop, HardwareTrialResult, HardwareTrialSpec
from stack.runtime.loop import Controls, LiveStatus
from stack.runtime.predictors import make_predictor
from stack.runtime.telemetry import TelemetryWriter
from stack.vehicle.interface import Vehicle
from stack.vehicle.vesc import VescVehicle, load_hardware_config

log = logging.getLogger(__name__)

__all__ = ["HardwareControls", "HardwareTrialResult", "HardwareTrialSpec", "run_hardware_trial"]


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
                       vehicle: Vehicle | None = None, map_source: MapSource | None = None) -> HardwareTrialResult:
    """Run one trial on the car until it ends; the car is braked when this returns.

    ``hardware`` None reads the shipped racecar.toml. ``vehicle`` / ``map_source`` None open the
    VESC and start the bridge from ``hardware`` (and close them at the end); tests pass an
    emulator-backed VescVehicle and their own bridge. ``controls`` may be a HardwareControls
    (``end`` finishes the trial for the operator to judge).
    """
    hw = hardware if hardware is not None else load_hardware_config()
    config = hardware_config(spec, base_config)
    # No ground truth on the car: learned modes and "none" ignore the truth grid they are given.
    predictor = make_predictor(spec.prediction, OccupancyGrid.filled((1, 1), UNKNOWN), config)
    with contextlib.ExitStack() as owned:
        if vehicle is None:
            vehicle = owned.enter_context(VescVehicle(hw.vesc, wheelbase_m=config.vehicle.wheelbase_m))
        if map_source is None:
            map_source = owned.enter_context(MapperBridge(hw.bridge))
        telemetry = owned.enter_context(TelemetryWriter(log_path)) if log_path is not None else None
        if telemetry is not None:
            telemetry.write("header", 0.0, spec=dataclasses.asdict(spec), world="hardware", source="vesc",
                            goal=list(spec.goal_xy), model=predictor.name, hardware=dataclasses.asdict(hw))
            telemetry.flush()
        loop = HardwareLoop(spec, vehicle=vehicle, map_source=map_source, predictor=predictor, config=config,
                            safety=hw.safety, telemetry=telemetry, controls=controls, observer=observer)
        result = loop.run()
    log.info("hardware trial %s: %s (%s)", spec.name or "-",
             result.outcome.value if result.outcome is not None else "for the operator", result.message)
    return result
