"""Where to plan to when the goal itself is blocked on the planning map (not in the paper).

RRT rejects a goal closer than its obstacle radius to any mapped obstacle (Sec. IV-B-2). On a
real SLAM map a goal the user placed 0.45 m from a wall can lose that clearance to one speckle
cell or to a wall drawn a few centimetres off by odometry drift, and the paper's planner then
fails every cycle until the trial ends ``goal_blocked`` a few metres from where it was sent. The
car only has to come within ``LoopConfig.goal_tolerance_m`` of the goal, so the planner aims at
the nearest point within ``RRTConfig.goal_shift_m`` that keeps the radius (ties: the one with
the most clearance); a goal with no such point stays blocked.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stack.planning.clearance import ClearanceChecker


def admissible_goal(checker: ClearanceChecker, goal_xy: NDArray[np.float64], shift_m: float) -> NDArray[np.float64]:
    """``goal_xy`` if it keeps the checker's radius, else the nearest point within ``shift_m`` [m]
    that does (sampled on the field's cells), else ``goal_xy`` unchanged (still invalid)."""
    goal = np.asarray(goal_xy, dtype=np.float64).reshape(2)
    if shift_m <= 0.0 or checker.is_valid(float(goal[0]), float(goal[1])):
        return goal
    step = checker.field.resolution
    k = int(np.floor(shift_m / step))
    offsets = np.arange(-k, k + 1, dtype=np.float64) * step
    dx, dy = np.meshgrid(offsets, offsets)
    d = np.hypot(dx, dy).ravel()
    inside = d <= shift_m + 1e-9
    points = goal + np.column_stack([dx.ravel(), dy.ravel()])[inside]
    d = d[inside]
    ok = checker.valid_many(points)
    if not ok.any():
        return goal
    clearance = checker.clearance_many(points)
    order = np.lexsort((-clearance[ok], d[ok]))  # nearest first, then most clearance
    return points[ok][order[0]]
