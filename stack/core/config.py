"""Every tunable parameter of prednav, in one place, with the paper's defaults.

Each component has a frozen config dataclass validated in ``__post_init__`` (a ``ConfigError``
names the field). ``from_mapping`` builds one from a TOML/JSON table and rejects unknown keys;
``with_overrides`` changes some fields of an existing one with the same checks.
Sources: the paper's Sec. IV (Approach) and IV-B-3 (Control Parameters); DESIGN.md's table.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from stack.core.errors import ConfigError

C = TypeVar("C")


def _positive(obj: object, *names: str) -> None:
    for n in names:
        v = getattr(obj, n)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError(f"{type(obj).__name__}.{n} must be a positive number, got {v!r}")


def _nonnegative(obj: object, *names: str) -> None:
    for n in names:
        v = getattr(obj, n)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ConfigError(f"{type(obj).__name__}.{n} must be >= 0, got {v!r}")


def _interval(obj: object, lo_name: str, hi_name: str) -> None:
    lo, hi = getattr(obj, lo_name), getattr(obj, hi_name)
    if not lo < hi:
        raise ConfigError(f"{type(obj).__name__}: {lo_name} ({lo}) must be < {hi_name} ({hi})")


def from_mapping(cls: type[C], data: Mapping[str, Any], where: str = "") -> C:
    """Build config ``cls`` from a mapping; unknown keys and wrong types raise ConfigError.

    Nested config dataclasses are built recursively; lists become tuples.
    """
    kwargs = {key: (from_mapping(hint, value, name) if _is_config(hint) else _coerce(value, hint, name))
              for key, value, hint, name in _checked_items(cls, data, where)}
    return cls(**kwargs)


def _is_config(hint: Any) -> bool:
    return dataclasses.is_dataclass(hint) and isinstance(hint, type)


def _checked_items(cls: type, data: Mapping[str, Any], where: str) -> list[tuple[str, Any, Any, str]]:
    """(key, value, type hint, dotted name) of each entry of ``data`` for config class ``cls``,
    after refusing a non-table and any key ``cls`` does not have (the message lists the valid)."""
    prefix = f"{where}." if where else ""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or cls.__name__}: expected a table, got {type(data).__name__}")
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(prefix + k for k in unknown)}; valid: {', '.join(sorted(fields))}"
        )
    hints = typing.get_type_hints(cls)
    return [(key, value, hints[key], prefix + key) for key, value in data.items()]


def with_overrides(cfg: C, data: Mapping[str, Any], where: str = "") -> C:
    """``cfg`` with the fields named in ``data`` replaced; nested tables override sub-configs.

    The same checks as ``from_mapping``: unknown keys and wrong types raise ConfigError naming
    the field, and each replaced config's ``__post_init__`` validates the result. Experiment
    cells use this for ablations (e.g. ``{depth_filter = {enabled = false}}``).
    """
    changes = {key: (with_overrides(getattr(cfg, key), value, name) if _is_config(hint)
                     else _coerce(value, hint, name))
               for key, value, hint, name in _checked_items(type(cfg), data, where)}
    try:
        return dataclasses.replace(cfg, **changes)  # type: ignore[type-var]
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}" if where else str(exc)) from exc


def nest_overrides(flat: Mapping[str, Any], where: str = "") -> dict[str, Any]:
    """``{"SECTION.FIELD": value}`` -> ``{"SECTION": {"FIELD": value}}`` (the nested form that
    ``with_overrides`` and the mission files' ``config`` tables take)."""
    out: dict[str, Any] = {}
    for dotted, value in flat.items():
        parts = dotted.split(".")
        if not all(parts):
            raise ConfigError(f"{where}{dotted!r}: expected SECTION.FIELD (dot-separated names)")
        node = out
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"{where}{dotted!r}: {part!r} is set to a value and also used as a section")
            node = child
        if isinstance(node.get(parts[-1]), dict):
            raise ConfigError(f"{where}{dotted!r}: a section, and also set to a value")
        node[parts[-1]] = value
    return out


def merge_overrides(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """Nested overrides ``top`` over ``base`` (``top`` wins field by field)."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_overrides(out[key], value)
        else:
            out[key] = value
    return out


def parse_assignments(items: list[str] | tuple[str, ...], flag: str = "--set") -> dict[str, Any]:
    """``["transcription.hold_on_failure=true", "rrt.max_iterations=400"]`` -> nested overrides; each
    value is read as a TOML value (``true``, ``0.5``, ``[1, 2]``, ``"text"``), else as a bare string.
    The names and types are checked later, against StackConfig (``with_overrides``)."""
    import tomllib

    flat: dict[str, Any] = {}
    for item in items:
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ConfigError(f"{flag} {item!r}: expected SECTION.FIELD=VALUE")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        if name in flat:
            raise ConfigError(f"{flag}: {name} is set twice")
        flat[name] = value
    return nest_overrides(flat, f"{flag} ")


def _coerce(value: Any, hint: Any, name: str) -> Any:
    origin = typing.get_origin(hint)
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            raise ConfigError(f"{name} must be one of {list(typing.get_args(hint))}, got {value!r}")
        return value
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _coerce(value, args[0], name)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{name} must be a list, got {type(value).__name__}")
        item_hints = typing.get_args(hint)
        inner = item_hints[0] if item_hints else Any
        return tuple(_coerce(v, inner, name) for v in value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name} must be a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name} must be an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name} must be a string, got {value!r}")
        return value
    return value


# --------------------------------------------------------------------------- vehicle


@dataclass(frozen=True, slots=True)
class VehicleConfig:
    """The planner's kinematic bicycle and the bounds of Sec. IV-B-3."""

    wheelbase_m: float = 0.33
    length_m: float = 0.55  # footprint, bumper to bumper
    width_m: float = 0.30
    rear_overhang_m: float = 0.11  # rear axle to the rear bumper
    accel_min: float = -2.5  # u0 bounds [m/s^2]
    accel_max: float = 2.5
    steer_rate_min: float = -1.5  # u1 bounds [rad/s]
    steer_rate_max: float = 1.5
    v_min: float = 0.5  # [m/s]
    v_ceiling: float = 8.0  # highest v_max a trial may ask for [m/s]
    v_reverse_max: float = 1.0  # fastest reverse speed the car may be commanded (recovery) [m/s]
    delta_min: float = -0.3  # steering bounds [rad]
    delta_max: float = 0.3

    @property
    def centre_offset_m(self) -> float:
        """The footprint's geometric centre ahead of the rear axle [m] (0.165 m by default)."""
        return 0.5 * self.length_m - self.rear_overhang_m

    def __post_init__(self) -> None:
        _positive(self, "wheelbase_m", "length_m", "width_m", "v_min", "v_ceiling")
        _nonnegative(self, "rear_overhang_m", "v_reverse_max")
        _interval(self, "accel_min", "accel_max")
        _interval(self, "steer_rate_min", "steer_rate_max")
        _interval(self, "delta_min", "delta_max")
        _interval(self, "v_min", "v_ceiling")


@dataclass(frozen=True, slots=True)
class SingleTrackConfig:
    """The simulator's ground-truth dynamic single-track model (f1tenth_gym's ST model).

    Defaults are f1tenth_gym's 1/10-scale car (mass 3.74 kg, mu 1.0489, C_S 4.718/5.4562 per rad
    normalised by load), with the wheelbase split to match VehicleConfig's 0.33 m.
    """

    mass_kg: float = 3.74
    inertia_z: float = 0.04712  # yaw inertia [kg m^2]
    lf_m: float = 0.15875  # CoG to front axle
    lr_m: float = 0.17145  # CoG to rear axle
    h_cg_m: float = 0.074  # CoG height
    mu: float = 1.0489  # tyre-road friction coefficient
    c_sf: float = 4.718  # front cornering stiffness coefficient [1/rad]
    c_sr: float = 5.4562  # rear cornering stiffness coefficient [1/rad]
    v_switch: float = 0.5  # below this speed the kinematic model is used [m/s] (as f1tenth_gym)
    speed_tau_s: float = 0.15  # first-order motor speed response time constant [s]
    brake_decel_max: float = 9.0  # friction-limited braking ceiling [m/s^2]

    def __post_init__(self) -> None:
        _positive(self, "mass_kg", "inertia_z", "lf_m", "lr_m", "h_cg_m", "mu", "c_sf", "c_sr",
                  "v_switch", "speed_tau_s", "brake_decel_max")


# --------------------------------------------------------------------------- sensing


@dataclass(frozen=True, slots=True)
class DepthCameraConfig:
    """A RealSense D435-like depth camera (Sec. III-B, IV-A)."""

    width_px: int = 160
    height_px: int = 90
    hfov_deg: float = 87.0
    vfov_deg: float = 58.0
    range_m: float = 3.0  # the paper limits the D435 to 3 m
    min_range_m: float = 0.2
    height_m: float = 0.15  # mounting height above the floor
    forward_offset_m: float = 0.2  # ahead of the rear axle
    rate_hz: float = 15.0
    wall_height_m: float = 1.0  # walls of the 2-D world are extruded to this height
    noise_std_at_1m: float = 0.002  # depth noise std grows with distance^2 (D435 RMS error)
    ghost_prob: float = 0.5  # probability a depth-edge pixel is a mixed "ghost" value
    ghost_jump_ratio: float = 0.15  # a depth edge: neighbours differ by > this x the nearer depth

    def __post_init__(self) -> None:
        _positive(self, "width_px", "height_px", "hfov_deg", "vfov_deg", "range_m", "height_m",
                  "rate_hz", "wall_height_m")
        _nonnegative(self, "min_range_m", "forward_offset_m", "noise_std_at_1m", "ghost_prob")
        _positive(self, "ghost_jump_ratio")
        if not self.hfov_deg < 180 or not self.vfov_deg < 180:
            raise ConfigError("DepthCameraConfig: fields of view must be < 180 deg")
        if self.ghost_prob > 1:
            raise ConfigError(f"DepthCameraConfig.ghost_prob must be <= 1, got {self.ghost_prob}")


@dataclass(frozen=True, slots=True)
class OdometryConfig:
    """A T265-like odometry source: ground truth plus an optional random-walk drift."""

    drift_xy_per_m: float = 0.0  # std of position drift per metre travelled [m/m]
    drift_yaw_per_m: float = 0.0  # std of heading drift per metre travelled [rad/m]

    def __post_init__(self) -> None:
        _nonnegative(self, "drift_xy_per_m", "drift_yaw_per_m")


@dataclass(frozen=True, slots=True)
class DepthFilterConfig:
    """Depth gradient filter of Sec. IV-A: Sobel 5x5, drop |grad| > 2 x median (of disparity)."""

    enabled: bool = True
    sobel_ksize: int = 5
    median_factor: float = 2.0
    # "depth": the gradient of the metric depth image (the paper's words); "disparity" (default,
    # README "Deviations"): of 1 / depth, the stereo camera's native quantity, in which every
    # plane has a constant gradient, so grazing walls and the far floor survive the cut
    domain: str = "disparity"

    def __post_init__(self) -> None:
        if self.domain not in ("depth", "disparity"):
            raise ConfigError(f"DepthFilterConfig.domain must be 'depth' or 'disparity', got {self.domain!r}")
        if self.sobel_ksize not in (1, 3, 5, 7):
            raise ConfigError(f"DepthFilterConfig.sobel_ksize must be 1, 3, 5 or 7, got {self.sobel_ksize}")
        _positive(self, "median_factor")


@dataclass(frozen=True, slots=True)
class MapperConfig:
    """Occupancy mapping as RTAB-Map's 2-D grid does it in the paper (0.05 m; published with every
    camera frame here, ~3 Hz in the paper)."""

    resolution_m: float = 0.05
    # How often the simulated mapper publishes the map the planner uses [Hz]. The paper's RTAB-Map
    # updated at ~3 Hz (3.0 here until measured): without prediction at 3 m/s on the development
    # buildings every collision was a wall first in the map 0.36-0.38 s before the impact, in a
    # turn; at the camera's 15 Hz, budget latency 111 -> 115 / 120 with collisions 4 -> 0, measured
    # latency 114 -> 116 (0 both), generated worlds 31 -> 32 and 28 -> 30 (missions/map_rate15.toml,
    # docs/results.md); ~13 % more compute without prediction. The network runs at most at
    # PredictionConfig.rate_hz, the maps between merged with its latest window. On the car the map
    # comes as often as its mapper sends it.
    rate_hz: float = 15.0
    obstacle_min_height_m: float = 0.05  # points in this height band are obstacles
    obstacle_max_height_m: float = 0.8
    log_odds_hit: float = 0.85
    log_odds_miss: float = -0.4
    log_odds_min: float = -2.0
    log_odds_max: float = 3.5
    occupied_threshold: float = 0.6  # log-odds above -> occupied
    free_threshold: float = -0.3  # log-odds below -> free
    pixel_stride: int = 1  # use every n-th depth pixel; at 160 px stride 2 leaves 5.7 cm gaps at 3 m
    margin_m: float = 4.0  # the global map grows by this margin beyond what is seen
    range_max_m: float = 3.0  # points farther from the camera (3-D) are dropped (RTAB-Map Grid/RangeMax)
    # "every_frame": each camera frame (15 Hz) is integrated, the map published at rate_hz;
    # "map_rate": only the frame of each map update, as RTAB-Map's grid does (its ~3 Hz updates):
    # a fifth of the rendering and mapping work in simulation (runtime/simulated.py)
    integrate: str = "every_frame"
    # RTAB-Map's noise filter (Grid/NoiseFilteringRadius, Grid/NoiseFilteringMinNeighbors) in 2-D:
    # a frame's obstacle point is a hit only when at least this many of the frame's obstacle points
    # fall in its cell and the 8 around it (a wall or a leg gives dozens, one per image row in the
    # height band; a mixed "ghost" pixel at a depth edge a few, strewn along its ray). 0 (or 1): off, as
    # before (a deviation: the paper gives no RTAB-Map noise settings). Without prediction on the
    # development buildings 74 -> 97 of 120 routes (docs/results/noise_filter/).
    noise_min_points: int = 6

    def __post_init__(self) -> None:
        _positive(self, "resolution_m", "rate_hz", "log_odds_hit", "log_odds_max", "pixel_stride",
                  "margin_m", "range_max_m")
        _nonnegative(self, "noise_min_points")
        if self.integrate not in ("every_frame", "map_rate"):
            raise ConfigError(f"MapperConfig.integrate must be 'every_frame' or 'map_rate', got {self.integrate!r}")
        _interval(self, "obstacle_min_height_m", "obstacle_max_height_m")
        _interval(self, "log_odds_min", "log_odds_max")
        _interval(self, "free_threshold", "occupied_threshold")
        if not self.log_odds_miss < 0:
            raise ConfigError(f"MapperConfig.log_odds_miss must be < 0, got {self.log_odds_miss}")


@dataclass(frozen=True, slots=True)
class SubmapConfig:
    """Robot-centred windows of Sec. IV-A-4: 6 m input (120x120), 7.5 m output (150x150)."""

    input_cells: int = 120
    output_cells: int = 150
    robot_aligned: bool = False  # False: world-aligned window centred on the robot

    def __post_init__(self) -> None:
        _positive(self, "input_cells", "output_cells")
        if self.output_cells < self.input_cells:
            raise ConfigError("SubmapConfig.output_cells must be >= input_cells")


# --------------------------------------------------------------------------- worlds


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """Procedural indoor worlds and start/goal selection (stack/world).

    Corridors 1.2-3 m wide fit the car (0.55 x 0.30 m, turning radius ~1.1 m); the paper's
    network was trained on "straight and turning corridors" (Sec. V) at 0.05 m/cell.
    """

    resolution_m: float = 0.05
    corridor_width_min_m: float = 1.2
    corridor_width_max_m: float = 3.0
    wall_thickness_min_m: float = 0.15
    wall_thickness_max_m: float = 0.3
    door_width_min_m: float = 0.9  # side doors into dead-end rooms
    door_width_max_m: float = 1.4
    room_size_min_m: float = 2.5
    room_size_max_m: float = 6.0
    clutter_size_min_m: float = 0.25  # boxes, bins, chairs
    clutter_size_max_m: float = 0.8
    clutter_per_100m2: float = 4.0
    margin_m: float = 0.5  # unknown band around the building
    min_path_m: float = 15.0  # geodesic start -> goal
    min_turn_deg: float = 45.0  # start_goal: the route must turn by more than this
    clearance_m: float = 0.35  # robot radius: every route point and the start/goal keep this
    route_centre_cap_m: float = 1.0  # route cost stops falling beyond this clearance
    route_centre_weight: float = 4.0
    route_smoothing_m: float = 0.5  # moving-average half-width along the route
    route_spacing_m: float = 0.1
    max_attempts: int = 30  # redraws before a generator or start/goal search gives up

    def __post_init__(self) -> None:
        _positive(self, "resolution_m", "corridor_width_min_m", "corridor_width_max_m",
                  "wall_thickness_min_m", "wall_thickness_max_m", "door_width_min_m",
                  "door_width_max_m", "room_size_min_m", "room_size_max_m", "clutter_size_min_m",
                  "clutter_size_max_m", "min_path_m", "clearance_m", "route_centre_cap_m",
                  "route_spacing_m", "max_attempts")
        _nonnegative(self, "clutter_per_100m2", "margin_m", "min_turn_deg", "route_centre_weight",
                     "route_smoothing_m")
        for lo, hi in (("corridor_width_min_m", "corridor_width_max_m"),
                       ("wall_thickness_min_m", "wall_thickness_max_m"),
                       ("door_width_min_m", "door_width_max_m"),
                       ("room_size_min_m", "room_size_max_m"),
                       ("clutter_size_min_m", "clutter_size_max_m")):
            a, b = getattr(self, lo), getattr(self, hi)
            if a > b:
                raise ConfigError(f"WorldConfig: {lo} ({a}) must be <= {hi} ({b})")
        if self.corridor_width_min_m < 2 * self.clearance_m:
            raise ConfigError("WorldConfig.corridor_width_min_m must be >= 2 x clearance_m")
        if self.wall_thickness_min_m < 2 * self.resolution_m:
            raise ConfigError("WorldConfig.wall_thickness_min_m must be at least 2 cells")


# --------------------------------------------------------------------------- prediction


INPUT_PRIORS = ("none", "wall_extension")
ROTATIONS = ("continuous", "right_angles", "dihedral")
LR_SCHEDULES = ("constant", "cosine")


@dataclass(frozen=True, slots=True)
class PredictionConfig:
    """The U-Net of Sec. IV-A-1..3 and its post-processing."""

    mode: str = "none"  # "none", "zero-shot" (shipped model), or a model id
    width: float = 1.0  # filter multiplier; 1.0 is the paper's network
    encoder_filters: tuple[int, ...] = (64, 128, 256, 512, 512, 512, 512)
    decoder_filters: tuple[int, ...] = (512, 1024, 1024, 1024, 512, 256, 128)
    occupied_weight: float = 5.0  # extra weight on the occupied class
    cb_beta: float = 0.9999  # Cui et al. 2019 effective-number beta
    closing_kernel: int = 5  # morphological closing of the predicted occupied class
    closing_enabled: bool = True
    # extra input channel (a deviation from the paper's one-hot input, see stack/prediction/unet.py):
    # "none" = the paper; "wall_extension" = the hidden cells the wall-extension baseline fills
    input_prior: str = "none"
    # The network runs at most this often; a map in between is merged with the latest predicted
    # window (the same merge), so new observations reach the planner at the mapper's rate while the
    # network keeps the paper's ~3 Hz (Sec. IV-B-3: a prediction per RTAB-Map map). A deviation
    # since the map comes at 15 Hz (MapperConfig.rate_hz): predicting every map cost the zero-shot
    # real-time factor 6.1x -> 3.7x (docs/bench.md); the effect on outcomes is in docs/results.md.
    rate_hz: float = 3.0

    def __post_init__(self) -> None:
        _positive(self, "width", "occupied_weight", "closing_kernel", "rate_hz")
        if self.input_prior not in INPUT_PRIORS:
            raise ConfigError(f"PredictionConfig.input_prior must be one of {INPUT_PRIORS}, got {self.input_prior!r}")
        if not 0 <= self.cb_beta < 1:
            raise ConfigError(f"PredictionConfig.cb_beta must be in [0, 1), got {self.cb_beta}")
        if len(self.encoder_filters) != 7 or len(self.decoder_filters) != 7:
            raise ConfigError("PredictionConfig: encoder_filters and decoder_filters need 7 entries each")


@dataclass(frozen=True, slots=True)
class PredictionTrainConfig:
    """Training of the U-Net (Sec. IV-A-3/4). The paper gives the loss and augmentation, not the
    optimiser: plain Adam (lr 1e-3, betas 0.9/0.999), chosen for short CPU runs, not tuned; the
    shipped model adds a cosine-decay run (model card)."""

    loss: str = "class_balanced"  # or "cross_entropy" (the ablation of the paper's Fig. 4)
    epochs: int = 10
    batch_size: int = 16
    lr: float = 1e-3
    adam_beta1: float = 0.9
    seed: int = 0
    rotate: bool = True  # random-rotation augmentation of input and target together
    # "continuous": angles uniform in [0, 2 pi); "right_angles": k x 90 degrees (walls stay crisp);
    # "dihedral": right angles and, for half the pairs, a mirror image
    rotation: str = "continuous"
    max_steps: int = 0  # stop after this many optimiser steps (0: run every epoch)
    threads: int = 1  # torch CPU threads
    # after each epoch, batch norm's running statistics are re-estimated over this many batches
    # with the epoch's final weights (0: keep the moving averages); see training.recalibrate_batch_norm
    bn_recalibration_batches: int = 50
    # "constant": lr throughout; "cosine": lr * (1 + cos(pi * step / steps)) / 2, falling to 0 at the
    # last step (Loshchilov & Hutter 2017), so the final weights are not those of a noisy constant step
    lr_schedule: str = "constant"

    def __post_init__(self) -> None:
        _positive(self, "epochs", "batch_size", "lr", "adam_beta1", "threads")
        _nonnegative(self, "max_steps", "seed", "bn_recalibration_batches")
        if self.loss not in ("class_balanced", "cross_entropy"):
            raise ConfigError(f"PredictionTrainConfig.loss must be 'class_balanced' or 'cross_entropy', "
                              f"got {self.loss!r}")
        if self.rotation not in ROTATIONS:
            raise ConfigError(f"PredictionTrainConfig.rotation must be one of {ROTATIONS}, got {self.rotation!r}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ConfigError(f"PredictionTrainConfig.lr_schedule must be one of {LR_SCHEDULES}, "
                              f"got {self.lr_schedule!r}")


# --------------------------------------------------------------------------- planning


@dataclass(frozen=True, slots=True)
class ClearanceConfig:
    """Clearance field: occupied cells are obstacles; unknown counts as free (optimistic)."""

    unknown_is_free: bool = True
    window_margin_m: float = 8.0  # the field covers the robot-goal box plus this margin [m]
    # Deviation (planning/prune.py, planning/guide.py, README): the route and its shortcuts keep
    # this much clearance where the map has the room (a footprint corner is 0.31 m from the
    # centre); at or below RRTConfig.obstacle_radius_m, the paper's corner-cutting prune.
    prefer_m: float = 0.6

    def __post_init__(self) -> None:
        _positive(self, "window_margin_m")
        _nonnegative(self, "prefer_m")


@dataclass(frozen=True, slots=True)
class RRTConfig:
    """RRT of Sec. IV-B-2/3: 0.05 s, 20000 iterations, 0.4 m obstacle radius, warm start."""

    max_time_s: float = 0.05
    max_iterations: int = 20000
    obstacle_radius_m: float = 0.4
    range_m: float = 1.0  # RRT steering distance
    goal_bias: float = 0.05
    goal_tolerance_m: float = 0.2
    warm_start: bool = True
    bounds_margin_m: float = 2.0  # sampling bounds grow beyond robot, goal and map by this
    accept_approximate: bool = False  # True: a path ending short of the goal is APPROXIMATE, not FAILED
    # Deviation from the paper (documented in planning/planner.py and the README): RRT starts from a
    # lead-in point this far ahead along the car's heading, so the path leaves in the direction the
    # car points: max(lead_in_min_m, v * lead_in_time_s), 0 disables it.
    lead_in_min_m: float = 1.0
    lead_in_time_s: float = 0.4
    # Deviation (stack/planning/guide.py, README): when RRT finds no path in its budget, a grid
    # route on cells this size [m] over the same clearance test stands in for it; 0 disables it.
    guide_cell_m: float = 0.1
    # Deviation (guide.py, README): whenever no earlier path is still clear to the goal, the grid
    # route (the shortest one at this clearance) seeds RRT as its warm start, so the route's
    # topology is the shortest, not RRT's first find (with the whole map known, RRT's first path
    # on MIT Building 31 was 48 m where the route is 26 m). False: the guide only stands in for a
    # failed RRT.
    guide_seeds: bool = True
    guide_clearance_weight: float = 3.0  # the route's cost per metre grows by up to this near walls
    # Deviation (planning/goal.py, README): a goal closer than obstacle_radius_m to a mapped
    # obstacle (a speckle, a wall drawn a few cm off by odometry drift) is planned to as the nearest
    # point within this distance [m] that keeps the radius; the trial still ends at its own goal
    # (LoopConfig.goal_tolerance_m, checked against it in StackConfig). 0: the paper's (no plan).
    goal_shift_m: float = 0.25

    def __post_init__(self) -> None:
        _positive(self, "max_time_s", "max_iterations", "obstacle_radius_m", "range_m",
                  "goal_tolerance_m")
        _nonnegative(self, "bounds_margin_m", "lead_in_min_m", "lead_in_time_s", "guide_cell_m",
                     "guide_clearance_weight", "goal_shift_m")
        if not 0 <= self.goal_bias <= 1:
            raise ConfigError(f"RRTConfig.goal_bias must be in [0, 1], got {self.goal_bias}")


@dataclass(frozen=True, slots=True)
class SmoothingConfig:
    """Pruning + G2CBS (Yang & Sukkarieh 2010) and the velocity profile of eq. (2)-(3)."""

    max_curvature: float = 0.9  # [1/m]; just under the car's own limit tan(0.3 rad)/0.33 m = 0.94
    sample_step_m: float = 0.05  # spacing of the dense path samples
    v_max: float = 3.0  # [m/s]; the trial's v_max overrides it
    v_min: float = 0.5  # [m/s]

    def __post_init__(self) -> None:
        _positive(self, "max_curvature", "sample_step_m", "v_max", "v_min")
        _interval(self, "v_min", "v_max")


GOVERNOR_MODES = ("off", "stop_in_free")


@dataclass(frozen=True, slots=True)
class GovernorConfig:
    """The speed governor (not in the paper; FASTER's idea, a safe stop always inside known space,
    applied to this pipeline): along the planned path the car can always stop before the first
    point whose surroundings the planning map does not hold free (observed free; predicted free
    too when prediction is on). With d that distance, v(s) is capped by the speed from which a
    car reacting ``reaction_s`` late and braking at ``decel_mps2`` stops ``margin_m`` short of it:
    v <= a (-t_r + sqrt(t_r^2 + 2 (d - s - margin) / a)), and the DT's speed bound by that cap at
    the car. Unknown space stays free to RRT, the DT and recovery (the paper's optimism); only
    speed changes. ``"off"`` is the paper (the default, for the Table I reproduction)."""

    mode: str = "off"  # "off" | "stop_in_free"
    # The replan's own latency (its budget, 0.05 s, or its measured time) and one 50 Hz tracking
    # tick, with margin: each plan is followed until the next replaces it, and the next plans from
    # where the car is on this one, so the map's age does not add (older maps hold less free space).
    reaction_s: float = 0.2
    # The DT's braking bound (-VehicleConfig.accel_min): at most it, so the DT can follow the capped
    # profile; the car's own brake (single_track.brake_decel_max, 9 m/s^2) is the margin beyond.
    decel_mps2: float = 2.5
    margin_m: float = 0.3  # the stop ends this far before the first point not held free [m]
    radius_m: float = 0.15  # a path point is held free when every cell within this is free (the car's half width) [m]
    # Points nearer the car than this are not looked at: the camera, at its front, does not see
    # the cells under the car, and the car stands in space it has driven through [m].
    start_m: float = 0.4
    # True: v(s) itself is capped down to the stop, so the plan the DT follows stops in free space
    # (its goal speed at the horizon point comes from the capped profile). False: only the DT's
    # speed bound is capped, by the speed at the car; later replans brake as the cap falls (the
    # reaction time must then cover a replan period too). Measured in docs/results.md.
    profile: bool = True

    def __post_init__(self) -> None:
        if self.mode not in GOVERNOR_MODES:
            raise ConfigError(f"GovernorConfig.mode must be one of {list(GOVERNOR_MODES)}, got {self.mode!r}")
        _positive(self, "reaction_s", "decel_mps2", "radius_m")
        _nonnegative(self, "margin_m", "start_m")


@dataclass(frozen=True, slots=True)
class TranscriptionConfig:
    """Direct transcription of Sec. IV-B-2/3: N = 10, H = 2 s, delta_f, R_c, 0.35 m."""

    knots: int = 10
    horizon_s: float = 2.0
    final_tolerance: tuple[float, ...] = (0.1, 0.1, 0.1, 0.25, 100.0)
    input_weights: tuple[float, ...] = (0.1, 0.1)  # diag(R_c)
    obstacle_radius_m: float = 0.35
    dt_min_s: float = 0.01
    dt_max_s: float = 0.5
    solver: str = "fatrop"  # or "ipopt" (both ship with CasADi); measured in control/transcription.py
    max_iterations: int = 100
    window_cells: int = 64  # the clearance window is window_cells^2 samples of the distance field
    window_margin_m: float = 1.0  # the clearance window covers start and goal plus this margin
    check_midpoints: bool = True  # clearance also at each interval's RK4 half step
    # "path": start from the smoothed path when the problem carries it (control/guess.py), else
    # "shifted": the previous solution shifted in time
    initial_guess: str = "path"
    # "cached": CasADi generates C for the NLP's functions and a C compiler ($CC, else gcc) builds
    # them with compile_flags, each object kept in the JIT cache ($PREDNAV_JIT_CACHE, else
    # ~/.cache/prednav/jit; control/jit_cc.py) so a process compiles only what no process compiled
    # before; without a compiler, "off": CasADi's virtual machine (docs/bench/dt.md)
    compile: str = "cached"
    compile_flags: tuple[str, ...] = ("-O1",)  # -O1: 3x the virtual machine, -O0 2x, -O2 as -O1

    field_cap_margin_m: float = 0.1  # the clearance window is capped at obstacle_radius_m + this
    # Deviation, an option (off: the paper's fixed radius): the clearance required at a knot grows
    # by this much per m/s of its speed, d >= obstacle_radius_m + c v, and the path's v(s) is capped
    # to match (planning/planner.py). Why: the tracker's largest error along a drive grows with
    # speed (real buildings, known map: p50 0.06 m at 3 m/s, 0.12 m at 4 m/s) while the footprint's
    # corners keep only ~0.04 m inside the 0.35 m radius, so fast drives scrape. Re-measured with
    # the current defaults at 0.03 s (development buildings, 3 m/s): known map 120 -> 120 with the
    # same median clearance, DT failures 4.1 -> 6.8 %; none 115 -> 109 (docs/results.md). [s]
    clearance_per_speed_s: float = 0.0
    # Deviation (0: off, the paper's kinematic bounds only): |v^2 tan(delta) / L| at every knot
    # stays within this lateral acceleration [m/s^2], half the tyres' mu g (~10 m/s^2), the rest
    # left to braking and to what the kinematic model does not see. Why: the kinematic bicycle
    # turns on its 1.1 m radius at any speed, the car does not: at 3.3 m/s on full lock it ran wide
    # into known walls. Known map at 4 m/s, development buildings: 92 -> 117 of 120
    # (docs/deviations.md, docs/results/lateral_accel/).
    lateral_accel_max: float = 5.0
    # Deviation (0: the paper's cost): J += path_weight * sum_{k>=1} e_k^2, e_k the signed offset
    # [m] of knot k from the smoothed path the horizon point lies on, clipped to +-path_cap_m.
    # Why: the path keeps up to ClearanceConfig.prefer_m from the walls (guide, prune); the paper's
    # DT needs only obstacle_radius_m and cut the corners to it: at a drive's closest approach the
    # car ran a median 0.08 m off its path (real buildings, known map, 3 m/s). Weights 0 / 1 / 3 /
    # 10 there (docs/results.md): minimum clearance median 0.14 / 0.27 / 0.28 / 0.25 m, DT
    # failures 4.8 / 5.1 / 7.0 / 12.6 % (with free_goal_arrival; 10 without). [1/m^2]
    path_weight: float = 1.0
    path_cap_m: float = 0.5  # beyond this the term is flat: a detour is left to the clearance
    # hold only the knots on the part of the path through mapped space, every cell within
    # path_cap_m known (ControlCycle._mapped_to); False: every knot, through unknown space too
    path_mapped_only: bool = True
    # Deviation (False: the paper's goal box everywhere): when the horizon point is the trial's
    # goal, the last knot keeps the position box but may arrive at any speed within the bounds
    # and any heading within 90 degrees of the path's. Why: the trial ends within
    # LoopConfig.goal_tolerance_m of the goal whatever the car's heading and speed (the planner
    # takes no goal heading), yet the path's tangent and v(s) at its end held the car to one
    # arrival; near the goal 8 % of solves failed against 2.7 % elsewhere (real buildings,
    # known map, 3 m/s), 38 % of all failures; free, 101 -> 23 of them (docs/results.md).
    free_goal_arrival: bool = True
    # An option (1: the paper, clearance at the footprint's centre): the clearance constraint
    # holds at the centres of this many equal slices of the footprint along the car's axis, each
    # keeping obstacle_radius_m (control/transcription.py circle_offsets). One disc of 0.35 m
    # around the centre leaves the 0.55 x 0.30 m footprint's corners 0.04 m; two, 0.15 m. Two,
    # measured on the development buildings (docs/results.md): known map at 3 m/s the same
    # median clearance (0.27 m), DT failures 3.9 -> 5.7 %; none at 3 m/s 114 -> 112, 4 collisions.
    footprint_circles: int = 1
    # stopped closer than obstacle_radius_m, the first knots need only the start's clearance
    start_relax_knots: int = 3
    # hold_on_failure: a failed cycle keeps following the last feasible trajectory (at most
    # hold_cycles failed cycles in a row) while the car is within hold_offset_m of it, it is clear
    # on the latest map (unknown space an obstacle) and more than hold_reserve_s of it is left;
    # else the full brake. Off by default: measured worse on the real-building set at 4 m/s
    # (docs/deviations.md); runtime/control_cycle.py
    hold_on_failure: bool = False
    # An option, off (measured no better): the retry after a failed solve (towards the horizon
    # point at H / 2, from the straight line) may arrive at any speed within the bounds and any
    # heading within 90 degrees of the path's, as at the trial's goal (free_goal_arrival); its
    # position box stays. Why tried: of 217 failed first solves of 9 development drives (none,
    # 3 m/s) the retry as it is solves 73, this one 139. In the loop (120 development routes):
    # none at 3 m/s 115 -> 113 with 2 collisions, DT failures 17.8 -> 18.8 %; the known map the
    # same (docs/results.md, docs/results/retry_free_arrival/). runtime/control_cycle.py
    retry_free_arrival: bool = False
    hold_cycles: int = 1
    hold_offset_m: float = 0.3
    hold_reserve_s: float = 0.5

    def __post_init__(self) -> None:
        _nonnegative(self, "field_cap_margin_m", "start_relax_knots", "hold_cycles", "hold_offset_m", "hold_reserve_s",
                     "clearance_per_speed_s", "lateral_accel_max", "path_weight")
        _positive(self, "knots", "horizon_s", "obstacle_radius_m", "dt_min_s", "dt_max_s",
                  "max_iterations", "window_margin_m", "path_cap_m", "footprint_circles")
        _interval(self, "dt_min_s", "dt_max_s")
        if len(self.final_tolerance) != 5:
            raise ConfigError("TranscriptionConfig.final_tolerance needs 5 entries")
        if len(self.input_weights) != 2:
            raise ConfigError("TranscriptionConfig.input_weights needs 2 entries")
        if self.knots < 2:
            raise ConfigError(f"TranscriptionConfig.knots must be >= 2, got {self.knots}")
        if self.solver not in ("ipopt", "fatrop"):
            raise ConfigError(f"TranscriptionConfig.solver must be 'ipopt' or 'fatrop', got {self.solver!r}")
        if self.initial_guess not in ("path", "shifted"):
            raise ConfigError("TranscriptionConfig.initial_guess must be 'path' or 'shifted', "
                              f"got {self.initial_guess!r}")
        if self.window_cells < 8:
            raise ConfigError(f"TranscriptionConfig.window_cells must be >= 8, got {self.window_cells}")
        if self.compile not in ("cached", "off"):
            raise ConfigError(f"TranscriptionConfig.compile must be 'cached' or 'off', got {self.compile!r}")
        if not all(isinstance(f, str) and f.startswith("-") for f in self.compile_flags):
            raise ConfigError(f"TranscriptionConfig.compile_flags must be compiler flags ('-O1', ...), "
                              f"got {self.compile_flags!r}")
        if not 0 < self.final_tolerance[3] < math.pi:
            raise ConfigError("TranscriptionConfig.final_tolerance[3] (heading) must be in (0, pi)")


@dataclass(frozen=True, slots=True)
class TVLQRConfig:
    """TVLQR costs of Sec. IV-B-3 and the tracking rate."""

    Q: tuple[float, ...] = (10.0, 10.0, 10.0, 10.0, 10.0)
    Q_f: tuple[float, ...] = (1.0, 1.0, 5.0, 1.0, 1.0)
    R: tuple[float, ...] = (1.0, 1.0)
    rate_hz: float = 50.0

    def __post_init__(self) -> None:
        _positive(self, "rate_hz")
        if len(self.Q) != 5 or len(self.Q_f) != 5 or len(self.R) != 2:
            raise ConfigError("TVLQRConfig: Q and Q_f need 5 entries, R needs 2")


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """The 50 Hz tracker (control/tracker.py): resync of its integrated commands, stale gains."""

    resync_speed_mps: float = 1.0  # re-seed the speed command from odometry beyond this gap
    resync_steer_rad: float = 0.15  # re-seed the steering command beyond this gap
    hold_after_end_s: float = 0.4  # past the gains' end, hold the last reference this long, then brake

    def __post_init__(self) -> None:
        _positive(self, "resync_speed_mps", "resync_steer_rad")
        _nonnegative(self, "hold_after_end_s")


@dataclass(frozen=True, slots=True)
class RecoveryConfig:
    """Backing and turning out of a dead stop (stack/control/recovery.py; not in the paper).

    The paper's car only drives forward; with a 1.1 m turning radius a braking stop close to a
    wall, askew in a doorway or in a dead end leaves no forward trajectory the DT can satisfy,
    and the trial ends as planner_failure. When the car has stood still this long with every
    cycle failing, it makes constant-steering arcs (reverse first) whose swept footprint keeps
    ``margin_m`` on the planning map: one reverse arc to the most clearance, or, when the plan
    leads more than ``heading_tolerance_rad`` away from the heading, a K-turn towards it; then
    it replans. At most ``max_attempts`` manoeuvres in a row (``reset_after_m`` ends a row).
    """

    enabled: bool = True
    stopped_speed_mps: float = 0.05  # slower than this counts as standing still
    after_s: float = 0.6  # stood still with failed cycles this long -> manoeuvre
    # An option, off (measured worse): a cycle planned from standstill that fails starts the
    # manoeuvre at once instead of after after_s. Why tried: without prediction at 3 m/s on the
    # development buildings 251 of 293 waits ended in a manoeuvre after all, and failed solves
    # from rest were 793 of 1,168 failed solves on successful drives. On: 114 -> 109 of 120 routes
    # (7 lost, 6 of them recovery_exhausted: more manoeuvres in a row), DT failures 19.1 -> 13.0 %
    # (docs/results.md, docs/results/rest_failure/).
    on_rest_failure: bool = False
    distance_m: float = 0.8  # longest arc [m]
    min_arc_m: float = 0.15  # shortest arc worth making [m]
    speed_mps: float = 0.6  # manoeuvring speed (<= VehicleConfig.v_reverse_max)
    steering_candidates: tuple[float, ...] = (-0.3, -0.15, 0.0, 0.15, 0.3)  # [rad]
    margin_m: float = 0.05  # least footprint clearance along an arc [m] (0.15: 114 -> 101 of 120, docs/results.md)
    heading_tolerance_rad: float = 0.8  # plan direction this far off the heading -> K-turn
    max_arcs: int = 6  # per manoeuvre
    max_attempts: int = 5  # manoeuvres in a row, without reset_after_m driven between them
    # Deviation (control_cycle.py, README): a manoeuvre stops counting towards max_attempts once
    # the car has driven this far after it [m] (the camera's 3 m range: past what it saw when it
    # stopped, it faces new space); 0 counts every manoeuvre of the trial, as before. Without
    # prediction the car turns back out of each dead end it drives into, and a building has more
    # than five on some routes: 12 of 16 failed development routes at 3 m/s ended
    # recovery_exhausted with every manoeuvre driven out (docs/results.md).
    reset_after_m: float = 3.0
    # The searched manoeuvre onto the planned path (stack/control/manoeuvre.py, Hybrid A*); the
    # greedy arcs above remain for when there is no path or the search finds nothing.
    search: bool = True
    search_step_m: float = 0.3  # length of one expansion [m]
    search_cell_m: float = 0.1  # position bin [m]
    search_heading_bins: int = 72  # heading bins (5 deg)
    search_expansions: int = 4000  # node budget per search
    reverse_cost: float = 1.5  # cost per metre in reverse / forward
    switch_cost: float = 1.0  # cost of a change of direction [m equivalent]
    comfort_m: float = 0.2  # arcs whose footprint comes closer than this cost up to 2x [m]
    align_offset_m: float = 0.2  # goal: footprint centre this close to the path [m]
    align_heading_rad: float = 0.2  # goal: heading this close to the path's tangent [rad]
    search_skip_m: float = 1.5  # goal: on the path from this far past the car on (beyond the lead-in) [m]
    window_m: float = 6.0  # manoeuvres are chosen on the map this far around the car, unknown = obstacle [m]

    def __post_init__(self) -> None:
        _positive(self, "stopped_speed_mps", "after_s", "distance_m", "min_arc_m", "speed_mps",
                  "heading_tolerance_rad", "max_arcs", "search_step_m", "search_cell_m",
                  "search_heading_bins", "search_expansions", "comfort_m", "align_offset_m",
                  "align_heading_rad", "window_m")
        _nonnegative(self, "switch_cost", "search_skip_m")
        if self.reverse_cost < 1.0:
            raise ConfigError(f"RecoveryConfig.reverse_cost must be >= 1, got {self.reverse_cost}")
        _nonnegative(self, "margin_m", "max_attempts", "reset_after_m")
        if not self.steering_candidates:
            raise ConfigError("RecoveryConfig.steering_candidates must not be empty")


@dataclass(frozen=True, slots=True)
class LoopConfig:
    """Rates of the autonomy loop (Sec. IV-B-3): replan 5 Hz, track 50 Hz, physics >= 200 Hz."""

    control_interval_s: float = 0.2
    physics_hz: float = 200.0
    goal_tolerance_m: float = 0.5
    timeout_s: float = 60.0
    latency: str = "measured"  # "measured" compute times, or "budget" (fixed per-stage budgets)
    compute_scale: float = 1.0  # measured compute times are multiplied by this (a slower computer)
    map_budget_s: float = 0.10  # "budget" latencies of mapping, prediction and planning [s]
    predict_budget_s: float = 0.05
    plan_budget_s: float = 0.05
    planner_failure_s: float = 5.0  # stopped without a usable plan this long (after any manoeuvre) -> planner_failure
    # The map starts with a look around the start pose (depth frames every 360/n degrees), as when
    # the car is carried to its start with the mapper running; 0 starts with the first frame only.
    initial_scan_frames: int = 8
    wall_timeout_factor: float = 20.0  # a trial taking longer in wall time than this x timeout_s
    #                                    (plus a minute) has hung and ends as error

    def __post_init__(self) -> None:
        _positive(self, "control_interval_s", "physics_hz", "goal_tolerance_m", "timeout_s",
                  "compute_scale", "planner_failure_s", "wall_timeout_factor")
        _nonnegative(self, "map_budget_s", "predict_budget_s", "plan_budget_s", "initial_scan_frames")
        if self.physics_hz < 200:
            raise ConfigError(f"LoopConfig.physics_hz must be >= 200, got {self.physics_hz}")
        if self.latency not in ("measured", "budget"):
            raise ConfigError(f"LoopConfig.latency must be 'measured' or 'budget', got {self.latency!r}")


# --------------------------------------------------------------------------- the real car


@dataclass(frozen=True, slots=True)
class VescConfig:
    """The VESC over UART (stack/vehicle/vesc): the MIT racecar / F1TENTH vesc.yaml values.

    erpm = speed_to_erpm_gain * speed [m/s] + speed_to_erpm_offset (clamped to the speed limits);
    servo = steering_angle_to_servo_gain * angle [rad] + steering_angle_to_servo_offset, clamped
    to [servo_min, servo_max]. The shipped stack/vehicle/vesc/racecar.toml holds the same values.
    """

    port: str = "/dev/sensors/vesc"
    baudrate: int = 115200
    speed_to_erpm_gain: float = 4614.0  # [ERPM per m/s]
    speed_to_erpm_offset: float = 0.0  # [ERPM]
    steering_angle_to_servo_gain: float = -1.2135  # [servo units per rad]
    steering_angle_to_servo_offset: float = 0.5304  # servo value at zero steering
    tachometer_ticks_to_meters_gain: float = 0.00225  # [m per tachometer step]
    servo_min: float = 0.15
    servo_max: float = 0.85
    speed_min_erpm: float = -23250.0
    speed_max_erpm: float = 23250.0
    brake_min_a: float = -20000.0  # vesc_driver's brake limits (the brake current is clipped to them)
    brake_max_a: float = 200000.0
    brake_current_a: float = 20.0  # what a braking DriveCommand asks for (prednav's choice) [A]
    poll_hz: float = 50.0  # COMM_GET_VALUES requests
    keepalive_hz: float = 10.0  # COMM_ALIVE
    link_timeout_s: float = 0.06  # no valid frame for this long: the link is silent
    write_timeout_s: float = 0.05  # a write blocked longer than this fails

    def __post_init__(self) -> None:
        _positive(self, "baudrate", "speed_to_erpm_gain", "tachometer_ticks_to_meters_gain", "poll_hz",
                  "keepalive_hz", "link_timeout_s", "write_timeout_s")
        _nonnegative(self, "brake_current_a")
        if not self.port:
            raise ConfigError("VescConfig.port must not be empty")
        if self.steering_angle_to_servo_gain == 0:
            raise ConfigError("VescConfig.steering_angle_to_servo_gain must not be 0")
        if not 0.0 <= self.servo_min < self.servo_max <= 1.0:
            raise ConfigError(f"VescConfig: need 0 <= servo_min ({self.servo_min}) < servo_max "
                              f"({self.servo_max}) <= 1")
        _interval(self, "speed_min_erpm", "speed_max_erpm")
        _interval(self, "brake_min_a", "brake_max_a")
        if not self.brake_min_a <= self.brake_current_a <= self.brake_max_a:
            raise ConfigError(f"VescConfig.brake_current_a ({self.brake_current_a}) must lie in "
                              f"[brake_min_a, brake_max_a]")
        if self.link_timeout_s < 2.0 / self.poll_hz:
            raise ConfigError("VescConfig.link_timeout_s must cover at least two poll periods")


@dataclass(frozen=True, slots=True)
class SafetyConfig:
    """The watchdog and the hardware loop's staleness bounds (stack/vehicle/safety.py)."""

    watchdog_period_s: float = 0.005  # the watchdog thread's check period
    loop_deadline_s: float = 0.06  # no tracking tick for this long: the loop has stalled (3 ticks)
    brake_bound_s: float = 0.1  # stall or silence to brake command, at most (the bound)
    pose_timeout_s: float = 0.3  # a pose older than this: autonomy brakes
    mapper_lost_s: float = 3.0  # no pose (or no first map) for this long: the trial ends as error

    def __post_init__(self) -> None:
        _positive(self, "watchdog_period_s", "loop_deadline_s", "brake_bound_s", "pose_timeout_s",
                  "mapper_lost_s")
        if self.loop_deadline_s + self.watchdog_period_s >= self.brake_bound_s:
            raise ConfigError("SafetyConfig: loop_deadline_s + watchdog_period_s must be < brake_bound_s")
        if self.pose_timeout_s > self.mapper_lost_s:
            raise ConfigError("SafetyConfig.pose_timeout_s must be <= mapper_lost_s")


@dataclass(frozen=True, slots=True)
class BridgeConfig:
    """The external mapper's input: newline-delimited JSON over TCP (docs/hardware.md)."""

    host: str = "127.0.0.1"
    port: int = 8765  # 0: an ephemeral port (tests)
    frame_id: str = "map"  # the fixed frame poses and grids must be given in
    max_line_bytes: int = 16 * 1024 * 1024  # a longer message is rejected and its connection closed

    def __post_init__(self) -> None:
        _positive(self, "max_line_bytes")
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"BridgeConfig.port must be in [0, 65535], got {self.port}")
        if not self.host or not self.frame_id:
            raise ConfigError("BridgeConfig: host and frame_id must not be empty")


@dataclass(frozen=True, slots=True)
class HardwareConfig:
    """Everything the real-car path needs: the VESC, the watchdog, the mapper bridge."""

    vesc: VescConfig = field(default_factory=VescConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    bridge: BridgeConfig = field(default_factory=BridgeConfig)

    def __post_init__(self) -> None:
        if self.vesc.link_timeout_s + self.safety.watchdog_period_s >= self.safety.brake_bound_s:
            raise ConfigError("HardwareConfig: vesc.link_timeout_s + safety.watchdog_period_s must be "
                              "< safety.brake_bound_s")


@dataclass(frozen=True, slots=True)
class PairsConfig:
    """Benchmark start/goal pairs on real maps (stack/world/pairs.py, ``prednav world pairs``).

    Routes a user would drive in a building: 15-35 m along the free space, at least 1.25 x the
    straight line (so there is a turn or a detour between start and goal), every route point
    ``clearance_m`` from anything not known free (unknown and off-map cells count as occupied:
    a SLAM map's unknown is not free space). 0.45 m leaves the car (circumradius 0.31 m) room
    for the DT's 0.35 m obstacle radius plus a few centimetres of tracking error.
    """

    min_geodesic_m: float = 15.0
    max_geodesic_m: float = 35.0
    min_detour: float = 1.25  # geodesic / straight-line distance, at least
    clearance_m: float = 0.45  # along the whole route [m]
    min_separation_m: float = 3.0  # two pairs whose starts and goals both lie closer are one route
    attempts_per_pair: int = 40  # start draws before the picker gives up on one more pair

    def __post_init__(self) -> None:
        _positive(self, "min_geodesic_m", "max_geodesic_m", "clearance_m", "attempts_per_pair")
        _nonnegative(self, "min_separation_m")
        if self.min_geodesic_m > self.max_geodesic_m:
            raise ConfigError(f"PairsConfig: min_geodesic_m ({self.min_geodesic_m}) must be <= "
                              f"max_geodesic_m ({self.max_geodesic_m})")
        if self.min_detour < 1.0:
            raise ConfigError(f"PairsConfig.min_detour must be >= 1, got {self.min_detour}")


@dataclass(frozen=True, slots=True)
class StackConfig:
    """The whole stack's parameters; every default is the paper's (or DESIGN.md's)."""

    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    single_track: SingleTrackConfig = field(default_factory=SingleTrackConfig)
    camera: DepthCameraConfig = field(default_factory=DepthCameraConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    depth_filter: DepthFilterConfig = field(default_factory=DepthFilterConfig)
    mapper: MapperConfig = field(default_factory=MapperConfig)
    submap: SubmapConfig = field(default_factory=SubmapConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    prediction: PredictionConfig = field(default_factory=PredictionConfig)
    clearance: ClearanceConfig = field(default_factory=ClearanceConfig)
    rrt: RRTConfig = field(default_factory=RRTConfig)
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)
    transcription: TranscriptionConfig = field(default_factory=TranscriptionConfig)
    tvlqr: TVLQRConfig = field(default_factory=TVLQRConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    governor: GovernorConfig = field(default_factory=GovernorConfig)

    def __post_init__(self) -> None:
        if self.governor.decel_mps2 > -self.vehicle.accel_min + 1e-9:
            raise ConfigError(f"governor.decel_mps2 ({self.governor.decel_mps2}) exceeds the DT's braking bound "
                              f"(-vehicle.accel_min = {-self.vehicle.accel_min}): the DT could not follow the capped "
                              "speed profile")
        reach = self.rrt.goal_shift_m + self.rrt.goal_tolerance_m
        if reach > self.loop.goal_tolerance_m + 1e-9:
            raise ConfigError(f"rrt.goal_shift_m + rrt.goal_tolerance_m ({reach:g}) exceeds "
                              f"loop.goal_tolerance_m ({self.loop.goal_tolerance_m:g}): a plan to the "
                              "shifted goal could end short of the goal")
        rec = self.recovery
        if rec.enabled and rec.speed_mps > self.vehicle.v_reverse_max:
            raise ConfigError(f"recovery.speed_mps ({rec.speed_mps}) exceeds vehicle.v_reverse_max "
                              f"({self.vehicle.v_reverse_max})")
