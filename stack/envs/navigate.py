"""``NavigateEnv``: the prednav car as a Gymnasium environment (``prednav/Navigate-v0``).

The simulator the autonomy loop drives (stack/sim: single-track physics at 200 Hz, actuators,
footprint collision, the D435-like depth camera) in the worlds the trials use (stack/world:
the generator families and the shipped ROS maps), with the stack's occupancy mapper
(stack/perception) behind the optional map observation. An action is held for
``physics_hz / control_hz`` physics steps (4 at 50 Hz over 200 Hz), as the tracker's command is.

Action (``action=``):

- ``"steer_speed"`` (default): f1tenth_gym's ``[steer, speed]`` = ``stack.core.DriveCommand``,
  steering angle [rad] in VehicleConfig's [delta_min, delta_max] and speed [m/s] in
  [-v_reverse_max, NavigateConfig.v_max_mps]; the servo and motor controller (stack/sim/actuators)
  track it, so the car takes real time and distance to get there.
- ``"accel_steer_rate"``: the paper's input u = ``[accel, steer_rate]`` [m/s^2, rad/s] within
  VehicleConfig's bounds, applied to the physics at every physics step (friction limits on top).

Out-of-range actions are clipped to the space; a non-finite one raises ValueError.

Observation (``observation=``, a Dict with these keys in this order):

- ``"state"`` (float32, (8,)): ``STATE_FIELDS`` = x, y [m], yaw [rad] of the rear axle in the
  world frame, forward speed v [m/s], steering angle delta [rad], yaw rate [rad/s], and the goal
  in the car's frame (x forward, y left) [m]. True values: odometry has no drift by default.
- ``"depth"`` (float32, (H, W) = (90, 160)): the depth camera's z-depth [m], 0 = no return; a new
  frame at the camera's 15 Hz, held between frames (the D435 streams at its own rate).
- ``"map"`` (int8, (N, N), N = map_window_cells): the observed occupancy map (ROS codes -1 unknown,
  0 free, 100 occupied) from the gradient filter and mapper, published at the mapper's 3 Hz, cut
  as a window centred on the car and rotated with it: column = +x forward, row = +y left, the car
  in cell (N // 2, N // 2). The paper's input window at N = 120 (6 m).

Default ``("state", "depth")``: what the car senses, at the rate the real sensor gives it; the
depth frame is the costly part (about 0.8 ms a render, 1 in 3.3 steps). ``"map"`` adds the mapper
(several ms per frame): use it for the paper's setting, not for throughput.

Reward per step (weights in NavigateConfig)::

    r = progress_reward_per_m * ds - time_penalty_per_s * dt
        + goal_bonus (reached the goal) - collision_penalty (collided)

with ds the change of the car's arc length along the world's reference route
(``RouteProgress``; |ds| clipped to max_progress_step_m) and dt = 1 / control_hz.
``terminated`` when the rear axle is within goal_tolerance_m of the goal or the footprint has
touched a wall (collision wins when both happen in one step); ``truncated`` when the simulated
time reaches timeout_s. ``info``: world, time_s, progress_m, route_length_m,
distance_to_goal_m and outcome (``Outcome`` values success | collision | timeout, None while
running).

World (``world=``): a generator family (``"l_turn"``: each reset draws a seed from the reset's
RNG), a shipped map name or a map YAML path (each reset draws the start/goal seed), or a fixed
world spec (``"office:7"``, ``"building_31@2"``); ``reset(options={"world": SPEC})`` overrides it
for one episode. With NavigateConfig.world_seeds = N the drawn seeds lie in [0, N) and the built
worlds are cached (a shipped map's start/goal search takes ~0.3 s). The same reset seed and
actions give the same observations and rewards.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from stack.core import ConfigError, DriveCommand, OccupancyGrid, Pose2D
from stack.core.config import StackConfig
from stack.core.window import extract_window
from stack.envs.config import ActionMode, NavigateConfig, ObservationKey, check_action, check_observation
from stack.envs.progress import RouteProgress
from stack.perception.depth_filter import filter_depth
from stack.perception.mapper import OccupancyMapper
from stack.runtime.outcome import Outcome
from stack.sim.depth_camera import DepthCamera
from stack.sim.sim_vehicle import SimVehicle
from stack.vehicle.single_track import DELTA, SLIP, YAW, YAW_RATE, V, X, Y
from stack.world.generators import GENERATORS
from stack.world.shipped import shipped_maps
from stack.world.spec import MAX_SEED, WorldSpec, load_world, parse_spec
from stack.world.world import World

STATE_FIELDS = ("x_m", "y_m", "yaw_rad", "v_mps", "delta_rad", "yaw_rate_radps", "goal_x_body_m", "goal_y_body_m")
_CACHE_WORLDS = 32
_EPS_S = 1e-9

Obs = dict[str, NDArray[Any]]


@dataclass(slots=True)
class _Scene:
    """A built world and the simulator parts bound to it (reused across episodes in that world)."""

    world: World
    vehicle: SimVehicle
    camera: DepthCamera
    progress: RouteProgress


class NavigateEnv(gym.Env[Obs, NDArray[np.float32]]):
    """Drive from a world's start to its goal (see the module docstring for spaces and reward)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, world: str = "l_turn", *, observation: tuple[str, ...] | list[str] | str = ("state", "depth"),
                 action: str = "steer_speed", config: NavigateConfig | None = None,
                 stack: StackConfig | None = None, render_mode: str | None = None) -> None:
        self.config = config if config is not None else NavigateConfig()
        self.stack = stack if stack is not None else StackConfig()
        self.keys: tuple[ObservationKey, ...] = check_observation(observation)
        self.action_mode: ActionMode = check_action(action)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.world_name = world
        self._pick = _world_picker(world)
        c, vc, cam = self.config, self.stack.vehicle, self.stack.camera
        self._substeps = round(self.stack.loop.physics_hz / c.control_hz)
        if self._substeps < 1 or not math.isclose(self._substeps * c.control_hz, self.stack.loop.physics_hz):
            raise ConfigError(f"NavigateConfig.control_hz ({c.control_hz}) must divide loop.physics_hz "
                              f"({self.stack.loop.physics_hz})")
        self._dt_s = 1.0 / c.control_hz
        if self.action_mode == "steer_speed":
            low, high = [vc.delta_min, -vc.v_reverse_max], [vc.delta_max, min(c.v_max_mps, vc.v_ceiling)]
        else:
            low, high = [vc.accel_min, vc.steer_rate_min], [vc.accel_max, vc.steer_rate_max]
        self.action_space = spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)
        self._bounds = (tuple(float(v) for v in self.action_space.low), tuple(float(v) for v in self.action_space.high))
        obs: dict[str, spaces.Space[Any]] = {}
        if "state" in self.keys:
            obs["state"] = spaces.Box(-np.inf, np.inf, (len(STATE_FIELDS),), np.float32)
        if "depth" in self.keys:
            obs["depth"] = spaces.Box(0.0, cam.range_m, (cam.height_px, cam.width_px), np.float32)
        if "map" in self.keys:
            n = c.map_window_cells
            obs["map"] = spaces.Box(-1, 100, (n, n), np.int8)
        self.observation_space = spaces.Dict(obs)  # type: ignore[assignment]  # Dict's generic is its value type
        self._scenes: OrderedDict[str, _Scene] = OrderedDict()
        self._scene: _Scene | None = None
        self._rng = np.random.default_rng(0)
        self._depth = np.zeros((cam.height_px, cam.width_px), np.float32)
        self._mapper: OccupancyMapper | None = None
        self._observed: OccupancyGrid | None = None
        self._t_cam = self._t_map = 0.0
        self._s = 0.0

    # ------------------------------------------------------------------ Gymnasium API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        super().reset(seed=seed)
        spec = (options or {}).get("world")
        if spec is not None:
            world_spec = parse_spec(str(spec))
        else:
            bound = self.config.world_seeds or MAX_SEED + 1
            world_spec = self._pick(int(self.np_random.integers(0, bound)))
        scene = self._scene = self._build(world_spec)
        self._rng = np.random.default_rng(int(self.np_random.integers(0, 2**63)))
        scene.vehicle.reset(scene.world.start)
        self._s = scene.progress.reset(scene.world.start.x, scene.world.start.y)
        self._t_cam = self._t_map = 0.0
        self._mapper = self._observed = None
        if "map" in self.keys:
            self._mapper = self._new_mapper(scene)
        self._sense(0.0)
        return self._obs(), self._info(None)

    def step(self, action: NDArray[np.float32]) -> tuple[Obs, SupportsFloat, bool, bool, dict[str, Any]]:
        scene = self._require_scene()
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.isfinite(a).all():
            raise ValueError(f"NavigateEnv.step: action must be 2 finite numbers, got {action!r}")
        (lo0, lo1), (hi0, hi1) = self._bounds  # clipped with floats: np.clip costs ~10 us a call
        a0, a1 = min(max(float(a[0]), lo0), hi0), min(max(float(a[1]), lo1), hi1)
        car = scene.vehicle
        if self.action_mode == "steer_speed":
            car.send(DriveCommand(a1, a0))
            car.step(self._dt_s)
        else:
            self._apply_input(car, a0, a1)
        t = car.time_s
        self._sense(t)
        s = car.physics.state
        lr = car.params.lr_m
        x, y = s[X] - lr * math.cos(s[YAW]), s[Y] - lr * math.sin(s[YAW])
        c = self.config
        progress = scene.progress.update(x, y)
        ds = min(max(progress - self._s, -c.max_progress_step_m), c.max_progress_step_m)
        self._s = progress
        reward = c.progress_reward_per_m * ds - c.time_penalty_per_s * self._dt_s
        outcome: Outcome | None = None
        goal = scene.world.goal
        if car.collided:
            outcome, reward = Outcome.COLLISION, reward - c.collision_penalty
        elif math.hypot(x - goal.x, y - goal.y) <= c.goal_tolerance_m:
            outcome, reward = Outcome.SUCCESS, reward + c.goal_bonus
        truncated = outcome is None and t >= c.timeout_s - _EPS_S
        if truncated:
            outcome = Outcome.TIMEOUT
        terminated = outcome in (Outcome.COLLISION, Outcome.SUCCESS)
        return self._obs(), float(reward), terminated, truncated, self._info(outcome)

    def render(self) -> NDArray[np.uint8] | None:
        """An RGB top view (rgb_array mode): the world, its route, start and goal, the car in red."""
        if self.render_mode != "rgb_array":
            return None
        import cv2

        from stack.world.render import render as render_world

        scene = self._require_scene()
        scale = 2
        img = render_world(scene.world, scale)
        grid = scene.world.grid
        corners = scene.vehicle.collision.footprint.corners(scene.vehicle.pose())
        g = grid.world_to_grid(corners)
        px = np.stack([g[:, 0] * scale, (grid.height - g[:, 1]) * scale], axis=1)
        cv2.fillPoly(img, [np.round(px).astype(np.int32)], (220, 0, 0))
        return img

    # ------------------------------------------------------------------ internals

    @property
    def scene_world(self) -> World:
        """The world of the current episode (after ``reset``)."""
        return self._require_scene().world

    def _require_scene(self) -> _Scene:
        if self._scene is None:
            raise RuntimeError("NavigateEnv: call reset() before step() or render()")
        return self._scene

    def _build(self, spec: WorldSpec) -> _Scene:
        key = str(spec)
        scene = self._scenes.get(key)
        if scene is not None:
            self._scenes.move_to_end(key)
            return scene
        world = load_world(spec, self.stack.world)
        st = self.stack
        vehicle = SimVehicle(world.grid, vehicle=st.vehicle, single_track=st.single_track,
                             physics_hz=st.loop.physics_hz, pose=world.start)
        scene = _Scene(world, vehicle, DepthCamera(world.grid, st.camera), RouteProgress(world.route))
        self._scenes[key] = scene
        if len(self._scenes) > _CACHE_WORLDS:
            self._scenes.popitem(last=False)
        return scene

    def _new_mapper(self, scene: _Scene) -> OccupancyMapper:
        """A mapper over the world's extent, seeded with a look around the start (as SimPlatform)."""
        g, mc = scene.world.grid, self.stack.mapper
        corners = g.cell_to_world(np.array([0, g.height - 1]), np.array([0, g.width - 1]))
        x0, y0 = corners.min(axis=0) - mc.margin_m
        x1, y1 = corners.max(axis=0) + mc.margin_m
        mapper = OccupancyMapper(mc, bounds_xy=(float(x0), float(y0), float(x1), float(y1)))
        p = scene.vehicle.pose()
        n = self.stack.loop.initial_scan_frames
        for k in range(n):
            pose = Pose2D(p.x, p.y, p.yaw + 2.0 * math.pi * k / n)
            mapper.integrate(filter_depth(scene.camera.render(pose, 0.0, self._rng), self.stack.depth_filter))
        return mapper

    def _apply_input(self, car: SimVehicle, accel: float, steer_rate: float) -> None:
        """Hold u = (accel, steer_rate) over the control interval, one physics step at a time.

        The actuators turn a DriveCommand into (steer_vel, accel) = ((delta_cmd - delta) / h,
        (v_cmd - v_x) / tau); commanding delta + steer_rate h and v_x + accel tau at every step
        makes them apply u exactly (inside VehicleConfig's bounds, which the action space is).
        """
        h, tau = car.physics.dt_s, car.single_track.speed_tau_s
        s = car.physics.state
        for _ in range(self._substeps):
            v_x = s[V] * math.cos(s[SLIP])
            car.send(DriveCommand(v_x + accel * tau, s[DELTA] + steer_rate * h))
            car.step(h)

    def _sense(self, t: float) -> None:
        """Render a depth frame when one is due (and map it); publish the map when due."""
        if "depth" not in self.keys and "map" not in self.keys:
            return
        scene = self._require_scene()
        if t >= self._t_cam - _EPS_S:
            frame = scene.camera.render(scene.vehicle.pose(), t, self._rng)
            self._depth = frame.depth_m
            if self._mapper is not None:
                self._mapper.integrate(filter_depth(frame, self.stack.depth_filter))
            self._t_cam += 1.0 / self.stack.camera.rate_hz
        if self._mapper is not None and t >= self._t_map - _EPS_S:
            self._observed = self._mapper.publish(t)
            self._t_map += 1.0 / self.stack.mapper.rate_hz

    def _obs(self) -> Obs:
        scene = self._require_scene()
        out: Obs = {}
        if "state" in self.keys:
            s = scene.vehicle.physics.state
            lr = scene.vehicle.params.lr_m
            yaw = s[YAW]
            c, sn = math.cos(yaw), math.sin(yaw)
            x, y = s[X] - lr * c, s[Y] - lr * sn
            gx, gy = scene.world.goal.x - x, scene.world.goal.y - y
            out["state"] = np.array([x, y, yaw, s[V] * math.cos(s[SLIP]), s[DELTA], s[YAW_RATE],
                                     c * gx + sn * gy, -sn * gx + c * gy], dtype=np.float32)
        if "depth" in self.keys:
            out["depth"] = self._depth.copy()
        if "map" in self.keys:
            n = self.config.map_window_cells
            if self._observed is None:
                out["map"] = np.full((n, n), -1, np.int8)
            else:
                window = extract_window(self._observed, scene.vehicle.pose(), n, robot_aligned=True)
                out["map"] = np.ascontiguousarray(window.data, dtype=np.int8)
        return out

    def _info(self, outcome: Outcome | None) -> dict[str, Any]:
        scene = self._require_scene()
        p, goal = scene.vehicle.pose(), scene.world.goal
        return {"world": scene.world.name, "time_s": scene.vehicle.time_s, "progress_m": self._s,
                "route_length_m": scene.progress.length_m,
                "distance_to_goal_m": math.hypot(p.x - goal.x, p.y - goal.y),
                "outcome": None if outcome is None else outcome.value}


def _world_picker(world: str) -> Callable[[int], WorldSpec]:
    """seed -> WorldSpec for the ``world`` argument (a family draws a new world per seed)."""
    if not isinstance(world, str):
        raise ConfigError(f"world must be a string (a family, map or world spec), got {world!r}")
    text = world.strip()
    if text in GENERATORS:
        return lambda seed: WorldSpec("generator", text, seed)
    if text in shipped_maps() or (text.lower().endswith((".yaml", ".yml")) and "@" not in text):
        WorldSpec("map", text, 0)  # validates the name or path now
        return lambda seed: WorldSpec("map", text, seed)
    fixed = parse_spec(text)
    return lambda seed: fixed
