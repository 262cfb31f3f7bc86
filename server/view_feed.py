"""Worker side of the 3D view: what the viser scene needs from the running trial, kept small.

Called from the loop's observer (every replan, ~5 Hz of simulated time), so it must cost little:
the car state is a handful of floats; the plan (RRT path, smoothed path, DT trajectory, the
paper's Fig. 7 layers) goes out only when the loop produced a new cycle, decimated and rounded to
1 cm; the ground truth goes out once per trial, as the header record the trial already wrote to
its log (read back, not encoded again). Maps are not sent here: the worker's ``Maps`` event
(PNG, only when they changed, at most 1 Hz) already carries them. The messages are
``server.messages.Scene`` and ``View``.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from server.messages import CarView, Outbox, PlanView, Scene, View
from stack.runtime.loop import LiveStatus

log = logging.getLogger(__name__)

MAX_PATH_POINTS = 120  # a path is decimated to at most this many points


def polyline(xy: Any, max_points: int = MAX_PATH_POINTS) -> list[list[float]] | None:
    """(N, >=2) points -> at most ``max_points`` [x, y] pairs rounded to 1 cm (last point kept)."""
    if xy is None:
        return None
    a = np.asarray(xy, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] == 0:
        return None
    step = max(1, int(np.ceil(len(a) / max_points)))
    keep = a[::step, :2]
    if (len(a) - 1) % step:
        keep = np.vstack([keep, a[-1:, :2]])
    return np.round(keep, 2).tolist()


class ViewFeed:
    """Turns LiveStatus snapshots into a Scene (once) and a View (every replan) event."""

    def __init__(self, trial_id: int, events: Outbox, log_path: str | None) -> None:
        self.trial_id = trial_id
        self.events = events
        self.log_path = Path(log_path) if log_path else None
        self._scene_sent = False
        self._cycle: object | None = None

    def __call__(self, s: LiveStatus) -> None:
        if not self._scene_sent:
            self._scene_sent = True
            self._send_scene()
        plan: PlanView | None = None
        if s.cycle is not None and s.cycle is not self._cycle:
            self._cycle = s.cycle
            c = s.cycle
            traj = c.trajectory.states if c.trajectory is not None else None
            plan = {"t_s": round(c.t0_s, 3), "ok": c.ok, "status": c.plan.status.value,
                    "rrt": polyline(c.plan.rrt.path), "smoothed": polyline(c.plan.path.xy if c.plan.path else None),
                    "trajectory": polyline(traj)}
        p, cmd = s.pose, s.command
        car: CarView = {"x": round(p.x, 3), "y": round(p.y, 3), "yaw": round(p.yaw, 4), "v": round(s.speed_mps, 3),
                        "delta": round(s.steer_rad, 4), "cmd_steer": round(cmd.steering_rad, 4),
                        "cmd_speed": round(cmd.speed_mps, 3), "brake": bool(cmd.brake)}
        self.events.put(View(self.trial_id, round(s.t_s, 3), time.time(), car,
                             [round(s.goal_xy[0], 3), round(s.goal_xy[1], 3)], round(s.v_max, 3), plan))

    def _send_scene(self) -> None:
        """The header record of the trial's log (truth grid, start, goal, route): written before the
        loop started, so it is there at the first replan."""
        if self.log_path is None:
            return
        try:
            with self.log_path.open(encoding="utf-8") as f:
                header = json.loads(f.readline())
        except (OSError, json.JSONDecodeError) as exc:
            log.warning("no log header for the 3D view of trial %d: %s", self.trial_id, exc)
            return
        if header.get("kind") != "header":
            return
        keep = ("world", "start", "goal", "route", "truth", "model")
        self.events.put(Scene(self.trial_id, {k: header[k] for k in keep if k in header}))
