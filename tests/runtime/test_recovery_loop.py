"""The loop backs out of a dead stop: a car parked 0.11 m short of a wall with its goal behind it.

Forward-only (recovery disabled) no trajectory exists and the trial ends as planner_failure;
with the recovery the car backs up, replans and reaches the goal without touching anything.
The map is known (prediction ``known-map``) so that only the manoeuvre is under test.
"""

import dataclasses

import numpy as np
import pytest

from stack.core import FREE, OCCUPIED, OccupancyGrid, Pose2D
from stack.core.config import RecoveryConfig, StackConfig
from stack.runtime.outcome import Outcome
from stack.runtime.predictors import make_predictor
from stack.runtime.simulated import simulated_loop
from stack.world.world import World


def _parked_facing_a_wall() -> World:
    data = np.full((160, 160), FREE, np.int8)  # an 8 x 8 m hall from (-4, -4)
    data[:4, :] = data[-4:, :] = OCCUPIED
    data[:, :4] = data[:, -4:] = OCCUPIED
    data[20:140, 100:104] = OCCUPIED  # a wall x in [1.0, 1.2], y in [-3, 3]
    grid = OccupancyGrid(data, 0.05, Pose2D(-4.0, -4.0, 0.0))
    goal = Pose2D(0.0, 3.0, 0.0)
    return World("parked", grid, Pose2D(0.0, 0.0, 0.0), goal, np.array([[0.0, 0.0], [0.0, 3.0]]), "test")


@pytest.mark.parametrize("enabled", [False, True])
def test_recovery_turns_a_dead_stop_into_success(enabled: bool) -> None:
    world = _parked_facing_a_wall()
    cfg = StackConfig(recovery=RecoveryConfig(enabled=enabled))
    cfg = dataclasses.replace(cfg, loop=dataclasses.replace(cfg.loop, latency="budget"))
    loop = simulated_loop(world, v_max=2.0, predictor=make_predictor("known-map", world.grid, cfg),
                          config=cfg, seed=0, timeout_s=30.0)
    result = loop.run()
    if enabled:
        assert result.outcome is Outcome.SUCCESS, result.message
        assert result.metrics.recoveries >= 1
        assert result.metrics.min_clearance_m > 0.0
    else:
        assert result.outcome is Outcome.PLANNER_FAILURE, result.message
        assert result.metrics.recoveries == 0
