"""prednav/Navigate-v0 against Gymnasium's own checker, plus its dynamics, reward and ending rules."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import stack.envs
from stack.core import ConfigError, PrednavError
from stack.core.config import VehicleConfig
from stack.envs import ACTION_MODES, STATE_FIELDS, NavigateConfig, NavigateEnv

PREDNAV_IDS = sorted(i for i in gymnasium.registry if i.startswith("prednav/"))
V = STATE_FIELDS.index("v_mps")


def test_import_registers_every_env_id() -> None:
    assert PREDNAV_IDS == sorted(stack.envs.ENV_IDS)
    assert "prednav/Navigate-v0" in PREDNAV_IDS


@pytest.mark.filterwarnings("ignore:.*(symmetric and normalized|infinity).*")  # physical units, by design
@pytest.mark.parametrize("action", ACTION_MODES)
@pytest.mark.parametrize("env_id", PREDNAV_IDS)
def test_check_env_passes(env_id: str, action: str) -> None:
    env = gymnasium.make(env_id, action=action)
    assert isinstance(env.unwrapped, NavigateEnv)
    check_env(env.unwrapped)


def _rollout(env: gymnasium.Env, seed: int, steps: int) -> tuple[list[dict[str, np.ndarray]], list[float], str]:
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(float(reward))
        if terminated or truncated:
            break
    return observations, rewards, info["world"]


@pytest.mark.parametrize("action", ACTION_MODES)
def test_same_seed_same_episode(action: str) -> None:
    a = gymnasium.make("prednav/Navigate-v0", world="l_turn", action=action)
    b = gymnasium.make("prednav/Navigate-v0", world="l_turn", action=action)
    obs_a, rew_a, world_a = _rollout(a, 7, 120)
    obs_b, rew_b, world_b = _rollout(b, 7, 120)
    assert world_a == world_b
    assert rew_a == rew_b
    assert len(obs_a) == len(obs_b)
    for x, y in zip(obs_a, obs_b, strict=True):
        for key in x:
            np.testing.assert_array_equal(x[key], y[key])
    _, _, world_c = _rollout(a, 8, 1)
    assert world_c != world_a  # the reset seed draws the generator's seed


def test_straight_drive_reaches_the_goal_with_the_bonus() -> None:
    env = gymnasium.make("prednav/Navigate-v0", world="straight:0", observation="state")
    obs, info = env.reset(seed=0)
    route_m = info["route_length_m"]
    gx_i, gy_i = STATE_FIELDS.index("goal_x_body_m"), STATE_FIELDS.index("goal_y_body_m")
    total, steps, terminated, reward = 0.0, 0, False, 0.0
    while not terminated:
        steer = 1.5 * math.atan2(obs["state"][gy_i], obs["state"][gx_i])  # point at the goal
        obs, reward, terminated, truncated, info = env.step(np.array([steer, 3.0], np.float32))
        total += float(reward)
        steps += 1
        assert not truncated
    assert info["outcome"] == "success"
    assert info["distance_to_goal_m"] <= NavigateConfig().goal_tolerance_m
    c = NavigateConfig()
    assert float(reward) > c.goal_bonus - 1.0
    # progress along the route, less the time penalty, plus the bonus (the last 0.5 m are not driven)
    expected = c.progress_reward_per_m * info["progress_m"] - c.time_penalty_per_s * steps / c.control_hz + c.goal_bonus
    assert total == pytest.approx(expected, abs=0.05)
    assert info["progress_m"] == pytest.approx(route_m - c.goal_tolerance_m, abs=0.3)


def test_steering_into_a_wall_terminates_with_the_penalty() -> None:
    env = gymnasium.make("prednav/Navigate-v0", world="straight:0", observation="state")
    env.reset(seed=0)
    vc = VehicleConfig()
    for _ in range(500):
        _, reward, terminated, truncated, info = env.step(np.array([vc.delta_max, 3.0], np.float32))
        if terminated:
            break
    assert terminated and not truncated
    assert info["outcome"] == "collision"
    assert float(reward) < -NavigateConfig().collision_penalty + 1.0


def test_timeout_truncates() -> None:
    env = gymnasium.make("prednav/Navigate-v0", world="straight:0", observation="state",
                         config=NavigateConfig(timeout_s=0.5))
    env.reset(seed=0)
    steps = 0
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(np.array([0.0, 0.0], np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert steps == 25  # 0.5 s at 50 Hz
    assert info["outcome"] == "timeout"


def test_accel_mode_applies_the_paper_input_exactly() -> None:
    """u0 = 1 m/s^2 from rest for 0.5 s: v = 0.5 m/s (the actuators apply u, not a speed target)."""
    env = gymnasium.make("prednav/Navigate-v0", world="straight:0", observation="state",
                         action="accel_steer_rate")
    env.reset(seed=0)
    for _ in range(25):
        obs, *_ = env.step(np.array([1.0, 0.0], np.float32))
    assert obs["state"][V] == pytest.approx(0.5, abs=1e-5)
    for _ in range(10):  # 0.2 s at the steering-rate bound 1.5 rad/s would pass 0.3 rad: stops at delta_max
        obs, *_ = env.step(np.array([0.0, 1.5], np.float32))
    assert obs["state"][STATE_FIELDS.index("delta_rad")] == pytest.approx(VehicleConfig().delta_max, abs=1e-6)


def test_steer_speed_mode_is_f1tenth_action_with_actuator_lag() -> None:
    env = gymnasium.make("prednav/Navigate-v0", world="straight:0", observation="state")
    env.reset(seed=0)
    obs, *_ = env.step(np.array([0.0, 2.0], np.float32))
    assert 0.0 < obs["state"][V] < 2.0  # the motor's first-order response, not a jump
    for _ in range(150):  # 3 s: the 2.5 m/s^2 bound, then the 0.15 s time constant
        obs, *_ = env.step(np.array([0.0, 2.0], np.float32))
    assert obs["state"][V] == pytest.approx(2.0, abs=0.01)


def test_goal_is_given_in_the_car_frame() -> None:
    env = NavigateEnv("straight:0", observation="state")
    obs, info = env.reset(seed=0)
    gx, gy = obs["state"][STATE_FIELDS.index("goal_x_body_m")], obs["state"][STATE_FIELDS.index("goal_y_body_m")]
    start, goal = env.scene_world.start, env.scene_world.goal
    dx, dy = goal.x - start.x, goal.y - start.y
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    assert gx == pytest.approx(c * dx + s * dy, abs=1e-4)  # x forward
    assert gy == pytest.approx(-s * dx + c * dy, abs=1e-4)  # y left
    assert math.hypot(gx, gy) == pytest.approx(info["distance_to_goal_m"], rel=1e-5)


def test_map_window_sees_free_space_around_the_car() -> None:
    env = gymnasium.make("prednav/NavigateMap-v0", world="l_turn:0")
    obs, _ = env.reset(seed=0)
    window = obs["map"]
    n = NavigateConfig().map_window_cells
    assert window.shape == (n, n) and window.dtype == np.int8
    assert set(np.unique(window)) <= {-1, 0, 100}
    ahead = window[n // 2, n // 2 + 10:n // 2 + 30]  # 0.5-1.5 m ahead (column = +x forward)
    behind = window[n // 2, n // 2 - 30:n // 2 - 10]
    assert (ahead == 0).all()  # the car looks down its corridor
    assert (behind == 0).any()  # and looked around before the start (initial scan)
    assert (window == 100).any()  # and sees walls


def test_reset_option_picks_the_world_and_maps_work() -> None:
    env = gymnasium.make("prednav/Navigate-v0", observation="state")
    _, info = env.reset(seed=0, options={"world": "building_31@1"})
    assert info["world"] == "building_31@1"
    env2 = gymnasium.make("prednav/Navigate-v0", world="building_31", observation="state",
                          config=NavigateConfig(world_seeds=2))
    _, info2 = env2.reset(seed=3)
    assert info2["world"] in ("building_31@0", "building_31@1")


@pytest.mark.parametrize("kwargs", [{"observation": ("lidar",)}, {"observation": ()}, {"action": "throttle"},
                                    {"world": "nowhere"}, {"config": NavigateConfig(control_hz=30.0)}])
def test_bad_options_raise_prednav_errors(kwargs: dict) -> None:
    with pytest.raises(PrednavError):  # ConfigError, or UnknownNameError listing the valid worlds
        NavigateEnv(**kwargs)


def test_bad_config_fields_are_named() -> None:
    with pytest.raises(ConfigError, match="timeout_s"):
        NavigateConfig(timeout_s=0)


def test_non_finite_action_is_refused() -> None:
    env = NavigateEnv("straight:0", observation="state")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 1.0], np.float32))


def test_render_draws_the_car() -> None:
    env = NavigateEnv("straight:0", observation="state", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img is not None and img.ndim == 3 and img.shape[2] == 3
    assert ((img[..., 0] == 220) & (img[..., 1] == 0) & (img[..., 2] == 0)).sum() > 10


def test_bench_has_the_gym_cases() -> None:
    from stack.runtime.tools.bench import all_cases

    cases = all_cases()
    assert {"gym_env_100_steps", "gym_env_100_steps_state"} <= set(cases)
    cases["gym_env_100_steps_state"]()()  # builds and runs 100 steps
