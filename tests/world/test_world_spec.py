"""World specs (what `prednav collect --worlds` accepts) and World / check_pose validation."""

from __future__ import annotations

import numpy as np
import pytest

from stack.core import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    ConfigError,
    InvalidPoseError,
    MapFormatError,
    OccupancyGrid,
    Pose2D,
    UnknownNameError,
)
from stack.world import World, check_pose, generate, load_world, parse_spec, shipped_map
from stack.world.spec import WorldSpec, world_entry


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("l_turn:3", WorldSpec("generator", "l_turn", 3)),
        ("generator:office:12", WorldSpec("generator", "office", 12)),
        ("maps/lab.yaml", WorldSpec("map", "maps/lab.yaml", 0)),
        ("maps/lab.yml@7", WorldSpec("map", "maps/lab.yml", 7)),
        ("/abs/with@sign/lab.yaml@2", WorldSpec("map", "/abs/with@sign/lab.yaml", 2)),
        ("building_31", WorldSpec("map", "building_31", 0)),
        ("depot@4", WorldSpec("map", "depot", 4)),
    ],
)
def test_parse(spec: str, expected: WorldSpec) -> None:
    assert parse_spec(spec) == expected


@pytest.mark.parametrize(
    ("spec", "error", "match"),
    [
        ("", ConfigError, "empty world spec"),
        ("l_turn", ConfigError, "expected NAME:SEED"),
        ("l_turn:x", ConfigError, "seed 'x' is not an integer"),
        ("l_turn:-1", ConfigError, "seed must be >= 0"),
        ("lab.yaml@abc", ConfigError, "seed 'abc' is not an integer"),
        ("spiral:3", UnknownNameError, "valid: clutter, l_turn"),
    ],
)
def test_parse_errors(spec: str, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        parse_spec(spec)


@pytest.mark.parametrize(
    ("spec", "error", "match"),
    [
        ("l_turn", ConfigError, "generator 'l_turn' needs a seed; expected NAME:SEED, e.g. l_turn:0"),
        ("atlantis", UnknownNameError, "unknown world 'atlantis'; valid: building_31, clutter:SEED"),
        ("atlantis@2", UnknownNameError, "unknown shipped map 'atlantis'"),
        ("generator:3", UnknownNameError, "unknown world generator 'generator'"),
        ("foo/bar", ConfigError, "expected NAME:SEED"),
        ("l_turn:2147483648", ConfigError, "seed must be <= 2147483647, got 2147483648"),
        ("l_turn:" + "9" * 5000, ConfigError, "seed must be <= 2147483647"),
        ("l_turn:+3", ConfigError, "seed '\\+3' is not an integer"),
        ("l_turn:1_0", ConfigError, "seed '1_0' is not an integer"),
    ],
)
def test_parse_errors_name_what_is_wrong(spec: str, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        parse_spec(spec)


def test_parse_options_default_seed_and_no_paths() -> None:
    assert parse_spec("maze", default_seed=5) == WorldSpec("map", "maze", 5)
    assert parse_spec("maze@1", default_seed=5) == WorldSpec("map", "maze", 1)
    assert parse_spec("maze", paths=False) == WorldSpec("map", "maze", 0)
    with pytest.raises(ConfigError, match="world spec 'lab.yaml@2': map paths are not accepted here"):
        parse_spec("lab.yaml@2", paths=False)


@pytest.mark.parametrize("spec", ["l_turn:3", "generator:office:12", "maps/lab.yaml", "/abs/with@sign/lab.yaml@2",
                                  "building_31", "depot@4"])
def test_canonical_text_parses_back(spec: str) -> None:
    parsed = parse_spec(spec)
    assert parse_spec(str(parsed)) == parsed


def test_label_and_map_path() -> None:
    assert parse_spec("generator:office:12").label == "office:12"
    assert parse_spec("maps/lab.yaml@4").label == "lab@4"
    assert parse_spec("maze@1").map_path == shipped_map("maze")
    assert parse_spec("maps/lab.yaml").map_path is not None and parse_spec("l_turn:1").map_path is None


@pytest.mark.parametrize(
    ("fields", "error", "match"),
    [
        (("generator", "mazee", 0), UnknownNameError, "unknown world generator 'mazee'"),
        (("map", "atlantis", 0), UnknownNameError, "unknown shipped map 'atlantis'"),
        (("generator", "l_turn", -1), ConfigError, "seed must be >= 0, got -1"),
        (("generator", "l_turn", True), ConfigError, "world seed must be an integer"),
        (("planet", "l_turn", 0), ConfigError, "world kind must be 'generator' or 'map'"),
    ],
)
def test_a_spec_built_from_fields_passes_the_same_checks(fields: tuple, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        WorldSpec(*fields)


def test_world_entry_is_a_family_or_map_without_seed() -> None:
    assert world_entry("office", 10_004) == WorldSpec("generator", "office", 10_004)
    assert world_entry("maze", 3) == WorldSpec("map", "maze", 3)
    assert world_entry("maps/lab.yaml", 3) == WorldSpec("map", "maps/lab.yaml", 3)
    with pytest.raises(ConfigError, match="without a seed"):
        world_entry("office:3", 0)
    with pytest.raises(UnknownNameError, match="unknown world 'atlantis'; valid: building_31, clutter"):
        world_entry("atlantis", 0)
    with pytest.raises(ConfigError, match="map paths are not accepted here"):
        world_entry("lab.yaml", 0, paths=False)


def test_load_generator_world_matches_generate() -> None:
    a, b = load_world("s_bend:4"), generate("s_bend", 4)
    assert np.array_equal(a.grid.data, b.grid.data) and a.start == b.start and a.source == b.source


def test_load_map_world_by_path_and_name() -> None:
    path = shipped_map("maze")
    by_path, by_name = load_world(f"{path}@1"), load_world("maze@1")
    assert by_path.start == by_name.start and by_path.goal == by_name.goal
    assert by_path.source == f"{path}@1"
    assert load_world(str(path)).source == f"{path}@0"


def test_missing_map_file_is_a_map_error() -> None:
    with pytest.raises(MapFormatError, match="nowhere.yaml"):
        load_world("nowhere.yaml")


# ----------------------------------------------------------------------------- World, check_pose

GRID = OccupancyGrid(np.pad(np.zeros((20, 40), np.int8), 2, constant_values=OCCUPIED), 0.1, Pose2D(1.0, 2.0, 0.0))


def test_check_pose_accepts_a_clear_pose() -> None:
    check_pose(GRID, Pose2D(3.2, 3.2, 0.0), 0.5)


@pytest.mark.parametrize(
    ("pose", "clearance", "message"),
    [
        (Pose2D(1.1, 2.1), 0.1, "start pose (1.10, 2.10) is inside a wall"),
        (Pose2D(-5.0, 2.0), 0.1, "start pose (-5.00, 2.00) is off the map"),
        (Pose2D(1.35, 3.05), 0.3, "start pose (1.35, 3.05) is 0.15 m from the nearest wall or map edge; needs 0.30 m"),
        (Pose2D(3.0, float("nan")), 0.1, "is not finite"),
    ],
)
def test_check_pose_messages(pose: Pose2D, clearance: float, message: str) -> None:
    with pytest.raises(InvalidPoseError) as info:
        check_pose(GRID, pose, clearance)
    assert message in str(info.value)


def test_check_pose_unknown_and_name() -> None:
    data = GRID.data.copy()
    data[10, 10] = UNKNOWN
    with pytest.raises(InvalidPoseError, match=r"goal pose \(2.05, 3.05\) is in unknown space"):
        check_pose(GRID.with_data(data), Pose2D(2.05, 3.05), 0.1, "goal")


def test_world_validates_and_freezes_route() -> None:
    route = np.array([[3.0, 3.0], [4.0, 3.0]])
    w = World("t", GRID, Pose2D(3.0, 3.0), Pose2D(4.0, 3.0), route, "test")
    route[0, 0] = 99.0
    assert w.route[0, 0] == 3.0 and not w.route.flags.writeable
    assert w.route_length_m == pytest.approx(1.0)
    assert (GRID.values_at(w.route) == FREE).all()
    with pytest.raises(ConfigError, match="route"):
        World("t", GRID, Pose2D(3.0, 3.0), Pose2D(4.0, 3.0), np.zeros((1, 2)), "test")
