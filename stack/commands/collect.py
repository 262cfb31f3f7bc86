"""``prednav collect``: record self-supervised map-prediction data (paper Sec. IV-A-4)."""

from __future__ import annotations

import argparse
import logging
import sys

from stack.commands._home import add_home_option, dataset_path, resolve_home

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "collect",
        help="drive worlds and record (observed window, final-map window) training pairs",
        description="Drive each world's reference route at a low speed with the simulated depth "
        "camera and mapper. At every map update record the 120x120 observed window around the "
        "car; after the drive cut the 150x150 window around the same pose from the car's own "
        "final map (self-supervision: no ground-truth labels). Writes one compressed .npz shard "
        "per world and manifest.json.",
        epilog="examples:\n  prednav collect --worlds l_turn:3 office:12 --out prednav-data/datasets/demo\n"
        "  prednav collect --worlds building_31 maps/lab.yaml@2 --out /tmp/real",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--worlds", nargs="+", required=True, metavar="WORLD",
                   help="world specs: NAME:SEED (generator), a shipped map name, or FILE.yaml[@SEED]")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="dataset directory (a bare NAME: HOME/datasets/NAME, where train/eval find it by name)")
    p.add_argument("--speed", type=float, default=1.0, metavar="M", help="driving speed [m/s] (default 1)")
    p.add_argument("--seed", type=int, default=0, help="sensor-noise seed (world i uses SEED + i)")
    p.add_argument("--depth-filter", choices=("disparity", "depth"), default=None,
                   help="domain of the gradient filter: disparity (the loop's default) or depth (the "
                   "paper's literal reading; README, Deviations). Recorded in the manifest.")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (samples, worlds, manifest path) instead of the summary line")
    add_home_option(p, "datasets: where a bare --out NAME goes")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from stack.core.config import StackConfig, with_overrides
    from stack.runtime.tools.collect import collect

    bar = tqdm(total=len(args.worlds), desc="collect", unit="world", file=sys.stderr, disable=None)
    total = 0

    def step(world: str, n: int) -> None:
        nonlocal total
        total += n
        bar.set_postfix_str(f"{world} ({total} samples)")
        bar.update(1)

    cfg = StackConfig()
    if args.depth_filter is not None:
        cfg = with_overrides(cfg, {"depth_filter": {"domain": args.depth_filter}})
    out = dataset_path(args.out, resolve_home(args.home))
    summary = collect(args.worlds, out, speed_mps=args.speed, seed=args.seed, config=cfg, progress=step)
    bar.close()
    if args.json:
        import json

        sys.stdout.write(json.dumps({"samples": summary.samples, "worlds": summary.worlds, "out": str(out),
                                     "manifest": str(summary.manifest)}) + "\n")
        return 0
    sys.stdout.write(f"{summary.samples} samples from {summary.worlds} worlds -> {summary.manifest}\n")
    return 0
