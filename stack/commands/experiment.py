"""``prednav experiment``: a batch of simulated trials with a Table-I-style summary."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stack.commands._home import add_home_option, resolve_home


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "experiment",
        help="run a batch of trials from an experiment file",
        description="Run every cell x trial of an experiment TOML file in worker processes and write "
        "trials.csv, summary.md / summary.csv (success k/n, rate, 95%% Wilson interval per cell) "
        "and success.png to --out. Deterministic for a fixed file.",
        epilog="example:\n  prednav experiment missions/table1.toml --trials 30 --workers 2 --out out/table1",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", type=Path, metavar="FILE.toml", help="experiment file (see missions/)")
    p.add_argument("--trials", type=int, help="trials per cell (overrides the file)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--out", type=Path, default=Path("out/experiment"), help="output directory")
    p.add_argument("--executor", choices=["local", "ray"], default="local",
                   help="local worker processes, or an existing Ray cluster (pip install 'prednav[ray]')")
    p.add_argument("--address", help="Ray cluster address (with --executor ray), e.g. 127.0.0.1:6379")
    p.add_argument("--no-logs", action="store_true", help="do not keep per-trial telemetry logs")
    add_home_option(p, "the models that learned prediction modes name")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from stack.core import ConfigError
    from stack.runtime.batch.experiment import run_experiment
    from stack.runtime.missions import load_experiment
    from stack.runtime.outcome import Outcome

    if args.trials is not None and args.trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {args.trials}")
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    spec = load_experiment(args.file, args.trials)
    total = len(spec.cells) * spec.trials
    bar = tqdm(total=total, desc=spec.name, unit="trial", file=sys.stderr)
    ok = 0

    def step(row: dict) -> None:
        nonlocal ok
        ok += row.get("outcome") == Outcome.SUCCESS.value
        bar.set_postfix(success=f"{ok}/{bar.n + 1}")
        bar.update(1)

    cells = run_experiment(spec, args.out, workers=args.workers, executor=args.executor,
                           address=args.address, keep_logs=not args.no_logs, progress=step,
                           home=resolve_home(args.home))
    bar.close()
    sys.stdout.write((args.out / "summary.md").read_text())
    sys.stdout.write(f"\nwrote {args.out}/trials.csv, summary.md, summary.csv, success.png\n")
    return 0 if cells else 1
