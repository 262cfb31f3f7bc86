"""``prednav train`` and ``prednav finetune``: fit the map-prediction U-Net (paper Sec. IV-A-3/4)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from stack.commands._home import add_home_option, dataset_path, resolve_home
from stack.core.config import INPUT_PRIORS, LR_SCHEDULES, ROTATIONS


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", nargs="+", required=True, metavar="DIR",
                   help="dataset directories written by `prednav collect` (a bare NAME: HOME/datasets/NAME)")
    p.add_argument("--id", required=True, metavar="MODEL_ID",
                   help="registry id; the model is written to HOME/models/MODEL_ID.pt (+ .json)")
    p.add_argument("--epochs", type=int, default=10, help="passes over the data (default 10)")
    p.add_argument("--max-steps", type=int, default=0, metavar="N", help="stop after N steps (default: no cap)")
    p.add_argument("--batch-size", type=int, default=16, metavar="B", help="batch size (default 16)")
    p.add_argument("--lr", type=float, default=None, help="Adam learning rate (default 1e-3; finetune 2e-4)")
    p.add_argument("--lr-schedule", choices=LR_SCHEDULES, default="constant",
                   help="'cosine' decays the learning rate to 0 over the run's steps (default constant)")
    p.add_argument("--seed", type=int, default=0, help="seed of weights, batch order and rotations (default 0)")
    p.add_argument("--loss", choices=("class_balanced", "cross_entropy"), default="class_balanced",
                   help="class-balanced CE with 5x occupied (the paper) or plain CE (default class_balanced)")
    p.add_argument("--no-rotate", action="store_true", help="switch off random-rotation augmentation")
    p.add_argument("--rotation", choices=ROTATIONS, default=None,
                   help="rotation angles: uniform in [0, 360) deg, multiples of 90 deg, or 'dihedral' = "
                   "multiples of 90 deg and mirror images (default continuous; finetune: the base's)")
    p.add_argument("--bn-batches", type=int, default=50, metavar="N",
                   help="batches over which batch norm's statistics are re-estimated after each epoch "
                   "(default 50; 0 keeps the moving averages)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--json", action="store_true", help="print the registered model's entry as one JSON object")
    add_home_option(p, "models, datasets: the model is registered there")


def _beta(p: argparse.ArgumentParser) -> None:
    p.add_argument("--beta", type=float, default=0.9999,
                   help="Cui et al. effective-number beta of the class-balanced loss (default 0.9999)")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    t = sub.add_parser(
        "train",
        help="train a map-prediction U-Net on collected data",
        description="Train the paper's U-Net (7 down / 7 up layers, skips i <-> n-i) with the "
        "class-balanced cross-entropy and random rotations, and register it as MODEL_ID.",
        epilog="example:\n  prednav train --data prednav-data/datasets/train --id unet-w0125 --width 0.125 --epochs 4",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _common(t)
    t.add_argument("--width", type=float, default=1.0, help="filter multiplier; 1.0 is the paper's network")
    t.add_argument("--input-prior", choices=INPUT_PRIORS, default="none",
                   help="extra input channel: 'wall_extension' feeds the wall-extension baseline's filled "
                   "cells to the network (default none: the paper's one-hot input)")
    _beta(t)
    t.set_defaults(handler=_train, base=None)
    f = sub.add_parser(
        "finetune",
        help="continue training a registered model on new data",
        description="Start from the weights of model BASE (its architecture is kept) and train on DIR.",
        epilog="example:\n  prednav finetune --base zero-shot --data prednav-data/datasets/site --id site-ft",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    f.add_argument("--base", required=True, metavar="MODEL", help="registered model id or 'zero-shot'")
    _common(f)
    _beta(f)
    f.set_defaults(handler=_train, width=None, input_prior=None)


def _train(args: argparse.Namespace) -> int:
    import dataclasses

    from tqdm import tqdm

    from stack.core.config import PredictionConfig, PredictionTrainConfig
    from stack.prediction.training import train_model

    home = resolve_home(args.home)
    data = [dataset_path(d, home) for d in args.data]
    lr = args.lr if args.lr is not None else (2e-4 if args.base else 1e-3)
    rotation = args.rotation or (_base_rotation(args.base, home) if args.base else "continuous")
    train = PredictionTrainConfig(loss=args.loss, epochs=args.epochs, batch_size=args.batch_size, lr=lr,
                                  seed=args.seed, rotate=not args.no_rotate, rotation=rotation,
                                  max_steps=args.max_steps, bn_recalibration_batches=args.bn_batches,
                                  threads=args.threads, lr_schedule=args.lr_schedule)
    pred = PredictionConfig()
    if args.width is not None:
        pred = dataclasses.replace(pred, width=args.width, input_prior=args.input_prior)
    if args.beta is not None:
        pred = dataclasses.replace(pred, cb_beta=args.beta)
    bar = tqdm(desc=args.id, unit="step", file=sys.stderr, disable=None)

    def step(i: int, total: int, loss: float) -> None:
        bar.total = total
        bar.set_postfix(loss=f"{loss:.4f}")
        bar.update(1)

    info = train_model(data, args.id, prediction=pred, train=train, home=home, base=args.base,
                       progress=step)
    bar.close()
    if args.json:
        sys.stdout.write(json.dumps(info.public()) + "\n")
    else:
        sys.stdout.write(f"registered {info.id} -> {info.path}\n")
    return 0


def _base_rotation(base: str, home: Path) -> str:
    """The rotation augmentation model ``base`` was trained with (old checkpoints: continuous)."""
    from stack.prediction.registry import resolve

    return str(resolve(base, home).train.get("rotation", "continuous"))
