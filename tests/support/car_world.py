"""The small walled room and loose safety settings of the real-car (VESC emulator) tests."""

from __future__ import annotations

import numpy as np

from stack.core import FREE, OCCUPIED, OccupancyGrid, Pose2D

START = Pose2D(1.0, 3.0, 0.0)
GOAL = [8.5, 3.0]
GAIN = 4614.0  # ERPM per m/s (racecar default)
# A racecar.toml for tests on a loaded machine: link and loop deadlines with room to spare.
LOOSE = """
[vesc]
link_timeout_s = 0.4
[safety]
loop_deadline_s = 0.4
brake_bound_s = 0.5
mapper_lost_s = 2.0
[bridge]
port = {port}
"""


def room() -> OccupancyGrid:
    """10 x 6 m of free floor inside 0.15 m walls (0.05 m cells)."""
    data = np.full((120, 200), FREE, dtype=np.int8)
    data[:3, :] = data[-3:, :] = data[:, :3] = data[:, -3:] = OCCUPIED
    return OccupancyGrid(data, 0.05)
