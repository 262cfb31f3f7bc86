"""MapperConfig.integrate: every 15 Hz camera frame into the map, or only the frame of each ~3 Hz
map update as RTAB-Map's grid does (runtime/simulated.py); the map is published at rate_hz either way."""

from __future__ import annotations

from dataclasses import replace

import pytest

from stack.core import ConfigError
from stack.core.config import MapperConfig, StackConfig
from stack.runtime.latency import LatencyRecorder
from stack.runtime.loop import Controls
from stack.runtime.simulated import SimPlatform
from stack.world.spec import load_world


def _one_second(integrate: str, rate_hz: float = 3.0) -> tuple[int, int]:
    """Frames integrated and maps published over 1 s of loop events (the map at RTAB-Map's ~3 Hz
    unless told)."""
    cfg = StackConfig()
    cfg = replace(cfg, mapper=replace(cfg.mapper, integrate=integrate, rate_hz=rate_hz))
    platform = SimPlatform(load_world("straight:1"), cfg, 0, LatencyRecorder("budget"), Controls())
    integrated = 0
    integrate_frame = platform.mapper.integrate

    def counting(frame):  # type: ignore[no-untyped-def]
        nonlocal integrated
        integrated += 1
        integrate_frame(frame)

    platform.mapper.integrate = counting  # type: ignore[method-assign]
    published, t = 0, 0.0
    while t < 1.0 - 1e-9:
        published += platform.sense(t) is not None
        t = platform.next_event_s()
    return integrated, published


def test_every_frame_integrates_the_camera_rate_and_map_rate_only_the_map_updates() -> None:
    frames, maps = _one_second("every_frame")
    assert (frames, maps) == (15, 3)
    frames, maps = _one_second("map_rate")
    assert (frames, maps) == (3, 3)


def test_the_default_publishes_the_map_with_every_camera_frame() -> None:
    cfg = StackConfig()
    assert cfg.mapper.rate_hz == cfg.camera.rate_hz
    assert _one_second("every_frame", cfg.mapper.rate_hz) == (15, 15)


def test_an_unknown_integration_mode_is_refused() -> None:
    with pytest.raises(ConfigError, match="MapperConfig.integrate"):
        MapperConfig(integrate="sometimes")
