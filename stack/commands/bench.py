"""``prednav bench``: stage latencies (p50/p95/p99 ms), real-time factors and DT failure rates of
whole trials on this machine, as JSON; ``--profile DIR`` writes where a trial's time goes."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
from pathlib import Path

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "bench",
        help="time each pipeline stage on this machine",
        description="Time each pipeline stage (depth render, filter, map update, RRT, DT, ...) "
        "and print or write p50/p95/p99 latencies in ms. Timings depend on the machine and its "
        "load: run on an idle machine.",
    )
    # --json FILE was the old spelling of --out FILE (DESIGN.md); still accepted, with a warning
    p.add_argument("--json", nargs="?", const=True, default=False, metavar="FILE",
                   help="print only the JSON document to stdout (--json FILE: deprecated spelling of --out FILE)")
    p.add_argument("--out", type=Path, metavar="FILE", help="also write the JSON document to FILE")
    p.add_argument("--stages", nargs="+", metavar="NAME", help="only these stages (default: all)")
    p.add_argument("--repeats", type=int, default=200, help="timed calls per stage (default 200)")
    p.add_argument("--list", action="store_true", help="list the stage names and exit")
    p.add_argument("--warm-start-study", action="store_true",
                   help="instead: cold vs warm-started RRT over replanning drives (time, iterations, "
                   "path change between cycles)")
    p.add_argument("--realtime", action="store_true",
                   help="only the real-time factors and DT failure rates of whole trials (no prediction "
                   "and zero-shot at 3 and 4 m/s, median of 3 each); a full run includes them")
    p.add_argument("--throughput", action="store_true",
                   help="only the batch throughput: a Table-I-shaped batch (4 cells x --throughput-trials, "
                   "budget latency) on --workers processes, as trials per minute and the projected time "
                   "of 400 trials; a full run includes it")
    p.add_argument("--throughput-trials", type=int, default=10, metavar="N",
                   help="trials per cell of the throughput batch (default 10: 40 trials)")
    p.add_argument("--workers", type=int, default=2, help="worker processes of the throughput batch (default 2)")
    p.add_argument("--profile", type=Path, metavar="DIR",
                   help="instead: cProfile one whole trial per configuration and write DIR/profile.json "
                   "and DIR/profile.md (time per stage)")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from stack.core import ConfigError
    from stack.runtime.tools.bench import all_cases, run_bench
    from stack.runtime.tools.bench.realtime import realtime_factors
    from stack.runtime.tools.bench.throughput import CELLS, batch_throughput

    if isinstance(args.json, str):
        log.warning("bench --json FILE is deprecated: use --json --out FILE (writing %s)", args.json)
        args.out, args.json = args.out or Path(args.json), True
    if args.warm_start_study:
        from stack.runtime.tools.bench.planning import warm_start_study

        _emit(json.dumps(warm_start_study(), indent=2), args.out)
        return 0
    if args.profile is not None:
        from stack.runtime.tools.bench_profile import profile_trials, write_profile

        doc = profile_trials()
        write_profile(args.profile, doc)
        _emit(json.dumps(doc, indent=2), args.out)
        return 0
    if args.throughput_trials < 1 or args.workers < 1:
        raise ConfigError(f"--throughput-trials and --workers must be >= 1, got {args.throughput_trials} "
                          f"and {args.workers}")

    def throughput() -> dict[str, float]:
        n = len(CELLS) * args.throughput_trials
        with tqdm(total=n, desc="throughput batch", unit="trial", file=sys.stderr, disable=None) as tb:
            return batch_throughput(args.throughput_trials, args.workers, progress=lambda row: tb.update(1))

    if args.realtime:
        _emit(json.dumps({"stages": {}, "realtime_factor": realtime_factors()}, indent=2), args.out)
        return 0
    if args.throughput:
        _emit(json.dumps({"stages": {}, "batch_throughput": throughput()}, indent=2), args.out)
        return 0
    if args.list:
        names = sorted(all_cases())
        sys.stdout.write((json.dumps(names) if args.json else "\n".join(names)) + "\n")
        return 0
    if args.repeats < 5:
        raise ConfigError(f"--repeats must be >= 5, got {args.repeats}")
    bar = tqdm(total=len(args.stages or all_cases()), desc="bench", unit="stage", file=sys.stderr, disable=None)

    def step(name: str) -> None:
        bar.set_postfix_str(name)
        bar.update(1)

    stages = run_bench(args.stages, args.repeats, progress=step)
    bar.close()
    result = {
        "stages": {k: dataclasses.asdict(v) for k, v in stages.items()},
        "realtime_factor": realtime_factors() if args.stages is None else {},
        "batch_throughput": throughput() if args.stages is None else {},
    }
    _emit(json.dumps(result, indent=2), args.out)
    return 0


def _emit(text: str, out: Path | None) -> None:
    """The JSON document to stdout (the results are always JSON), and to ``out`` when given."""
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    sys.stdout.write(text + "\n")
