"""Fake external mappers: what stands in for RTAB-Map when there is no car.

EmulatedMapper follows a VescEmulator: it reads the emulated motor's ERPM and servo position,
turns them into speed and steering with the racecar's conversions, integrates the kinematic
bicycle (x' = v cos theta, y' = v sin theta, theta' = v tan(delta) / L) from a start pose, and
sends odometry at ``odom_hz`` and a fixed occupancy grid (the "map") at ``map_hz`` to a
MapperBridge. ``replay`` sends recorded (stamp, pose, speed) rows and grids in real time.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterable, Sequence

from stack.core import OccupancyGrid, Pose2D
from stack.core.config import VescConfig
from stack.runtime.bridge.mapper_bridge import MapperClient
from stack.vehicle.vesc.driver import erpm_to_speed, servo_to_steering
from stack.vehicle.vesc.emulator import VescEmulator


class EmulatedMapper:
    """A thread sending the emulated car's integrated pose and a grid to a bridge."""

    def __init__(self, emulator: VescEmulator, grid: OccupancyGrid, start: Pose2D, address: tuple[str, int], *,
                 vesc: VescConfig | None = None, wheelbase_m: float = 0.33, odom_hz: float = 50.0,
                 map_hz: float = 3.0, frame_id: str = "map") -> None:
        self.emulator, self.grid, self.pose = emulator, grid, start
        self.vesc = vesc if vesc is not None else VescConfig()
        self.wheelbase_m, self.odom_hz, self.map_hz = wheelbase_m, odom_hz, map_hz
        self._client = MapperClient(*address, frame_id=frame_id)
        self._stop = threading.Event()
        self.paused = False  # True: stop sending (a silent mapper)
        self._thread = threading.Thread(target=self._run, name="emulated-mapper", daemon=True)

    def start(self) -> EmulatedMapper:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._client.close()

    def __enter__(self) -> EmulatedMapper:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        dt = 1.0 / self.odom_hz
        last = time.monotonic()
        next_map = last
        while not self._stop.is_set():
            now = time.monotonic()
            snap = self.emulator.snapshot()
            v = erpm_to_speed(snap.erpm, self.vesc)
            delta = servo_to_steering(snap.servo, self.vesc)
            h = now - last
            last = now
            p = self.pose
            yaw_rate = v * math.tan(delta) / self.wheelbase_m
            self.pose = Pose2D(p.x + v * math.cos(p.yaw) * h, p.y + v * math.sin(p.yaw) * h, p.yaw + yaw_rate * h)
            if not self.paused:
                self._client.send_odometry(self.pose, v, yaw_rate, time.time())
                if now >= next_map:
                    self._client.send_grid(self.grid, time.time())
                    next_map = now + 1.0 / self.map_hz
            self._stop.wait(dt)


def replay(client: MapperClient, rows: Sequence[Sequence[float]], grids: Iterable[tuple[float, OccupancyGrid]],
           *, speed: float = 1.0) -> int:
    """Send (t [s], x, y, yaw, v) rows and (t, grid) maps in time order, paced in real time
    (``speed`` times faster); returns the number of messages sent."""
    # (t, kind, item): kind 0 an odometry row, 1 a map; at equal t the row goes first
    events: list[tuple[float, int, Sequence[float] | OccupancyGrid]] = [(float(r[0]), 0, r) for r in rows]
    events += [(float(t), 1, g) for t, g in grids]
    events.sort(key=lambda e: (e[0], e[1]))
    if not events:
        return 0
    t0, wall0 = events[0][0], time.monotonic()
    prev: Sequence[float] | None = None
    for t, _, item in events:
        delay = (t - t0) / speed - (time.monotonic() - wall0)
        if delay > 0:
            time.sleep(delay)
        if isinstance(item, OccupancyGrid):
            client.send_grid(item, t)
            continue
        row = item
        yaw_rate = 0.0 if prev is None or row[0] <= prev[0] else (row[3] - prev[3]) / (row[0] - prev[0])
        client.send_odometry(Pose2D(row[1], row[2], row[3]), row[4], yaw_rate, t)
        prev = row
    return len(events)
