"""Shortcut pruning of a raw RRT path by line of sight on the clearance field (Sec. IV-B-2).

Greedy "farthest visible vertex": from the current anchor, the last vertex of the raw path that
the anchor sees with the full clearance (``ClearanceChecker.segment_valid``) becomes the next
anchor. The result keeps the raw path's first and last vertices, every segment of it keeps the
clearance the raw path had, and it is never longer than the raw path (triangle inequality).
Chosen over OMPL's ``PathSimplifier``, measured on the 46 raw paths of the bench drive
(``stack/runtime/tools/bench/planning.py``, same clearance validator): this prune 0.42 / 0.87 ms
(p50 / p95), 15.22 m, 2.7 vertices; ``reduceVertices`` 0.45 / 0.81 ms, 15.08 m, 2.9 vertices;
``simplifyMax`` 3.2 / 5.5 ms, 14.77 m; ``ropeShortcutPath`` 4.1 / 15.9 ms, 17.6 vertices (raw
paths: 18.5 m). The simplifier's shortcuts draw on OMPL's global RNG, not our generator; the
greedy prune is deterministic and leaves G2CBS the fewest corners.

Clearance-aware (``prefer_m``, a deviation: README "Deviations"): a shortcut must also keep the
clearance the raw path had between its two ends, up to ``prefer_m``. The paper's prune cuts every
corner to exactly the obstacle radius, whatever room the raw path (the grid route through the
middle of a corridor, stack/planning/guide.py) kept; on real buildings the car then passed
corners with 4-15 cm between its footprint and the wall. ``prefer_m`` <= the checker's radius is
the paper's prune.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stack.planning.clearance import ClearanceChecker


def prune(path: NDArray[np.float64], checker: ClearanceChecker, prefer_m: float = 0.0) -> NDArray[np.float64]:
    """The (K, 2) pruned polyline of a (N, 2) raw path [m, world frame], K <= N; shortcuts keep
    ``min(prefer_m, the raw path's least clearance between their ends)`` as well [m]."""
    pts = np.asarray(path, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise ValueError(f"prune: path must be (N>=2, 2), got {pts.shape}")
    aware = prefer_m > checker.radius_m
    raw = (np.array([checker.segment_clearance(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True)])
           if aware else np.empty(0))

    def keeps(i: int, j: int) -> bool:
        if not checker.segment_valid(pts[i], pts[j]):
            return False
        if not aware:
            return True
        need = min(prefer_m, float(raw[i:j].min()))
        return checker.segment_clearance(pts[i], pts[j]) >= need - 1e-6

    keep = [0]
    i, n = 0, len(pts)
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not keeps(i, j):
            j -= 1
        keep.append(j)
        i = j
    return pts[keep]
