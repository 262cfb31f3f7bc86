"""``prednav world``: list the world generators and shipped maps, render a world to PNG."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "world",
        help="list, inspect and render worlds (maps and procedural generators)",
        description="Worlds are ground-truth maps with a start, a goal and a reference route: "
        "a ROS map_server map (YAML + PGM/PNG) with start/goal chosen by a seed, or a procedural "
        "indoor world drawn by a named generator and a seed.",
    )
    wsub = p.add_subparsers(dest="world_command", metavar="ACTION")
    wsub.required = True

    ls = wsub.add_parser("list", help="list the generator families and the shipped maps",
                         description="List the procedural generator families (use as NAME:SEED) "
                         "and the real maps shipped with prednav (use by name or YAML path).")
    ls.add_argument("--json", action="store_true",
                    help="print one JSON object: {generators: {NAME: description}, maps: {NAME: YAML path}}")
    ls.set_defaults(handler=_list)

    r = wsub.add_parser(
        "render",
        help="draw a world to a PNG",
        description="Draw a world to a PNG: free white, occupied black, unknown grey, the reference "
        "route blue, the start a green arrow, the goal a red ring, and a scale bar.",
        epilog="examples:\n  prednav world render --generator office --seed 3 --out office3.png\n"
        "  prednav world render --map building_31 --seed 1 --out b31.png\n"
        "  prednav world render --map my_lab.yaml --grid-only --out lab.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = r.add_mutually_exclusive_group(required=True)
    src.add_argument("--map", metavar="FILE.yaml", help="a map_server YAML, or a shipped map's name, optionally @SEED")
    src.add_argument("--generator", metavar="NAME", help="a generator family (see `prednav world list`)")
    r.add_argument("--seed", type=int, default=0,
                   help="generator seed, or the seed that picks start/goal on a map (default 0)")
    r.add_argument("--out", type=Path, required=True, metavar="FILE.png", help="PNG file to write")
    r.add_argument("--scale", type=int, default=2, metavar="PX",
                   help="pixels per map cell, 1-16 (default 2)")
    r.add_argument("--grid-only", action="store_true",
                   help="with --map: draw just the map, without choosing a start/goal")
    r.set_defaults(handler=_render)

    pr = wsub.add_parser(
        "pairs",
        help="pick deterministic benchmark start/goal pairs on a map",
        description="Pick N start/goal pairs on a map for a benchmark: routes of 15-35 m through "
        "free space, at least 1.25 x the straight line (a turn or a detour between start and goal), "
        "every route point 0.45 m clear of anything not known free (unknown and off-map cells "
        "count as occupied), the start facing along the route (PairsConfig). Pair k depends only "
        "on the map, the seed and k, so a larger --n extends a smaller one.",
        epilog="examples:\n  prednav world pairs --map building_31 --n 12 --seed 0 --json\n"
        "  prednav world pairs --map csail --n 20 --toml >> my_benchmark.toml",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pr.add_argument("--map", required=True, metavar="MAP", help="a shipped map's name or a map_server YAML path")
    pr.add_argument("--n", type=int, default=10, metavar="N", help="how many pairs (default 10)")
    pr.add_argument("--seed", type=int, default=0, help="the picker's seed (default 0)")
    pr.add_argument("--up-to", action="store_true",
                    help="when the map holds fewer than N such pairs, print those found instead of failing")
    fmt = pr.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print a JSON list of pairs to stdout")
    fmt.add_argument("--toml", action="store_true",
                     help="print [[pairs]] tables for an experiment file (see stack/missions/buildings.toml)")
    pr.set_defaults(handler=_pairs)


def _list(args: argparse.Namespace) -> int:
    from stack.world.generators import GENERATORS
    from stack.world.shipped import shipped_maps

    if args.json:
        import json

        doc = {"generators": {n: (fn.__doc__ or "").strip().splitlines()[0] for n, fn in GENERATORS.items()},
               "maps": {n: str(p) for n, p in shipped_maps().items()}}
        sys.stdout.write(json.dumps(doc) + "\n")
        return 0
    lines = ["generators (NAME:SEED):"]
    lines += [f"  {name:12s} {(fn.__doc__ or '').strip().splitlines()[0]}" for name, fn in GENERATORS.items()]
    lines.append("shipped maps (NAME or NAME@SEED):")
    lines += [f"  {name:15s} {path}" for name, path in shipped_maps().items()]
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def _render(args: argparse.Namespace) -> int:
    from stack.core import ConfigError
    from stack.world.map_io import load_map
    from stack.world.render import render_png
    from stack.world.spec import WorldSpec, load_world, parse_spec

    if args.grid_only and not args.map:
        raise SystemExit("prednav world render: error: --grid-only needs --map")
    if args.generator:
        world = WorldSpec("generator", args.generator, args.seed)
    else:  # MAP[@SEED], the one world-spec grammar (stack.world.spec); --seed when no @SEED
        world = parse_spec(args.map, default_seed=args.seed)
        if world.map_path is None:
            raise ConfigError(f"--map {args.map!r} is a generator world; give --generator and --seed")
    subject = load_map(world.map_path) if args.grid_only and world.map_path else load_world(world)
    out = render_png(subject, args.out, scale=args.scale)
    sys.stdout.write(f"wrote {out}\n")
    return 0


def _pairs(args: argparse.Namespace) -> int:
    import json

    from stack.core import ConfigError
    from stack.world.map_io import load_map
    from stack.world.pairs import pick_pairs
    from stack.world.spec import parse_spec

    if args.n < 1:
        raise ConfigError(f"--n must be >= 1, got {args.n}")
    world = parse_spec(args.map)
    if world.map_path is None:
        raise ConfigError(f"--map {args.map!r} is a generator world; pairs are picked on maps")
    pairs = pick_pairs(load_map(world.map_path), args.n, args.seed, map_name=world.name, allow_fewer=args.up_to)
    if args.json:
        sys.stdout.write(json.dumps([p.to_json() for p in pairs]) + "\n")
    elif args.toml:
        for p in pairs:
            d = p.to_json()
            sys.stdout.write(f"[[pairs]]  # {world.name} #{p.index}: {d['route_length_m']} m, detour {d['detour']}\n"
                             f"map = \"{world.name}\"\nstart = {d['start']}\ngoal = {d['goal']}\n\n")
    else:
        for p in pairs:
            d = p.to_json()
            sys.stdout.write(f"{world.name} #{p.index}: start {d['start']} goal {d['goal']} route "
                             f"{d['route_length_m']} m (straight {d['straight_m']} m, detour {d['detour']}), "
                             f"min clearance {d['min_clearance_m']} m\n")
    return 0
