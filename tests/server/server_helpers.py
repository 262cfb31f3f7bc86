"""Helpers of the server tests: tiny missions, settings with their own data dirs, waits."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from netwait import wait_for

from server.settings import Settings

TOKEN = "test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}

SHORT_MISSION = """
name = "short"
description = "a short straight corridor"
v_max = 2.0
prediction = "none"
timeout_s = 3.0
[world]
generator = "straight"
seed = 1
"""

TINY_EXPERIMENT = """
name = "tiny"
description = "two cells, one short trial each"
trials = 1
timeout_s = 1.5
worlds = ["straight"]
[matrix]
prediction = ["none"]
v_max = [2.0, 3.0]
"""


def write_missions(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "short.toml").write_text(SHORT_MISSION)
    (folder / "tiny.toml").write_text(TINY_EXPERIMENT)
    return folder


def make_settings(home: Path, **kw: Any) -> Settings:
    missions = write_missions(home.parent / f"{home.name}-missions")
    return Settings(home=home, token=TOKEN, missions_dir=missions, **kw)




def wait_done(client: Any, trial_id: int, timeout_s: float = 60) -> dict[str, Any]:
    return wait_for(lambda: (t := client.get(f"/api/trials/{trial_id}").json())["state"] == "done" and t,
                    timeout_s, f"trial {trial_id} done", 0.1)


def wait_running(client: Any, trial_id: int, min_t_s: float = 0.5, timeout_s: float = 60) -> dict[str, Any]:
    """Until the worker reports the trial's loop at sim time >= min_t_s (it is computing)."""
    def ok() -> dict[str, Any] | None:
        s = client.get("/api/status").json()
        return s if s["trial_id"] == trial_id and (s.get("t_s") or 0) >= min_t_s else None
    return wait_for(ok, timeout_s, f"trial {trial_id} running past {min_t_s} s")


def wall_and_off_map_points(world_spec: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """A point inside a wall and one off the map of a world (for goal checks)."""
    from stack.core import OCCUPIED
    from stack.world.spec import load_world

    grid = load_world(world_spec).grid
    rows, cols = np.nonzero(grid.data == OCCUPIED)
    wall = grid.cell_to_world(rows[len(rows) // 2: len(rows) // 2 + 1], cols[len(cols) // 2: len(cols) // 2 + 1])[0]
    corner = grid.cell_to_world(np.array([0]), np.array([0]))[0]
    return (float(wall[0]), float(wall[1])), (float(corner[0]) - 50.0, float(corner[1]) - 50.0)
