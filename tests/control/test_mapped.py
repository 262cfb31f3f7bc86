"""Where a path runs through mapped space (control/mapped.py): unknown cells in sight count,
unknown cells behind a wall do not."""

from __future__ import annotations

import numpy as np

from stack.control.mapped import first_unmapped, mapped_until
from stack.core import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, Path

_ROW = 50  # the points run along this row, 0.05 m cells


def _points() -> np.ndarray:
    xs = np.arange(1.0, 9.0, 0.1)
    return np.stack([xs, np.full_like(xs, (_ROW + 0.5) * 0.05)], axis=1)


def _walled(wall_row: int) -> np.ndarray:
    data = np.full((120, 200), FREE, dtype=np.int8)
    data[wall_row, :] = OCCUPIED
    data[wall_row + 1:, :] = UNKNOWN
    return data


def test_unknown_space_behind_a_seen_wall_does_not_count() -> None:
    assert first_unmapped(OccupancyGrid(_walled(_ROW + 5), 0.05), _points(), 0.5) is None


def test_a_gap_in_the_wall_lets_the_unknown_space_behind_it_count() -> None:
    data = _walled(_ROW + 5)
    data[_ROW + 5, 100:104] = FREE  # a 0.2 m gap at x = 5.0 .. 5.2 m
    i = first_unmapped(OccupancyGrid(data, 0.05), _points(), 0.5)
    assert i is not None
    x = _points()[i, 0]
    assert 4.5 <= x <= 5.0  # seen through the gap from before it, within the 0.5 m radius


def test_unknown_space_in_the_open_counts_within_the_radius_only() -> None:
    data = np.full((120, 200), FREE, dtype=np.int8)
    data[:, 150:] = UNKNOWN  # from x = 7.5 m
    i = first_unmapped(OccupancyGrid(data, 0.05), _points(), 0.5)
    assert i is not None and abs(_points()[i, 0] - 7.0) < 0.06
    j = first_unmapped(OccupancyGrid(data, 0.05), _points(), 0.3)
    assert j is not None and abs(_points()[j, 0] - 7.2) < 0.06


def test_points_whose_disc_leaves_the_grid_are_unmapped() -> None:
    data = np.full((120, 200), FREE, dtype=np.int8)
    pts = np.array([[5.0, 2.5], [9.9, 2.5]])
    assert first_unmapped(OccupancyGrid(data, 0.05), pts, 0.5) == 1


def test_mapped_until_gives_the_arc_length_where_the_path_leaves_mapped_space() -> None:
    data = np.full((120, 200), FREE, dtype=np.int8)
    data[:, 150:] = UNKNOWN
    pts = _points()
    s = pts[:, 0] - 1.0
    path = Path(pts, s, np.zeros(len(s)), np.full(len(s), 2.0), s / 2.0)
    grid = OccupancyGrid(data, 0.05)
    seen = mapped_until(grid, path, 0.0, float(s[-1]), 0.5)
    assert seen is not None and abs(seen - 6.0) < 0.11
    assert mapped_until(grid, path, 0.0, 5.0, 0.5) is None


def _first_unmapped_numpy(grid: OccupancyGrid, xy: np.ndarray, radius_m: float) -> int | None:
    """The vectorised form the compiled loop replaced (every point's disc at once): the reference."""
    from stack.control.mapped import _disc

    k = int(np.ceil(radius_m / grid.resolution))
    dr, dc, rays = _disc(k)
    rows, cols = grid.world_to_cell(xy)
    h, w = grid.data.shape
    inside = (rows >= k) & (rows < h - k) & (cols >= k) & (cols < w - k)
    bad = ~inside
    ri, ci = rows[inside], cols[inside]
    values = grid.data[ri[:, None] + dr[None, :], ci[:, None] + dc[None, :]]
    point, cell = np.nonzero(values == UNKNOWN)
    if len(point):
        occupied = np.concatenate([values == OCCUPIED, np.zeros((len(ri), 1), dtype=bool)], axis=1)
        blocked = occupied[point[:, None], rays[cell]].any(axis=1)
        seen = np.zeros(len(ri), dtype=bool)
        seen[point[~blocked]] = True
        bad[np.flatnonzero(inside)[seen]] = True
    hits = np.flatnonzero(bad)
    return int(hits[0]) if len(hits) else None


def test_the_compiled_test_finds_the_point_the_vectorised_one_does() -> None:
    rng = np.random.default_rng(0)
    found = 0
    for trial in range(60):
        data = np.full((80, 120), FREE, dtype=np.int8)
        for _ in range(rng.integers(0, 12)):  # wall stubs, and unknown patches some behind them
            r, c = rng.integers(0, 80), rng.integers(0, 120)
            data[r:r + rng.integers(1, 4), c:c + rng.integers(1, 30)] = OCCUPIED
        for _ in range(rng.integers(0, 3)):
            r, c = rng.integers(0, 80), rng.integers(0, 120)
            data[r:r + rng.integers(1, 6), c:c + rng.integers(1, 6)] = UNKNOWN
        grid = OccupancyGrid(data, 0.05)
        margin = -0.2 if trial % 10 == 0 else 0.55  # every tenth: points off the grid too
        xy = rng.uniform([margin, margin], [6.0 - margin, 4.0 - margin], size=(20, 2))
        radius = float(rng.choice([0.2, 0.35, 0.5]))
        expected = _first_unmapped_numpy(grid, xy, radius)
        assert first_unmapped(grid, xy, radius) == expected, trial
        found += expected is not None
    assert 10 < found < 60  # both answers occur
