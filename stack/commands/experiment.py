"""``prednav experiment``: a batch of simulated trials with a Table-I-style summary."""

from __future__ import annotations

import argparse
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from stack.commands._history import add_record_option, open_history
from stack.commands._home import add_home_option, resolve_home
from stack.commands._overrides import add_set_option, set_overrides

if TYPE_CHECKING:
    from stack.commands._history import History
    from stack.runtime.missions import TrialSpec

ROW_KEYS = ("cell", "trial", "label", "world", "prediction", "v_max", "seed")  # a CSV row's, not metrics


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "experiment",
        help="run a batch of trials from an experiment file",
        description="Run every cell x trial of an experiment TOML file in worker processes and write "
        "trials.csv, summary.md / summary.csv (success k/n, rate, 95% Wilson interval per cell) "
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
    p.add_argument("--summarise-only", action="store_true",
                   help="run nothing: rewrite the summary, comparisons and plots in --out from its trials.csv "
                        "(e.g. after adding [[comparisons]] to FILE)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (the cells' summaries and the files written) instead of the table")
    add_set_option(p, "; applies to every cell, under each cell's own config, and leaves the cells' labels as "
                   "they are")
    add_home_option(p, "the models that learned prediction modes name; its trial history")
    add_record_option(p)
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
    if args.overrides:
        import dataclasses

        from stack.core.config import merge_overrides

        spec = dataclasses.replace(spec, config=merge_overrides(spec.config, set_overrides(args)))
    home = resolve_home(args.home)
    if args.summarise_only:
        from stack.runtime.batch.experiment import resummarise

        resummarise(spec, args.out, home)
        sys.stdout.write((args.out / "summary.md").read_text())
        return 0
    total = len(spec.cells) * spec.trials
    history = open_history(home, args.record)
    experiment_id = history.start_experiment(spec, args.file.name) if history is not None else None
    trials = {(c, i): t for c, i, t in spec.trial_specs()}
    bar = tqdm(total=total, desc=spec.name, unit="trial", file=sys.stderr, disable=None)
    ok = 0

    def step(row: dict) -> None:
        nonlocal ok
        ok += row.get("outcome") == Outcome.SUCCESS.value
        bar.set_postfix(success=f"{ok}/{bar.n + 1}")
        bar.update(1)
        if history is not None:  # each trial as it ends, so the console's History fills during the batch
            _record(history, experiment_id, trials[(row["cell"], row["trial"])], row, args.out, not args.no_logs)

    aborted = True
    try:
        result = run_experiment(spec, args.out, workers=args.workers, executor=args.executor,
                                address=args.address, keep_logs=not args.no_logs, progress=step, home=home)
        aborted = False
    finally:
        bar.close()
        if history is not None and experiment_id is not None:
            history.finish_experiment(experiment_id, aborted=aborted)
            history.close()
    if args.json:
        import dataclasses
        import json

        names = ("trials.csv", "summary.md", "summary.csv", "success.png") + (
            ("comparisons.csv",) if result.comparisons else ())
        sys.stdout.write(json.dumps({"experiment": spec.name, "out": str(args.out),
                                     "files": [str(args.out / n) for n in names],
                                     "cells": [dataclasses.asdict(c) for c in result.cells],
                                     "comparisons": [dataclasses.asdict(c) for c in result.comparisons],
                                     "pairing_errors": result.pairing_errors}) + "\n")
        return 0 if result.cells else 1
    sys.stdout.write((args.out / "summary.md").read_text())
    sys.stdout.write(f"\nwrote {args.out}/trials.csv, summary.md, summary.csv, success.png"
                     + (", comparisons.csv" if result.comparisons else "") + "\n")
    return 0 if result.cells else 1


def _record(history: History, experiment_id: int | None, spec: TrialSpec, row: dict[str, Any], out: Path,
            keep_logs: bool) -> None:
    """One finished batch trial (its CSV row) into the trial history."""
    from stack.runtime.provenance import TrialProvenance

    log_path = out / "logs" / f"cell{row['cell']:02d}_trial{row['trial']:03d}.jsonl"
    summary = {k: v for k, v in row.items() if k not in ROW_KEYS}
    summary["log_path"] = str(log_path) if keep_logs and log_path.is_file() else None
    now = datetime.now(UTC).replace(tzinfo=None)
    history.record_trial(spec, summary, TrialProvenance.of(spec), started_at=now, finished_at=now,
                         experiment_id=experiment_id, cell=row["cell"], trial_index=row["trial"])
