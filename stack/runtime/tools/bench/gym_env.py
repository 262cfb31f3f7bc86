"""Bench cases for the Gymnasium environment (``stack.envs``; only when gymnasium is installed).

``gym_env_100_steps`` is 100 ``prednav/Navigate-v0`` steps (2 simulated seconds) with the default
observation (state and the 15 Hz depth frame, rendered on about one step in 3.3: a single step's
percentiles would mix the two kinds); ``gym_env_100_steps_state`` the same with the state alone
(physics and reward only). Both drive straight at 1 m/s down a straight corridor (``straight:0``),
resetting when an episode ends (amortised over ~1,000 steps an episode).
Env steps per second on one core = 100,000 / p50_ms.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable

import numpy as np

STEPS_PER_CALL = 100


def _stepper(observation: tuple[str, ...]) -> Callable[[], object]:
    import gymnasium

    import stack.envs  # noqa: F401  (registers prednav/Navigate-v0)

    env = gymnasium.make("prednav/Navigate-v0", world="straight:0", observation=observation)
    env.reset(seed=0)
    action = np.array([0.0, 1.0], dtype=np.float32)

    def steps() -> object:
        for _ in range(STEPS_PER_CALL):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return None

    return steps


def _gym_env_step() -> Callable[[], object]:
    return _stepper(("state", "depth"))


def _gym_env_step_state() -> Callable[[], object]:
    return _stepper(("state",))


CASES: dict[str, Callable[[], Callable[[], object]]] = (
    {"gym_env_100_steps": _gym_env_step, "gym_env_100_steps_state": _gym_env_step_state}
    if importlib.util.find_spec("gymnasium") is not None else {}
)
