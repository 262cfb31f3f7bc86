"""G2CBS: G2-continuous cubic Bezier spiral path smoothing (Sec. IV-B-2).

Yang & Sukkarieh, "An analytical continuous-curvature path-smoothing algorithm", IEEE T-RO
26(3), 2010. Each corner W1-W2-W3 of the pruned polyline, with heading change 2 beta, is
replaced by two mirror-symmetric cubic Bezier spirals B0..B3 and E0..E3 (B0, E0 on the legs at
distance d from W2, u1 and u2 the unit vectors from W2 towards W1 and W3)::

    c2 = 2/5 (sqrt 6 - 1)   c1 = 7.2364   c3 = (c2 + 4) / (c1 + 6)   c4 = 1.1228
    h = c3 d    g = c2 c3 d    k = 6 c3 cos(beta) d / (c2 + 4)
    B1 = B0 - g u1   B2 = B1 - h u1   E1 = E0 - g u2   E2 = E1 - h u2
    B3 = B2 + k ud   E3 = E2 - k ud   ud = (E2 - B2) / |E2 - B2|

B0, B1, B2 are collinear with the leg, so the curvature is 0 where the curve leaves the line; it
grows monotonically to kappa_max = c4 sin(beta) / (d cos^2 beta) at the joint B3 = E3, where the
mirror symmetry makes tangent and curvature continuous. Hence d = c4 sin(beta) /
(kappa_max cos^2 beta) meets the curvature bound. Deviation from the paper: k is taken as
|E2 - B2| / 2, so that B3 and E3 coincide exactly (the paper's rounded c1 leaves a gap of
2e-4 d); the curvature changes by less than 0.02 %.

Neighbouring corners share a leg: when d_i + d_(i+1) exceeds it, both shrink in proportion
(the end legs may be used whole), and the curvature then exceeds the bound
(``curvature_bound_met`` is False). The curve cuts inside each corner (by 0.32 d at 90 deg),
which is where the obstacle the pruned path wraps around lies. When a corner's spirals break the
clearance, its vertex is pushed out along the outer bisector by the shortfall (if the new legs
are clear), else its d shrinks; a corner that still fails after ``MAX_PASSES`` is left sharp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stack.core.config import SmoothingConfig
from stack.planning.clearance import ClearanceChecker

C2 = 0.4 * (math.sqrt(6.0) - 1.0)
C1 = 7.2364
C3 = (C2 + 4.0) / (C1 + 6.0)
C4 = 1.1228
MIN_TURN_RAD = 1e-3  # corners turning less than this are treated as straight
MAX_PASSES = 8  # clearance repair passes
MAX_PUSHES = 3  # vertex pushes per corner before its d shrinks
SHRINK = 0.6  # d factor per failed repair
TABLE = 65  # parameter samples per spiral for its arc-length table


def corner_distance(beta: float, kappa_max: float) -> float:
    """d [m] for which a corner of half heading change ``beta`` [rad] peaks at ``kappa_max``."""
    return C4 * math.sin(beta) / (kappa_max * math.cos(beta) ** 2)


def corner_spirals(w1: NDArray[np.float64], w2: NDArray[np.float64], w3: NDArray[np.float64],
                   d: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Control points (4, 2) of the entering spiral B0..B3 and the leaving one E3..E0.

    The second is returned in travel order (E3, E2, E1, E0), so both run forward along the path.
    """
    u1 = (w1 - w2) / np.linalg.norm(w1 - w2)
    u2 = (w3 - w2) / np.linalg.norm(w3 - w2)
    b0, e0 = w2 + d * u1, w2 + d * u2
    b1, e1 = b0 - C2 * C3 * d * u1, e0 - C2 * C3 * d * u2
    b2, e2 = b1 - C3 * d * u1, e1 - C3 * d * u2
    joint = 0.5 * (b2 + e2)
    return np.array([b0, b1, b2, joint]), np.array([joint, e2, e1, e0])


def bezier(P: NDArray[np.float64], t: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Point, first and second derivative (each (M, 2)) of cubic Bezier P (4, 2) at t (M,)."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    u = 1.0 - t
    p = u**3 * P[0] + 3 * u**2 * t * P[1] + 3 * u * t**2 * P[2] + t**3 * P[3]
    d1 = 3 * (u**2 * (P[1] - P[0]) + 2 * u * t * (P[2] - P[1]) + t**2 * (P[3] - P[2]))
    d2 = 6 * (u * (P[2] - 2 * P[1] + P[0]) + t * (P[3] - 2 * P[2] + P[1]))
    return p, d1, d2


def bezier_curvature(d1: NDArray[np.float64], d2: NDArray[np.float64]) -> NDArray[np.float64]:
    """Signed curvature (y'' x' - x'' y') / (x'^2 + y'^2)^(3/2) [1/m] from (M, 2) derivatives."""
    return (d2[:, 1] * d1[:, 0] - d2[:, 0] * d1[:, 1]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3


@dataclass(frozen=True, slots=True)
class SmoothedPath:
    """The G2CBS curve, sampled every ``sample_step_m`` of arc length."""

    xy: NDArray[np.float64]  # (N, 2) samples, world frame [m]
    s: NDArray[np.float64]  # (N,) arc length [m]
    kappa: NDArray[np.float64]  # (N,) signed curvature from the analytic derivatives [1/m]
    heading: NDArray[np.float64]  # (N,) tangent heading [rad]
    vertices: NDArray[np.float64]  # (M, 2) polyline smoothed (pruned path after any pushes) [m]
    corner_d: NDArray[np.float64]  # (M - 2,) d used at each interior vertex [m] (0: straight/sharp)
    joints_s: NDArray[np.float64]  # (P,) arc length of every piece boundary [m]
    curvature_bound_met: bool  # |kappa| <= max_curvature everywhere (up to 0.1 %)
    clear: bool  # every sample keeps the checker's clearance (True when no checker)
    sharp_corners: int  # corners left unsmoothed because no clear spiral was found


@dataclass(frozen=True, slots=True)
class _Piece:
    kind: str  # "line" or "bezier"
    P: NDArray[np.float64]  # (2, 2) line ends or (4, 2) control points
    corner: int  # interior vertex index it belongs to (-1 for lines)
    length: float
    table_t: NDArray[np.float64] | None = None  # (TABLE,) parameters
    table_s: NDArray[np.float64] | None = None  # (TABLE,) arc length at those parameters


def _spiral_piece(P: NDArray[np.float64], corner: int) -> _Piece:
    t = np.linspace(0.0, 1.0, TABLE)
    _, d1, _ = bezier(P, t)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    return _Piece("bezier", P, corner, float(s[-1]), t, s)


def _allocate(vertices: NDArray[np.float64], kappa_max: float,
              scale: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """d per interior vertex after sharing legs between corners, and the d each corner needs
    for the curvature bound (0 for straight corners)."""
    seg = np.hypot(*np.diff(vertices, axis=0).T)
    n = len(vertices) - 2
    need = np.zeros(n)
    for i in range(n):
        a = vertices[i] - vertices[i + 1]
        b = vertices[i + 2] - vertices[i + 1]
        cos_int = float(np.dot(a, b) / (seg[i] * seg[i + 1]))
        beta = 0.5 * (math.pi - math.acos(min(max(cos_int, -1.0), 1.0)))
        if 2.0 * beta > MIN_TURN_RAD:
            need[i] = corner_distance(beta, kappa_max)
    want = need * scale
    got = want.copy()
    for i in range(n):
        if want[i] == 0.0:
            continue
        before = want[i - 1] if i > 0 else 0.0
        after = want[i + 1] if i < n - 1 else 0.0
        got[i] = min(want[i], seg[i] * want[i] / (want[i] + before),
                     seg[i + 1] * want[i] / (want[i] + after))
    return got, need


def _pieces(vertices: NDArray[np.float64], d: NDArray[np.float64]) -> list[_Piece]:
    pieces: list[_Piece] = []
    p = vertices[0]
    for i, di in enumerate(d):
        if di <= 0.0:
            continue
        b, e = corner_spirals(vertices[i], vertices[i + 1], vertices[i + 2], float(di))
        if np.hypot(*(b[0] - p)) > 1e-9:
            pieces.append(_Piece("line", np.array([p, b[0]]), -1, float(np.hypot(*(b[0] - p)))))
        pieces += [_spiral_piece(b, i), _spiral_piece(e, i)]
        p = e[3]
    if np.hypot(*(vertices[-1] - p)) > 1e-9 or not pieces:
        pieces.append(_Piece("line", np.array([p, vertices[-1]]), -1, float(np.hypot(*(vertices[-1] - p)))))
    return pieces


def _sample(pieces: list[_Piece], step: float) -> tuple[NDArray[np.float64], ...]:
    """Dense samples: xy, s, kappa, heading, owning corner per sample, piece boundaries."""
    lengths = np.array([pc.length for pc in pieces])
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(starts[-1])
    n = max(int(math.ceil(total / step)), 1)
    s = np.linspace(0.0, total, n + 1)
    owner = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(pieces) - 1)
    xy = np.empty((len(s), 2))
    kappa = np.zeros(len(s))
    heading = np.empty(len(s))
    corner = np.full(len(s), -1)
    for k, pc in enumerate(pieces):
        m = owner == k
        if not m.any():
            continue
        local = s[m] - starts[k]
        if pc.kind == "line":
            direction = (pc.P[1] - pc.P[0]) / max(pc.length, 1e-12)
            xy[m] = pc.P[0] + local[:, None] * direction
            heading[m] = math.atan2(direction[1], direction[0])
        else:
            if pc.table_s is None or pc.table_t is None:
                raise RuntimeError(f"G2CBS: Bezier piece {k} has no arc-length table")  # a bug
            t = np.interp(local, pc.table_s, pc.table_t)
            p, d1, d2 = bezier(pc.P, t)
            xy[m] = p
            kappa[m] = bezier_curvature(d1, d2)
            heading[m] = np.arctan2(d1[:, 1], d1[:, 0])
            corner[m] = pc.corner
    return xy, s, kappa, heading, corner, starts


def smooth(polyline: NDArray[np.float64], config: SmoothingConfig,
           checker: ClearanceChecker | None = None) -> SmoothedPath:
    """Smooth a (M, 2) pruned polyline [m] with G2CBS and sample it densely."""
    vertices = np.array(polyline, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 2 or len(vertices) < 2:
        raise ValueError(f"smooth: polyline must be (M>=2, 2), got {vertices.shape}")
    keep = np.ones(len(vertices), dtype=bool)
    keep[1:] = np.hypot(*np.diff(vertices, axis=0).T) > 1e-9
    vertices = vertices[keep]
    if len(vertices) < 2:
        raise ValueError("smooth: polyline has fewer than two distinct vertices")
    n_corners = len(vertices) - 2
    scale = np.ones(n_corners)
    pushes = np.zeros(n_corners, dtype=int)
    sharp = np.zeros(n_corners, dtype=bool)
    for attempt in range(MAX_PASSES + 1):
        d, need = _allocate(vertices, config.max_curvature, scale)
        d[sharp] = 0.0
        pieces = _pieces(vertices, d)
        xy, s, kappa, heading, corner, starts = _sample(pieces, config.sample_step_m)
        if checker is None:
            break
        clearance = checker.clearance_many(xy)
        bad = ~checker.valid_many(xy) & (corner >= 0)
        if not bad.any():
            break
        for c in np.unique(corner[bad]):
            if attempt == MAX_PASSES:
                sharp[c] = True
                continue
            shortfall = checker.radius_m - float(clearance[bad & (corner == c)].min())
            moved = _push(vertices, int(c), shortfall + checker.step_m, checker)
            if pushes[c] < MAX_PUSHES and moved is not None:
                vertices[c + 1] = moved
                pushes[c] += 1
            else:
                scale[c] *= SHRINK
    else:  # the last pass made corners sharp; rebuild without them
        d, need = _allocate(vertices, config.max_curvature, scale)
        d[sharp] = 0.0
        pieces = _pieces(vertices, d)
        xy, s, kappa, heading, corner, starts = _sample(pieces, config.sample_step_m)
    clear = checker is None or bool(checker.valid_many(xy).all())
    bound_met = not sharp.any() and bool(np.all(d >= need * (1.0 - 1e-9)))
    return SmoothedPath(xy, s, kappa, heading, vertices, d, starts[1:-1], bound_met, clear,
                        int(sharp.sum()))


def _push(vertices: NDArray[np.float64], c: int, amount: float,
          checker: ClearanceChecker) -> NDArray[np.float64] | None:
    """Interior vertex c + 1 moved ``amount`` [m] along its outer bisector, if its legs stay clear."""
    w1, w2, w3 = vertices[c], vertices[c + 1], vertices[c + 2]
    inner = (w1 - w2) / np.linalg.norm(w1 - w2) + (w3 - w2) / np.linalg.norm(w3 - w2)
    norm = float(np.hypot(*inner))
    if norm < 1e-9:
        return None
    moved = w2 - amount * inner / norm
    if checker.segment_valid(w1, moved) and checker.segment_valid(moved, w3):
        return moved
    return None
