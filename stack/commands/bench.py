"""``prednav bench``: stage latencies (p50/p95/p99 ms) on this machine, as JSON."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "bench",
        help="time each pipeline stage on this machine",
        description="Time each pipeline stage (depth render, filter, map update, RRT, DT, ...) "
        "and print or write p50/p95/p99 latencies in ms. Timings depend on the machine and its "
        "load: run on an idle machine.",
    )
    p.add_argument("--json", type=Path, metavar="FILE", help="write the results as JSON to FILE")
    p.add_argument("--stages", nargs="+", metavar="NAME", help="only these stages (default: all)")
    p.add_argument("--repeats", type=int, default=200, help="timed calls per stage (default 200)")
    p.add_argument("--list", action="store_true", help="list the stage names and exit")
    p.add_argument("--warm-start-study", action="store_true",
                   help="instead: cold vs warm-started RRT over replanning drives (time, iterations, "
                   "path change between cycles)")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from stack.runtime.tools.bench import all_cases, run_bench
    from stack.runtime.tools.bench.realtime import realtime_factors

    if args.warm_start_study:
        from stack.runtime.tools.bench.planning import warm_start_study

        text = json.dumps(warm_start_study(), indent=2)
        if args.json:
            args.json.write_text(text + "\n")
        sys.stdout.write(text + "\n")
        return 0
    if args.list:
        sys.stdout.write("\n".join(sorted(all_cases())) + "\n")
        return 0
    if args.repeats < 5:
        raise SystemExit("prednav bench: error: --repeats must be >= 5")
    bar = tqdm(total=len(args.stages or all_cases()), desc="bench", unit="stage", file=sys.stderr)

    def step(name: str) -> None:
        bar.set_postfix_str(name)
        bar.update(1)

    stages = run_bench(args.stages, args.repeats, progress=step)
    bar.close()
    result = {
        "stages": {k: dataclasses.asdict(v) for k, v in stages.items()},
        "realtime_factor": realtime_factors() if args.stages is None else {},
    }
    text = json.dumps(result, indent=2)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    sys.stdout.write(text + "\n")
    return 0
