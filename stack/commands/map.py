"""``prednav map demo``: drive a scripted route through a world and draw what perception made of it."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "map",
        help="occupancy mapping from the simulated depth camera",
        description="Perception (paper Sec. IV-A): the simulated D435, the depth gradient filter "
        "and the occupancy mapper.",
    )
    msub = p.add_subparsers(dest="map_command", metavar="ACTION")
    msub.required = True
    d = msub.add_parser(
        "demo",
        help="drive a world's route and write PNGs of the ground truth, observed map and depth",
        description="Move the car along the world's reference route at a constant speed (no "
        "dynamics), render depth at 15 Hz, filter it, map it at ~3 Hz, and write: the ground "
        "truth, the observed map (its known region outlined in red, the drive in blue), and one "
        "depth frame before and after the gradient filter (removed pixels magenta).",
        epilog="examples:\n  prednav map demo --out docs/img --generator office --seed 1\n"
        "  prednav map demo --out /tmp/demo --map building_31 --speed 3",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = d.add_mutually_exclusive_group()
    src.add_argument("--generator", metavar="NAME", help="a generator family (default l_turn)")
    src.add_argument("--map", metavar="FILE.yaml", help="a map_server YAML, or a shipped map's name")
    d.add_argument("--seed", type=int, default=0,
                   help="generator seed, or the seed that picks start/goal on a map; also seeds "
                   "the sensor noise (default 0)")
    d.add_argument("--speed", type=float, default=2.0, metavar="M",
                   help="driving speed along the route [m/s] (default 2)")
    d.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder for the PNGs")
    d.add_argument("--scale", type=int, default=3, metavar="PX", help="pixels per map cell (default 3)")
    d.set_defaults(handler=_demo)


def _demo(args: argparse.Namespace) -> int:
    import numpy as np

    from stack.core.config import DepthCameraConfig
    from stack.runtime.tools.perception_figures import (
        depth_image,
        observed_map_image,
        removed_pixels,
        showcase_frame,
    )
    from stack.runtime.tools.scripted_drive import drive_route
    from stack.world.render import render, save_png
    from stack.world.shipped import shipped_maps
    from stack.world.spec import load_world

    if args.seed < 0:
        raise SystemExit("prednav map demo: error: --seed must be >= 0")
    if not args.speed > 0:
        raise SystemExit("prednav map demo: error: --speed must be > 0")
    if args.map:
        path = shipped_maps().get(args.map, Path(args.map))
        world = load_world(f"{path}@{args.seed}")
    else:
        world = load_world(f"{args.generator or 'l_turn'}:{args.seed}")
    log.info("driving %s (%.1f m) at %.1f m/s", world.name, world.route_length_m, args.speed)
    result = drive_route(world.grid, world.route, speed_mps=args.speed,
                         rng=np.random.default_rng(args.seed), keep_frames=True)
    k = showcase_frame(result.frames)
    pair = result.frames[k]
    range_m = DepthCameraConfig().range_m
    out: Path = args.out
    written = [
        save_png(render(world, args.scale), out / "map_demo_truth.png"),
        save_png(observed_map_image(result.observed, result.poses, args.scale), out / "map_demo_observed.png"),
        save_png(depth_image(pair.raw.depth_m, range_m), out / "map_demo_depth_raw.png"),
        save_png(depth_image(pair.filtered.depth_m, range_m, removed_pixels(pair)),
                 out / "map_demo_depth_filtered.png"),
    ]
    known = float(np.mean(result.observed.data != -1))
    sys.stdout.write(
        f"{world.name}: {len(result.poses)} frames, depth frame {k} at t = {pair.raw.stamp_s:.2f} s shown; "
        f"observed map {result.observed.width}x{result.observed.height} cells, {known:.0%} known\n")
    sys.stdout.write("".join(f"wrote {p}\n" for p in written))
    return 0
