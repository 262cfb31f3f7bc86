"""``NavigateConfig``: the parameters of ``prednav/Navigate-v0`` (rates, limits, reward weights).

Kept apart from the environment so that it imports without gymnasium (a mission or a script can
build one to hand to ``gymnasium.make(..., config=...)``). Defaults follow the stack: 50 Hz
control (the tracker's rate, LoopConfig.physics_hz = 200 Hz physics under it, so an action is
held for 4 physics steps), the loop's 0.5 m goal tolerance, the camera's 15 Hz frame rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from stack.core import ConfigError

ObservationKey = Literal["state", "depth", "map"]
ActionMode = Literal["steer_speed", "accel_steer_rate"]
OBSERVATION_KEYS: tuple[ObservationKey, ...] = ("state", "depth", "map")
ACTION_MODES: tuple[ActionMode, ...] = ("steer_speed", "accel_steer_rate")


@dataclass(frozen=True, slots=True)
class NavigateConfig:
    """Episode, action and reward parameters of the navigation environment.

    The reward of one step (``NavigateEnv`` docstring) is
    ``progress_reward_per_m * ds - time_penalty_per_s * dt`` plus ``goal_bonus`` on reaching the
    goal, minus ``collision_penalty`` on a collision.
    """

    control_hz: float = 50.0  # env steps per simulated second (the tracker's 50 Hz)
    timeout_s: float = 60.0  # simulated time limit of an episode -> truncated [s]
    v_max_mps: float = 4.0  # top of the speed action (steer_speed mode) [m/s]
    goal_tolerance_m: float = 0.5  # rear axle within this of the goal -> terminated, success [m]
    map_window_cells: int = 120  # the "map" observation: an egocentric N x N window (120 = 6 m)
    world_seeds: int = 0  # generator/map families: seeds drawn from [0, N) (cached); 0 = any seed
    progress_reward_per_m: float = 1.0  # per metre of progress along the reference route
    time_penalty_per_s: float = 0.1  # per simulated second
    goal_bonus: float = 10.0
    collision_penalty: float = 10.0
    max_progress_step_m: float = 1.0  # |ds| per step is clipped to this (a projection jump) [m]

    def __post_init__(self) -> None:
        for name in ("control_hz", "timeout_s", "v_max_mps", "goal_tolerance_m", "max_progress_step_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"NavigateConfig.{name} must be a positive number, got {v!r}")
        for name in ("progress_reward_per_m", "time_penalty_per_s", "goal_bonus", "collision_penalty"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"NavigateConfig.{name} must be >= 0, got {v!r}")
        if isinstance(self.map_window_cells, bool) or not isinstance(self.map_window_cells, int) \
                or self.map_window_cells < 8:
            raise ConfigError(f"NavigateConfig.map_window_cells must be an integer >= 8, got "
                              f"{self.map_window_cells!r}")
        if isinstance(self.world_seeds, bool) or not isinstance(self.world_seeds, int) or self.world_seeds < 0:
            raise ConfigError(f"NavigateConfig.world_seeds must be an integer >= 0, got {self.world_seeds!r}")


def check_observation(keys: tuple[str, ...] | list[str] | str) -> tuple[ObservationKey, ...]:
    """The observation keys, validated: a non-empty subset of OBSERVATION_KEYS, in that order."""
    chosen = (keys,) if isinstance(keys, str) else tuple(keys)
    unknown = [k for k in chosen if k not in OBSERVATION_KEYS]
    if unknown or not chosen or len(set(chosen)) != len(chosen):
        raise ConfigError(f"observation must be distinct keys out of {', '.join(OBSERVATION_KEYS)}; "
                          f"got {chosen!r}")
    return tuple(k for k in OBSERVATION_KEYS if k in chosen)


def check_action(mode: str) -> ActionMode:
    """The action mode, validated."""
    for m in ACTION_MODES:
        if mode == m:
            return m
    raise ConfigError(f"action must be one of {', '.join(ACTION_MODES)}; got {mode!r}")
