#!/usr/bin/env python3
"""Send odometry and occupancy grids to prednav's mapper bridge, as an RTAB-Map/ROS bridge would.

Two sources (docs/hardware.md describes the messages):

  --world SPEC     a simulated drive: the world's route driven at --drive-speed with the
                   simulated depth camera and mapper (stack.runtime.tools.scripted_drive); poses at
                   the camera rate, maps at the mapper's ~3 Hz.
  --log FILE       a recorded prednav trial log (JSON lines): its 50 Hz poses and its maps.

Messages are paced in real time (--speed times faster). Example:

  .venv/bin/python scripts/send_mapper_messages.py --world l_turn:3 --port 8765
"""

from __future__ import annotations

import argparse
import logging
import math
import sys

import numpy as np

from stack.core import OccupancyGrid
from stack.runtime.bridge.mapper_bridge import MapperClient
from stack.runtime.bridge.replay import replay
from stack.runtime.telemetry import decode_grid, read_records

log = logging.getLogger("send_mapper_messages")


def from_world(spec: str, drive_speed: float, seed: int) -> tuple[list[list[float]], list[tuple[float, OccupancyGrid]]]:
    from stack.runtime.tools.scripted_drive import drive_route
    from stack.world.spec import load_world

    world = load_world(spec)
    drive = drive_route(world.grid, world.route, speed_mps=drive_speed, rng=np.random.default_rng(seed),
                        keep_snapshots=True)
    rows = [[float(t), p.x, p.y, p.yaw, drive_speed] for t, p in zip(drive.stamps_s, drive.poses, strict=True)]
    return rows, [(s.stamp_s, s.grid) for s in drive.snapshots]


def from_log(path: str) -> tuple[list[list[float]], list[tuple[float, OccupancyGrid]]]:
    rows: list[list[float]] = []
    grids: list[tuple[float, OccupancyGrid]] = []
    for rec in read_records(path):
        if rec["kind"] == "poses":
            rows += [[r[0], r[1], r[2], r[3], r[4]] for r in rec["rows"]]
        elif rec["kind"] == "map":
            grids.append((float(rec["t"]), decode_grid(rec["grid"])))
    return rows, grids


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--world", help="world spec of a simulated drive, e.g. l_turn:3 or small_house@0")
    src.add_argument("--log", help="a prednav trial log (JSON lines) to replay")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8765)
    ap.add_argument("--frame-id", default="map")
    ap.add_argument("--speed", type=float, default=1.0, help="replay this many times faster than real time")
    ap.add_argument("--drive-speed", type=float, default=1.0, help="speed of the simulated drive [m/s]")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if not (args.speed > 0 and math.isfinite(args.speed)):
        ap.error("--speed must be > 0")
    rows, grids = from_world(args.world, args.drive_speed, args.seed) if args.world else from_log(args.log)
    log.info("sending %d poses and %d maps to %s:%d", len(rows), len(grids), args.host, args.port)
    with MapperClient(args.host, args.port, frame_id=args.frame_id) as client:
        n = replay(client, rows, grids, speed=args.speed)
    log.info("sent %d messages", n)
    return 0


if __name__ == "__main__":
    sys.exit(main())
