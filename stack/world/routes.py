"""Geodesic routes over an occupancy grid: clearance, connectivity, shortest paths, smoothing.

A route is a reference centreline for a world, not the planner's path. Cells are passable when
free; a disc of radius ``clearance_m`` must fit around every route point, i.e. the route lives in
the free space eroded by that radius (the configuration space of a round robot). Among those
cells, Dijkstra over the 8-connected cell graph minimises

    J = sum_edges  |step| * (c(a) + c(b)) / 2,    c = 1 + w (1 - min(d, d_cap) / d_cap)

with d the clearance of a cell, so the route keeps to the middle of corridors up to 2 d_cap wide
(a cost-weighted geodesic, cf. the "centre line" cost of Dijkstra-based global planners). The
8-connected cell path is then smoothed by a moving average, pulled back wherever smoothing would
cut a corner, and resampled by arc length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import csgraph

from stack.core import FREE, InvalidPoseError, OccupancyGrid
from stack.core.config import WorldConfig

_STEPS = ((0, 1), (1, 0), (1, 1), (1, -1))  # (drow, dcol); the other four are their reverses


def clearance_field(grid: OccupancyGrid) -> NDArray[np.float64]:
    """(H, W) distance from each cell centre to the nearest non-free cell or the map edge [m].

    Measured to the blocking cell's boundary (centre distance minus half a cell), 0 on blocked cells.
    """
    free = np.pad(grid.data == FREE, 1, constant_values=False)
    d = ndimage.distance_transform_edt(free)[1:-1, 1:-1]
    return np.where(d > 0, (d - 0.5) * grid.resolution, 0.0)


@dataclass(frozen=True, slots=True)
class CellGraph:
    """The 8-connected graph over the cells of a mask, edge weight |step| (c(a) + c(b)) / 2 [m].

    Built once per map and region, it serves any number of sources (``GeodesicTree.on``): on a
    building map of ~2 M cells building it costs more than one Dijkstra.
    """

    graph: sp.csr_matrix  # (n, n) symmetric edge weights [m]
    index: NDArray[np.int64]  # (H, W) node of each cell, -1 outside the mask
    cells: NDArray[np.intp]  # (n,) flat cell index of each node
    shape: tuple[int, int]

    @staticmethod
    def build(mask: NDArray[np.bool_], cell_cost: NDArray[np.float64], resolution: float) -> CellGraph:
        index = np.full(mask.shape, -1, dtype=np.int64)
        cells = np.flatnonzero(mask)
        index.flat[cells] = np.arange(len(cells))
        rows, cols, weights = [], [], []
        h, w = mask.shape
        for dr, dc in _STEPS:
            r0, r1 = max(0, -dr), h - max(0, dr)
            c0, c1 = max(0, -dc), w - max(0, dc)
            a = index[r0:r1, c0:c1]
            b = index[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
            ok = (a >= 0) & (b >= 0)
            ca = cell_cost[r0:r1, c0:c1][ok]
            cb = cell_cost[r0 + dr:r1 + dr, c0 + dc:c1 + dc][ok]
            rows.append(a[ok])
            cols.append(b[ok])
            weights.append(math.hypot(dr, dc) * resolution * 0.5 * (ca + cb))
        n = len(cells)
        graph = sp.csr_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        )
        return CellGraph(graph, index, cells, (int(h), int(w)))


class GeodesicTree:
    """Single-source cost-weighted shortest paths over the cells of ``mask`` (8-connected)."""

    def __init__(self, mask: NDArray[np.bool_], cell_cost: NDArray[np.float64], resolution: float,
                 source_rc: tuple[int, int]) -> None:
        self._solve(CellGraph.build(mask, cell_cost, resolution), source_rc, resolution)

    @classmethod
    def on(cls, graph: CellGraph, source_rc: tuple[int, int], resolution: float) -> GeodesicTree:
        """The tree from ``source_rc`` over a graph built once (many sources on one map)."""
        tree = cls.__new__(cls)
        tree._solve(graph, source_rc, resolution)
        return tree

    def _solve(self, g: CellGraph, source_rc: tuple[int, int], resolution: float) -> None:
        src = int(g.index[source_rc])
        if src < 0:
            raise InvalidPoseError(f"source cell {source_rc} is not in the passable region")
        self.shape = g.shape
        self.resolution = resolution
        dist, pred = csgraph.dijkstra(g.graph, directed=False, indices=src, return_predecessors=True)
        self._cells = g.cells
        self._index = g.index
        self._pred = pred
        self.cost = np.full(g.shape, np.inf)
        self.cost.flat[g.cells] = dist  # cost-to-come of every cell (inf where unreachable) [m]

    def path_to(self, target_rc: tuple[int, int]) -> NDArray[np.intp] | None:
        """(K, 2) (row, col) cells from the source to ``target_rc``, or None if unreachable."""
        node = int(self._index[target_rc])
        if node < 0 or not math.isfinite(self.cost[target_rc]):
            return None
        chain = [node]
        while self._pred[chain[-1]] >= 0:
            chain.append(int(self._pred[chain[-1]]))
        flat = self._cells[np.array(chain[::-1])]
        return np.stack(np.unravel_index(flat, self.shape), axis=1)


def centre_cost(clearance: NDArray[np.float64], cap_m: float, weight: float) -> NDArray[np.float64]:
    """Per-cell cost 1 + weight (1 - min(d, cap) / cap): cheapest where clearance >= cap_m."""
    return 1.0 + weight * (1.0 - np.minimum(clearance, cap_m) / cap_m)


def smooth_route(points: NDArray[np.float64], grid: OccupancyGrid, clearance: NDArray[np.float64],
                 clearance_m: float, window_m: float, spacing_m: float) -> NDArray[np.float64]:
    """Smooth an (N, 2) cell-centre polyline [m] and resample it every ``spacing_m``.

    A moving average of width ``window_m`` rounds the staircase; points where that would leave
    less than ``clearance_m`` fall back to the raw polyline. Endpoints are kept.
    """
    dense = resample(points, min(spacing_m, grid.resolution))
    k = max(1, int(round(window_m / min(spacing_m, grid.resolution))))
    if len(dense) > 2 * k + 1:
        pad = np.concatenate([np.repeat(dense[:1], k, 0), dense, np.repeat(dense[-1:], k, 0)])
        kernel = np.ones(2 * k + 1) / (2 * k + 1)
        smooth = np.stack([np.convolve(pad[:, i], kernel, mode="valid") for i in (0, 1)], axis=1)
        for _ in range(4):
            bad = clearance_at(grid, clearance, smooth) < clearance_m
            if not bad.any():
                break
            bad = ndimage.binary_dilation(bad, iterations=k)
            smooth[bad] = 0.5 * (smooth[bad] + dense[bad])
        bad = clearance_at(grid, clearance, smooth) < clearance_m
        smooth[bad] = dense[bad]
        smooth[0], smooth[-1] = dense[0], dense[-1]
        dense = smooth
    return resample(dense, spacing_m)


def clearance_at(grid: OccupancyGrid, clearance: NDArray[np.float64],
                 xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Clearance [m] of the cells under (N, 2) world points; 0 off the map."""
    rows, cols = grid.world_to_cell(xy)
    inside = grid.in_bounds(rows, cols)
    out = np.zeros(len(rows))
    out[inside] = clearance[rows[inside], cols[inside]]
    return out


def resample(points: NDArray[np.float64], spacing_m: float) -> NDArray[np.float64]:
    """(N, 2) polyline resampled at even arc-length steps of about ``spacing_m`` (ends kept)."""
    pts = np.asarray(points, dtype=np.float64)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-9])
    pts, s = pts[keep], np.concatenate([[0.0], np.cumsum(seg[seg > 1e-9])])
    if len(pts) < 2:
        return pts
    n = max(2, int(math.ceil(s[-1] / spacing_m)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])], axis=1)


def path_length(points: NDArray[np.float64]) -> float:
    """Length of an (N, 2) polyline [m]."""
    return float(np.hypot(*np.diff(points, axis=0).T).sum()) if len(points) > 1 else 0.0


def headings(points: NDArray[np.float64], chord_m: float = 1.0) -> NDArray[np.float64]:
    """Unwrapped heading [rad] of chords of length ~``chord_m`` along an evenly spaced polyline."""
    step = max(path_length(points) / max(len(points) - 1, 1), 1e-9)
    k = max(1, int(round(chord_m / step)))
    if len(points) <= k:
        k = len(points) - 1
    d = points[k:] - points[:-k]
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def total_turn_rad(points: NDArray[np.float64], chord_m: float = 1.0) -> float:
    """The range of the route's unwrapped heading [rad]: how far it turns between any two points."""
    h = headings(points, chord_m)
    return float(h.max() - h.min()) if len(h) else 0.0


def start_heading(route: NDArray[np.float64], ahead_m: float = 1.0) -> float:
    """Heading [rad] from the route's first point to its point ``ahead_m`` further on."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))])
    i = min(int(np.searchsorted(s, ahead_m)), len(route) - 1)
    d = route[i] - route[0]
    return math.atan2(d[1], d[0])


def route_between(grid: OccupancyGrid, start_xy: NDArray[np.float64], goal_xy: NDArray[np.float64],
                  config: WorldConfig,
                  clearance: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """(M, 2) smoothed centreline [m] from start to goal keeping ``config.clearance_m`` to walls.

    Raises InvalidPoseError when an end lacks the clearance or no such route exists.
    """
    clr = clearance_field(grid) if clearance is None else clearance
    ok = clr >= config.clearance_m
    ends = np.array([start_xy, goal_xy], dtype=np.float64)
    rows, cols = grid.world_to_cell(ends)
    for name, r, c, p in zip(("start", "goal"), rows, cols, ends, strict=True):
        if not (grid.in_bounds(np.array([r]), np.array([c]))[0] and ok[r, c]):
            raise InvalidPoseError(
                f"{name} ({p[0]:.2f}, {p[1]:.2f}) is not {config.clearance_m:.2f} m clear of walls")
    cost = centre_cost(clr, config.route_centre_cap_m, config.route_centre_weight)
    tree = GeodesicTree(ok, cost, grid.resolution, (int(rows[0]), int(cols[0])))
    cells = tree.path_to((int(rows[1]), int(cols[1])))
    if cells is None:
        raise InvalidPoseError(
            f"no route {config.clearance_m:.2f} m clear of walls from start ({ends[0, 0]:.2f}, "
            f"{ends[0, 1]:.2f}) to goal ({ends[1, 0]:.2f}, {ends[1, 1]:.2f})")
    return route_from_cells(grid, cells, ends[0], ends[1], clr, config)


def route_from_cells(grid: OccupancyGrid, cells: NDArray[np.intp], start_xy: NDArray[np.float64],
                     goal_xy: NDArray[np.float64], clearance: NDArray[np.float64],
                     config: WorldConfig) -> NDArray[np.float64]:
    """Smooth a (K, 2) (row, col) cell path into an (M, 2) route that starts and ends exactly."""
    pts = grid.cell_to_world(cells[:, 0], cells[:, 1])
    pts = np.concatenate([np.asarray(start_xy, dtype=np.float64)[None], pts[1:-1],
                          np.asarray(goal_xy, dtype=np.float64)[None]])
    return smooth_route(pts, grid, clearance, config.clearance_m, config.route_smoothing_m,
                        config.route_spacing_m)
