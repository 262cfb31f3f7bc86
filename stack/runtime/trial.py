"""One simulated trial: build the world and the stack from a TrialSpec, run the loop, log it.

The loop is the one autonomy loop (stack/runtime/loop.py) on the simulator's platform and clock
(stack/runtime/simulated.py); stack/runtime/hardware_trial.py runs the same loop on the car.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from stack.core import Pose2D
from stack.core.config import StackConfig, with_overrides
from stack.runtime.loop import Controls, LiveStatus
from stack.runtime.missions import TrialSpec
from stack.runtime.outcome import TrialResult
from stack.runtime.predictors import make_predictor
from stack.runtime.simulated import simulated_loop
from stack.runtime.telemetry import TelemetryWriter
from stack.world.map_io import load_map
from stack.world.spec import load_world
from stack.world.world import World, check_pose

log = logging.getLogger(__name__)


def build_world(spec: TrialSpec, config: StackConfig) -> World:
    """The trial's world; explicit start/goal are checked against the map (InvalidPoseError)."""
    w = spec.world
    ws = w.world_spec
    if w.start is None or w.goal is None or ws.map_path is None:
        return load_world(ws)
    # Explicit start and goal: only the map is needed. (Drawing a seeded start/goal first, as
    # load_world does, fails on maps too small for its 15 m routes — and would be thrown away.)
    grid = load_map(ws.map_path)
    start = Pose2D(*w.start)
    goal = Pose2D(w.goal[0], w.goal[1], 0.0)
    radius = 0.5 * config.vehicle.width_m
    check_pose(grid, start, radius, "start")
    check_pose(grid, goal, radius, "goal")
    route = np.array([[start.x, start.y], [goal.x, goal.y]])
    return World(ws.label, grid, start, goal, route, f"{ws.map_path}@{ws.seed}")


def trial_config(spec: TrialSpec, base: StackConfig | None = None) -> StackConfig:
    """The stack config a trial runs with: ``base`` with the trial's config overrides, v_max,
    latency and timeout."""
    cfg = with_overrides(base or StackConfig(), spec.config, "config")
    return dataclasses.replace(
        cfg,
        smoothing=dataclasses.replace(cfg.smoothing, v_max=max(spec.v_max, cfg.smoothing.v_min + 1e-3)),
        loop=dataclasses.replace(cfg.loop, latency=spec.latency, timeout_s=spec.timeout_s),
    )


def run_trial(spec: TrialSpec, *, base_config: StackConfig | None = None, log_path: Path | None = None,
              controls: Controls | None = None,
              observer: Callable[[LiveStatus], None] | None = None, pace: float = 0.0,
              home: Path | None = None) -> TrialResult:
    """Run one trial to its end. Bad input (world, poses, mode) raises before anything runs.

    ``home`` is the data dir whose models a learned ``spec.prediction`` names (None: shipped only).
    """
    config = trial_config(spec, base_config)
    world = build_world(spec, config)
    predictor = make_predictor(spec.prediction, world.grid, config, home=home)
    telemetry = TelemetryWriter(log_path) if log_path is not None else None
    try:
        loop = simulated_loop(world, v_max=spec.v_max, predictor=predictor, config=config, seed=spec.seed,
                              timeout_s=spec.timeout_s, telemetry=telemetry, controls=controls,
                              observer=observer, pace=pace)
        loop.recorder.header(spec=_jsonable_spec(spec), world=world.name, source=world.source,
                             start=[world.start.x, world.start.y, world.start.yaw],
                             goal=[world.goal.x, world.goal.y], truth=world.grid, route=world.route,
                             model=predictor.name)
        result = loop.run()
    finally:
        if telemetry is not None:
            telemetry.close()
    log.info("trial %s on %s: %s", spec.name or "-", world.name, result.outcome.value)
    return result


def _jsonable_spec(spec: TrialSpec) -> dict[str, object]:
    return dataclasses.asdict(spec)
