"""``prednav adapt``: continual learning in a new environment (collect, fine-tune, re-evaluate)."""

from __future__ import annotations

import argparse
import sys

from stack.commands._home import add_home_option, resolve_home


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "adapt",
        help="collect in a new environment, fine-tune a model on it, re-evaluate (the paper's fine-tuning)",
        description="The paper's continual learning in one command: drive WORLDS at a low speed and "
        "record self-supervised pairs (as `prednav collect`), fine-tune BASE on them into MODEL_ID "
        "(as `prednav finetune`), then score base and fine-tuned model against the baselines on "
        "pairs recorded in EVAL_WORLDS of the same environment (as `prednav eval-predictor`). "
        "Data and a report.json go to HOME/datasets/adapt-MODEL_ID/; the model to HOME/models.",
        epilog="example:\n  prednav adapt --worlds office:20000 office:20001 --eval-worlds office:20002 "
        "--id office-ft\n  prednav adapt --worlds building_31@1 --eval-worlds building_31@2 --id b31-ft",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--worlds", nargs="+", required=True, metavar="WORLD", help="worlds to learn from")
    p.add_argument("--eval-worlds", nargs="+", required=True, metavar="WORLD",
                   help="held-out worlds of the same environment to evaluate on")
    p.add_argument("--id", required=True, metavar="MODEL_ID", help="registry id of the fine-tuned model")
    p.add_argument("--base", default="zero-shot", help="model to start from (default: the shipped one)")
    p.add_argument("--speed", type=float, default=1.0, metavar="M", help="collection speed [m/s] (default 1)")
    p.add_argument("--max-steps", type=int, default=500, metavar="N", help="fine-tuning steps (default 500)")
    p.add_argument("--lr", type=float, default=2e-4, help="Adam learning rate (default 2e-4)")
    p.add_argument("--seed", type=int, default=0, help="seed of sensor noise and training (default 0)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    add_home_option(p, "models, datasets")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import torch
    from tqdm import tqdm

    from stack.core.config import PredictionTrainConfig
    from stack.runtime.tools.adapt import adapt

    torch.set_num_threads(args.threads)
    train = PredictionTrainConfig(epochs=100, max_steps=args.max_steps, lr=args.lr, seed=args.seed,
                                  threads=args.threads)
    bars: dict[str, tqdm] = {}

    def stage(msg: str) -> None:
        for b in bars.values():
            b.close()
        bars.clear()
        tqdm.write(f"adapt: {msg}", file=sys.stderr)

    def world(name: str, n: int) -> None:
        bars.setdefault("collect", tqdm(desc="collect", unit="world", file=sys.stderr, disable=None)).update(1)

    def step(i: int, total: int, loss: float) -> None:
        bar = bars.setdefault("train", tqdm(desc=f"fine-tune {args.id}", unit="step", total=total,
                                            file=sys.stderr, disable=None))
        bar.set_postfix(loss=f"{loss:.4f}")
        bar.update(1)

    report = adapt(args.worlds, args.eval_worlds, args.id, base=args.base, home=resolve_home(args.home),
                   speed_mps=args.speed, seed=args.seed, train=train, progress=stage,
                   collect_progress=world, train_progress=step)
    stage("done")
    sys.stdout.write(f"{report.model_id} (from {report.base}): {report.train_samples} training pairs, "
                     f"{report.eval_samples} evaluation pairs\n{report.table()}\nreport: {report.report}\n")
    return 0
