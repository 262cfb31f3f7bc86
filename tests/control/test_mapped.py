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
