"""A fixed-size local window of the clearance field, the DT's obstacle parameter (Sec. IV-B-2).

The direct transcription is built once with a parametric ``casadi.interpolant`` over a
``cells x cells`` index grid; each cycle this module fills the values. The window is world-aligned
and square, centred on the start and the horizon point (not on the guess, so that a warm start
cannot change the answer), and samples the field every ``stride`` cells, the smallest stride that
makes the window cover those points plus a margin. A distance field is 1-Lipschitz and nearly
linear near obstacles, so bilinear interpolation on a coarser stride errs by at most ~h^2/(8 d)
(h the sample spacing, d the distance to a point obstacle): 8 mm at h = 0.15 m, d = 0.35 m; the
DT raises its clearance bound by that much. Cells off the field read 0 (an obstacle), as
``DistanceField.at`` does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stack.control.offset_kernel import signed_offsets
from stack.core import ConfigError, DistanceField


@dataclass(frozen=True, slots=True)
class ClearanceWindow:
    """Samples of a DistanceField on a square world-aligned grid."""

    values_m: NDArray[np.float64]  # (cells, cells) distance [m]; [j, i] is at origin + h * (i, j)
    origin_xy: NDArray[np.float64]  # (2,) world xy of sample [0, 0] [m]
    spacing_m: float  # sample spacing h [m]

    @property
    def cells(self) -> int:
        return int(self.values_m.shape[0])

    @property
    def upper_xy(self) -> NDArray[np.float64]:
        """(2,) world xy of the last sample [m]."""
        return self.origin_xy + self.spacing_m * (self.cells - 1)

    def as_parameter(self) -> NDArray[np.float64]:
        """(cells^2,) values in the interpolant's order (first grid dimension fastest)."""
        return self.values_m.ravel(order="C")


def extract_window(field: DistanceField, points_xy: NDArray[np.float64], cells: int,
                   margin_m: float) -> ClearanceWindow:
    """The window of ``cells`` x ``cells`` samples that covers (M, 2) world points + margin."""
    pts = np.atleast_2d(np.asarray(points_xy, dtype=np.float64))
    if pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise ConfigError(f"extract_window: points must be finite (M, 2), got shape {pts.shape}")
    lo, hi = pts.min(axis=0) - margin_m, pts.max(axis=0) + margin_m
    span = float(np.max(hi - lo))
    res = field.resolution
    stride = max(1, math.ceil(span / ((cells - 1) * res)))
    h = stride * res
    centre = 0.5 * (lo + hi)
    if field.origin.yaw == 0.0:
        return _sliced(field, centre, cells, stride)
    origin = centre - 0.5 * h * (cells - 1)
    axis = np.arange(cells) * h
    gx, gy = np.meshgrid(origin[0] + axis, origin[1] + axis)
    values = field.at(np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(cells, cells)
    return ClearanceWindow(values, origin, h)


def _sliced(field: DistanceField, centre: NDArray[np.float64], cells: int,
            stride: int) -> ClearanceWindow:
    """Window on the field's own cell centres (world-aligned field): a strided slice, no resampling."""
    res = field.resolution
    o = np.array([field.origin.x, field.origin.y])
    # Index of the cell centre nearest the window's first sample.
    c0 = np.rint((centre - o) / res - 0.5 - 0.5 * stride * (cells - 1)).astype(np.intp)
    h_rows, w_cols = field.distance_m.shape
    cols = c0[0] + stride * np.arange(cells)
    rows = c0[1] + stride * np.arange(cells)
    values = np.zeros((cells, cells))
    ci = (cols >= 0) & (cols < w_cols)
    ri = (rows >= 0) & (rows < h_rows)
    values[np.ix_(ri, ci)] = field.distance_m[np.ix_(rows[ri], cols[ci])]
    origin = o + (c0 + 0.5) * res
    return ClearanceWindow(values, origin, stride * res)


def path_offset_values(path_xy: NDArray[np.float64], window: ClearanceWindow, cap_m: float) -> NDArray[np.float64]:
    """The signed offset of each window sample from the polyline ``path_xy``, clipped to
    [-cap, cap] [m] (left of the path positive), in the interpolant's order: the DT's
    path-offset term (TranscriptionConfig.path_weight) squares it.

    Signed, not the distance itself: the square of a bilinear interpolant has the Gauss-Newton
    curvature 2 grad grad^T, whereas an interpolated squared distance is piecewise linear, has no
    curvature for the solver, and ran most solves into the iteration limit. The polyline is
    resampled every window spacing h (chord error ~h^2 kappa / 8, under 3 mm on a smoothed path)
    and each sample takes its nearest segment (control/offset_kernel.py, compiled). Clipped, so
    that far from the path (a detour around a newly seen obstacle) the term is flat and leaves the
    answer to the clearance.
    """
    pts = np.asarray(path_xy, dtype=np.float64)
    cells, h = window.cells, window.spacing_m
    if len(pts) < 2:
        return np.zeros(cells * cells)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0.0:
        return np.zeros(cells * cells)
    even = np.linspace(0.0, s[-1], max(2, math.ceil(s[-1] / h) + 1))
    pts = np.stack([np.interp(even, s, pts[:, 0]), np.interp(even, s, pts[:, 1])], axis=1)
    # Extended straight past both ends across the window: else the nearest point ahead of the
    # horizon point is the end itself, and the side flips across the tangent line exactly where
    # the last knot lies.
    ext = 2.0 * h * cells
    d0, d1 = pts[1] - pts[0], pts[-1] - pts[-2]
    pts = np.vstack([pts[0] - ext * d0 / np.linalg.norm(d0), pts, pts[-1] + ext * d1 / np.linalg.norm(d1)])
    a, ab = pts[:-1], np.diff(pts, axis=0)  # (M, 2) segments
    axis = np.arange(cells) * h
    gx, gy = np.meshgrid(window.origin_xy[0] + axis, window.origin_xy[1] + axis)  # [j, i] as values_m
    return signed_offsets(gx.ravel(), gy.ravel(), np.ascontiguousarray(a), np.ascontiguousarray(ab), float(cap_m))
