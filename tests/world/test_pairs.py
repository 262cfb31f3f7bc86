"""Benchmark start/goal pairs (stack/world/pairs.py, `prednav world pairs`), checked with the tests'
own geodesics and clearances (world_checks.py), not the picker's."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from world_checks import cell_of, clearance_cells, geodesic

from stack.cli import main
from stack.core import FREE, OCCUPIED, UNKNOWN, ConfigError, InvalidPoseError, OccupancyGrid, Pose2D
from stack.core.config import PairsConfig
from stack.runtime.missions import parse_experiment
from stack.world.map_io import load_map
from stack.world.pairs import pick_pairs
from stack.world.shipped import shipped_map

CELLS = {"cells": [{"prediction": "none", "v_max": 3.0}]}


@pytest.fixture(scope="module")
def depot() -> OccupancyGrid:
    return load_map(shipped_map("depot"))


def test_pairs_keep_every_promise(depot: OccupancyGrid) -> None:
    c = PairsConfig()
    pairs = pick_pairs(depot, 6, 3, map_name="depot")
    d_m = clearance_cells(depot) * depot.resolution  # to the nearest non-free cell's centre
    mask = d_m >= c.clearance_m
    for p in pairs:
        s, g = cell_of(depot, p.start.x, p.start.y), cell_of(depot, p.goal.x, p.goal.y)
        assert depot.data[s] == FREE and depot.data[g] == FREE
        assert d_m[s] >= c.clearance_m and d_m[g] >= c.clearance_m
        straight = math.hypot(p.goal.x - p.start.x, p.goal.y - p.start.y)
        assert p.straight_m == pytest.approx(straight)
        cells, _ = geodesic(mask, s, g)
        shortest_m = cells * depot.resolution
        # the route is no shorter than the geodesic (within a cell per end) and within the range
        assert p.route_length_m >= shortest_m - 2 * depot.resolution
        assert c.min_geodesic_m <= p.route_length_m <= c.max_geodesic_m
        assert p.route_length_m >= c.min_detour * straight
        assert p.min_clearance_m >= c.clearance_m


def test_deterministic_and_a_prefix(depot: OccupancyGrid) -> None:
    a = pick_pairs(depot, 3, 7, map_name="depot")
    b = pick_pairs(depot, 5, 7, map_name="depot")
    c = pick_pairs(depot, 3, 8, map_name="depot")
    assert [p.to_json() for p in a] == [p.to_json() for p in b[:3]]
    assert [p.index for p in b] == [0, 1, 2, 3, 4]
    assert [p.to_json() for p in a] != [p.to_json() for p in c]


def test_start_faces_along_the_route(depot: OccupancyGrid) -> None:
    for p in pick_pairs(depot, 4, 0, map_name="depot"):
        # a step of 0.3 m along the start heading stays in free space 0.3 m clear (it enters the corridor)
        ahead = (p.start.x + 0.3 * math.cos(p.start.yaw), p.start.y + 0.3 * math.sin(p.start.yaw))
        assert depot.data[cell_of(depot, *ahead)] == FREE


def _room_with_unknown_shortcut() -> OccupancyGrid:
    """A U-shaped corridor (1.6 m wide, 12 m arms) whose inner wall is a band of *unknown* cells:
    through it the ends are 3 m apart; around it, ~26 m."""
    res = 0.05
    h, w = int(8.0 / res), int(14.0 / res)
    data = np.full((h, w), OCCUPIED, np.int8)
    data[int(0.4 / res):int(2.0 / res), int(0.4 / res):int(13.6 / res)] = FREE  # lower arm
    data[int(6.0 / res):int(7.6 / res), int(0.4 / res):int(13.6 / res)] = FREE  # upper arm
    data[int(0.4 / res):int(7.6 / res), int(12.0 / res):int(13.6 / res)] = FREE  # the bend
    data[int(2.0 / res):int(6.0 / res), int(0.4 / res):int(12.0 / res)] = UNKNOWN  # not a wall: unknown
    return OccupancyGrid(data, res, Pose2D(0.0, 0.0, 0.0))


def test_unknown_space_counts_as_occupied() -> None:
    grid = _room_with_unknown_shortcut()
    cfg = PairsConfig(min_geodesic_m=15.0, max_geodesic_m=35.0, min_separation_m=0.5)
    pairs = pick_pairs(grid, 5, 0, map_name="u", config=cfg)
    for p in pairs:
        s, g = cell_of(grid, p.start.x, p.start.y), cell_of(grid, p.goal.x, p.goal.y)
        free_only = clearance_cells(grid) * grid.resolution >= cfg.clearance_m
        cells, path = geodesic(free_only, s, g)
        assert math.isfinite(cells)
        assert all(grid.data[rc] == FREE for rc in path)
        assert p.route_length_m >= 15.0  # through the unknown band it would be far shorter


def test_a_map_with_too_few_routes() -> None:
    grid = _room_with_unknown_shortcut()
    cfg = PairsConfig(min_separation_m=6.0)  # only a few distinct routes fit in one U
    with pytest.raises(InvalidPoseError, match=r"found only \d+ of 50 pairs"):
        pick_pairs(grid, 50, 0, map_name="u", config=cfg)
    some = pick_pairs(grid, 50, 0, map_name="u", config=cfg, allow_fewer=True)
    assert 1 <= len(some) < 50
    narrow = np.full((40, 400), OCCUPIED, np.int8)
    narrow[15:25, :] = FREE  # a 0.5 m slot
    with pytest.raises(InvalidPoseError, match="0.45 m clear"):
        pick_pairs(OccupancyGrid(narrow, 0.05, Pose2D(0, 0, 0)), 1, 0, map_name="slot")


def test_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="min_geodesic_m"):
        PairsConfig(min_geodesic_m=40.0, max_geodesic_m=35.0)
    with pytest.raises(ConfigError, match="min_detour"):
        PairsConfig(min_detour=0.9)


def test_cli_json_and_toml_feed_an_experiment(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["world", "pairs", "--map", "depot", "--n", "3", "--seed", "2", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [p["index"] for p in listed] == [0, 1, 2] and all(p["map"] == "depot" for p in listed)
    assert main(["world", "pairs", "--map", "depot", "--n", "3", "--seed", "2", "--toml"]) == 0
    import tomllib

    table = tomllib.loads(capsys.readouterr().out)
    spec = parse_experiment({"name": "b", **table, **CELLS})
    assert spec.trials == 3  # one trial per pair unless `trials` says otherwise
    for i, p in enumerate(listed):
        trial = spec.trial(spec.cells[0], i)
        assert trial.world.map == "depot"
        assert list(trial.world.start or ()) == p["start"] and list(trial.world.goal or ()) == p["goal"]


def test_experiment_pairs_are_checked() -> None:
    pair = {"map": "depot", "start": [1.0, 1.0, 0.0], "goal": [5.0, 5.0]}
    with pytest.raises(ConfigError, match="one of them"):
        parse_experiment({"worlds": ["l_turn"], "pairs": [pair], **CELLS})
    with pytest.raises(ConfigError, match="pairs\\[0\\]"):
        parse_experiment({"pairs": [{"map": "depot"}], **CELLS})
    with pytest.raises(ConfigError, match="pairs\\[1\\].*start"):
        parse_experiment({"pairs": [pair, {"map": "depot", "start": [1.0, 2.0], "goal": [3.0, 4.0]}], **CELLS})
    assert parse_experiment({"pairs": [pair, pair], "trials": 5, **CELLS}).trials == 5


@pytest.mark.parametrize("mission", ["buildings", "buildings_test"])
def test_shipped_benchmarks_parse(mission: str) -> None:
    from stack.runtime.missions import MISSIONS_DIR, load_experiment

    spec = load_experiment(MISSIONS_DIR / f"{mission}.toml")
    assert spec.trials == len(spec.pairs) >= (100 if mission == "buildings" else 30)
    # the development cells are deterministic; the test set reports measured latency beside them
    assert {c.latency for c in spec.cells} == ({"budget"} if mission == "buildings" else {"budget", "measured"})
