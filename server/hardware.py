"""The server's ``vehicle = "vesc"`` path: where the car is, what a hardware trial request means,
and how the worker runs one (docs/hardware.md; stack.runtime.hardware_trial.run_hardware_trial).

Configuration: ``Settings.hardware_config`` (PREDNAV_HARDWARE_CONFIG, ``--hardware-config``: a
racecar.toml; the shipped one when unset) and ``Settings.vesc_port`` (PREDNAV_VESC_PORT,
``--vesc-port``: overrides its ``[vesc].port``). The mapper bridge listens where the file's
``[bridge]`` says; it is opened with the VESC when a trial starts and closed when it ends, so the
mapper (RTAB-Map's ROS bridge, a replay) connects for each trial.

A hardware trial is a goal in the mapper's frame plus v_max / prediction / seed / timeout_s; it
runs in wall-clock time. It ends automatically as aborted / error / timeout / planner_failure, or
with no outcome (goal reached by odometry, or ``POST /api/trials/{id}/end``): the trial is then
``done`` with ``outcome`` null and ``awaiting_outcome`` true until an operator records success
or collision (``PUT /api/trials/{id}/outcome``). The hardware config used is stored with the
trial (``config["hardware"]``) and in its log header.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict

from stack.core import ConfigError
from stack.core.config import HardwareConfig, from_mapping

if TYPE_CHECKING:
    from server.schemas import TrialCreate
    from server.settings import Settings
    from stack.runtime.hardware_trial import HardwareTrialSpec
    from stack.runtime.loop import Controls, LiveStatus

log = logging.getLogger(__name__)

HARDWARE_WORLD = "hardware"  # the trials table's world label of a trial on the car
NOT_CONFIGURED = ("no VESC configured: set PREDNAV_VESC_PORT (the VESC's serial device) and/or "
                  "PREDNAV_HARDWARE_CONFIG (a racecar.toml; see docs/hardware.md), or start the server with "
                  "`prednav serve --vesc-port DEV [--hardware-config FILE]`; until then it drives the "
                  "simulator only (vehicle 'sim')")
SIM_ONLY_FIELDS = ("mission", "world", "start", "latency")


class _SpecOverrides(TypedDict, total=False):
    """The HardwareTrialSpec fields a request may leave to the spec's defaults."""

    v_max: float
    prediction: str
    seed: int
    timeout_s: float


def server_hardware(settings: Settings) -> HardwareConfig:
    """The HardwareConfig the settings point at; ConfigError (a 422) when none is configured or it is bad."""
    if not settings.vesc_configured:
        raise ConfigError(NOT_CONFIGURED)
    from stack.runtime.hardware_trial import load_hardware_config  # the server reaches the car through runtime

    hw = load_hardware_config(settings.hardware_config)
    if settings.vesc_port is not None:
        hw = dataclasses.replace(hw, vesc=dataclasses.replace(hw.vesc, port=settings.vesc_port))
    return hw


def hardware_info(settings: Settings) -> dict[str, Any]:
    """What GET /api/hardware shows: configured or not, the VESC port and the bridge address."""
    if not settings.vesc_configured:
        return {"configured": False, "detail": NOT_CONFIGURED}
    try:
        hw = server_hardware(settings)
    except ConfigError as exc:
        return {"configured": False, "detail": f"hardware config unusable: {exc}"}
    return {"configured": True, "detail": "vehicle 'vesc' trials run on the car",
            "config_file": str(settings.hardware_config) if settings.hardware_config else None,
            "vesc_port": hw.vesc.port, "vesc_port_present": _port_present(hw.vesc.port),
            "bridge": f"{hw.bridge.host}:{hw.bridge.port}", "frame_id": hw.bridge.frame_id}


def _port_present(port: str) -> bool:
    return "://" in port or Path(port).exists()  # pyserial URLs (socket://...) are not files


def build_hardware_trial(body: TrialCreate, settings: Settings) -> tuple[HardwareTrialSpec, dict[str, Any]]:
    """The spec a vesc request asks for and the trial's stored config; ConfigError says why not."""
    from server.registry import prediction_modes
    from server.specs import check_prediction, check_v_max
    from stack.runtime.hardware_trial import HardwareTrialSpec

    hw = server_hardware(settings)
    given = [name for name in SIM_ONLY_FIELDS if getattr(body, name) is not None]
    if given:
        raise ConfigError(f"vehicle 'vesc' drives in the real world: {', '.join(map(repr, given))} "
                          "are for the simulator; give 'goal' [x, y] in the mapper's frame")
    if body.goal is None:
        raise ConfigError(f"vehicle 'vesc' needs 'goal' [x, y] [m] in the mapper's frame ({hw.bridge.frame_id!r})")
    if not body.realtime:
        raise ConfigError("vehicle 'vesc' runs in real time; realtime=false is for the simulator")
    if not _port_present(hw.vesc.port):
        raise ConfigError(f"the VESC port {hw.vesc.port} does not exist: is the car connected? "
                          "(PREDNAV_VESC_PORT / [vesc].port)")
    fields: _SpecOverrides = {}
    if body.v_max is not None:
        fields["v_max"] = body.v_max
    if body.prediction is not None:
        fields["prediction"] = body.prediction
    if body.seed is not None:
        fields["seed"] = body.seed
    if body.timeout_s is not None:
        fields["timeout_s"] = body.timeout_s
    spec = HardwareTrialSpec(goal_xy=(float(body.goal[0]), float(body.goal[1])), name=body.name, **fields)
    check_v_max(spec.v_max, settings.v_max_ceiling)
    check_prediction(spec.prediction, prediction_modes(settings.home))
    return spec, {**dataclasses.asdict(spec), "hardware": dataclasses.asdict(hw)}


def hardware_from_dict(config: dict[str, Any]) -> tuple[HardwareTrialSpec, HardwareConfig]:
    """Inverse of the stored config of ``build_hardware_trial`` (lists from JSON become tuples)."""
    from stack.runtime.hardware_trial import HardwareTrialSpec

    rest = {k: v for k, v in config.items() if k != "hardware"}
    rest["goal_xy"] = tuple(float(v) for v in rest["goal_xy"])
    return HardwareTrialSpec(**rest), from_mapping(HardwareConfig, config["hardware"])


def run_vesc_job(config: dict[str, Any], log_path: str | None, controls: Controls,
                 observer: Callable[[LiveStatus], None], *, home: Path) -> dict[str, Any]:
    """Run one hardware trial in the worker (wall clock); its summary (``outcome`` None: the operator's call).

    ``home`` is the server's data dir, whose models a learned prediction mode names."""
    from stack.runtime.hardware_trial import run_hardware_trial

    spec, hw = hardware_from_dict(config)
    log.info("hardware trial: VESC %s, mapper bridge %s:%d, goal %s", hw.vesc.port, hw.bridge.host,
             hw.bridge.port, spec.goal_xy)
    result = run_hardware_trial(spec, hardware=hw, log_path=Path(log_path) if log_path else None,
                                controls=controls, observer=observer, home=home)
    summary = result.summary()
    if summary["outcome"] is None:
        summary["message"] = f"{result.message}; awaiting the operator's outcome"
    return summary
