"""``prednav eval-predictor``, ``predictor-report``, ``calibrate-predictor`` and ``models``:
held-out metrics, the decision offset and the model registry."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stack.commands._home import add_home_option, dataset_path, resolve_home


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    e = sub.add_parser(
        "eval-predictor",
        help="score a model and the baselines on the hidden cells of a dataset",
        description="On the cells unknown in the input window but known in the final-map target: "
        "per-class IoU, precision, recall and F1 (occupied, free), accuracy and coverage, for the "
        "model (after closing; and raw) and two baselines: keep unknown, and straight-wall "
        "extension (observed straight walls continued through unknown cells).",
        epilog="example:\n  prednav eval-predictor --model zero-shot --data prednav-data/datasets/heldout --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    e.add_argument("--model", required=True, metavar="MODEL",
                   help="'zero-shot', a registered model id, a .pt file, or 'none' (baselines only)")
    e.add_argument("--data", nargs="+", required=True, metavar="DIR",
                   help="dataset directories (a bare NAME: HOME/datasets/NAME)")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--no-closing", action="store_true", help="score the model without the 5x5 closing")
    e.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    add_home_option(e)
    e.set_defaults(handler=_eval)
    r = sub.add_parser(
        "predictor-report",
        help="evaluate models and baselines on named dataset groups; write JSON, a table and figures",
        description="For each SET=DIR[,DIR...] evaluate every model and the baselines (as "
        "eval-predictor), then write OUT/eval.json, OUT/eval.md, OUT/metrics.png and "
        "OUT/side_by_side_SET.png (input, target, each model, wall extension). eval.md ends with "
        "each model's occupied-F1 margin over wall extension and its 95 % interval from a paired "
        "bootstrap over worlds.",
        epilog="example:\n  prednav predictor-report --models zero-shot unet-w0125-ce "
        "--sets heldout=prednav-data/datasets/heldout_gen --out docs/prediction",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("--models", nargs="+", required=True, metavar="MODEL", help="model ids ('zero-shot' allowed)")
    r.add_argument("--sets", nargs="+", required=True, metavar="SET=DIR[,DIR]",
                   help="named dataset groups (a bare NAME: HOME/datasets/NAME)")
    r.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    r.add_argument("--figures", nargs="*", default=None, metavar="SET",
                   help="sets to draw side by side (default: all)")
    r.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    add_home_option(r)
    r.set_defaults(handler=_report)
    c = sub.add_parser(
        "calibrate-predictor",
        help="choose a model's occupied decision offset on validation data and store it",
        description="Score the model's occupied-class F1 (after closing) on the hidden cells of "
        "VALIDATION data for each offset added to the occupied logit before the argmax, and write "
        "the best offset into the model's registry entry (decision.occupied_logit_offset), where "
        "the runtime, eval-predictor and fine-tuning pick it up. Use data the test sets do not "
        "contain.",
        epilog="example:\n  prednav calibrate-predictor --model unet-w0125 --data prednav-data/datasets/val",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    c.add_argument("--model", required=True, metavar="MODEL", help="a registered model id")
    c.add_argument("--data", nargs="+", required=True, metavar="DIR",
                   help="validation datasets (a bare NAME: HOME/datasets/NAME)")
    c.add_argument("--offsets", nargs="+", type=float, default=[-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0],
                   metavar="B", help="offsets to try (default -2 ... 1 in steps of 0.5)")
    c.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    add_home_option(c)
    c.set_defaults(handler=_calibrate)
    m = sub.add_parser("models", help="list the registered map-prediction models",
                       description="The shipped model and every model in HOME/models.")
    m.add_argument("--json", action="store_true", help="print JSON")
    add_home_option(m)
    m.set_defaults(handler=_models)


def _eval(args: argparse.Namespace) -> int:
    import dataclasses

    import torch

    from stack.core.config import PredictionConfig
    from stack.prediction.dataset import WindowDataset
    from stack.prediction.evaluation import evaluate
    from stack.prediction.predictor import WindowModel
    from stack.prediction.registry import load_model

    torch.set_num_threads(args.threads)
    home = resolve_home(args.home)
    dirs = [dataset_path(d, home) for d in args.data]
    data = WindowDataset(dirs)
    model, model_id = None, "none"
    if args.model != "none":
        net, info = load_model(args.model, home)
        model, model_id = WindowModel.of(net, info), info.id
    cfg = dataclasses.replace(PredictionConfig(), closing_enabled=not args.no_closing)
    bar, step = _window_bar(len(data), "eval")
    result = evaluate(data, model, cfg, progress=step)
    bar.close()
    doc = {"model": model_id, "data": [str(d) for d in dirs], "samples": len(data),
           "data_hash": data.summary()["hash"], "closing": cfg.closing_enabled, "methods": result}
    if args.json:
        sys.stdout.write(json.dumps(doc) + "\n")
        return 0
    sys.stdout.write(f"{model_id} on {len(data)} windows ({', '.join(map(str, dirs))})\n")
    sys.stdout.write("| method | occ IoU | occ P | occ R | occ F1 | occ F1 (1 cell) | free F1 | accuracy | "
                     "coverage |\n")
    sys.stdout.write("|---|---|---|---|---|---|---|---|---|\n")
    table: dict[str, Any] = result  # method -> nested metric dicts (evaluation.evaluate)
    for name, r in table.items():
        o, f = r["occupied"], r["free"]
        sys.stdout.write(f"| {name} | {o['iou']:.3f} | {o['precision']:.3f} | {o['recall']:.3f} | {o['f1']:.3f} | "
                         f"{r['occupied_within_1']['f1']:.3f} | "
                         f"{f['f1']:.3f} | {r['accuracy']:.3f} | {r['coverage']:.3f} |\n")
    return 0


def _window_bar(total: int, desc: str) -> tuple[Any, Callable[[int, int], None]]:
    """A progress bar over ``total`` windows and the (done, total) callback that advances it."""
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="window", file=sys.stderr, disable=None)
    last = 0

    def step(done: int, _total: int) -> None:
        nonlocal last
        bar.update(done - last)
        last = done

    return bar, step


def _calibrate(args: argparse.Namespace) -> int:
    import torch

    from stack.core import ConfigError
    from stack.prediction.dataset import WindowDataset
    from stack.prediction.evaluation import calibrate_offset
    from stack.prediction.predictor import WindowModel
    from stack.prediction.registry import load_model, set_decision

    torch.set_num_threads(args.threads)
    home = resolve_home(args.home)
    net, info = load_model(args.model, home)
    if info.shipped:
        raise ConfigError(f"{info.id} is the shipped model; calibrate a registered copy instead")
    data = WindowDataset([dataset_path(d, home) for d in args.data])
    bar, step = _window_bar(len(data), "calibrate")
    scores = calibrate_offset(data, WindowModel(net), tuple(args.offsets), progress=step)
    bar.close()
    best = max(scores, key=lambda o: (scores[o], -abs(o)))
    set_decision(info, {"occupied_logit_offset": best, "occupied_f1": round(scores[best], 4),
                        "chosen_on": data.summary()["hash"],
                        "scores": {str(o): round(f, 4) for o, f in scores.items()}})
    sys.stdout.write("| offset | occupied F1 |\n|---|---|\n")
    for o in sorted(scores):
        sys.stdout.write(f"| {o:+.2f} | {scores[o]:.4f}{' (chosen)' if o == best else ''} |\n")
    return 0


def _margin(model: Any, baseline: Any) -> dict[str, object]:
    """World-bootstrap margin of a model's occupied F1 over a baseline's (metrics.f1_margin)."""
    import dataclasses

    import numpy as np

    from stack.prediction.metrics import f1_margin

    worlds = sorted(model["occupied_by_world"])
    a, b = (np.array([r["occupied_by_world"][w] for w in worlds], np.int64) for r in (model, baseline))
    return dataclasses.asdict(f1_margin(a, b))


def _models(args: argparse.Namespace) -> int:
    from stack.prediction.registry import list_models

    models = [m.public() for m in list_models(resolve_home(args.home))]
    if args.json:
        sys.stdout.write(json.dumps(models, indent=2) + "\n")
        return 0
    for m in models:
        sys.stdout.write(f"{m['id']:32s} width {m['width']:<6g} loss {m['loss'] or '-':15s} "
                         f"{'shipped' if m['shipped'] else m['file']}\n")
    return 0


def _report(args: argparse.Namespace) -> int:
    import torch
    from tqdm import tqdm

    from stack.prediction.dataset import WindowDataset
    from stack.prediction.evaluation import evaluate
    from stack.prediction.predictor import WindowModel
    from stack.prediction.registry import load_model
    from stack.runtime.tools.prediction_figures import metric_chart, side_by_side

    torch.set_num_threads(args.threads)
    home = resolve_home(args.home)
    models = {}
    for m in args.models:
        net, info = load_model(m, home)
        models[info.id] = WindowModel.of(net, info)
    sets = {}
    for item in args.sets:
        name, _, dirs = item.partition("=")
        if not dirs:
            raise SystemExit(f"prednav predictor-report: error: --sets wants NAME=DIR[,DIR], got {item!r}")
        sets[name] = [dataset_path(d, home) for d in dirs.split(",")]
    results: dict[str, dict[str, object]] = {}
    for name, dirs in tqdm(sets.items(), desc="report", unit="set", file=sys.stderr, disable=None):
        data = WindowDataset(dirs)
        per: dict[str, object] = {"samples": len(data), "hash": data.summary()["hash"]}
        margins: dict[str, object] = {}
        for mid, model in models.items():
            r = evaluate(data, model)
            per[mid] = r["model"]
            per[f"{mid} (no closing)"] = r["model_raw"]
            per["keep_unknown"], per["wall_extension"] = r["keep_unknown"], r["wall_extension"]
            margins[mid] = _margin(r["model"], r["wall_extension"])
        per["margin_vs_wall_extension"] = margins
        results[name] = per
        if args.figures is None or name in args.figures:
            side_by_side(data, models, args.out / f"side_by_side_{name}.png")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "eval.json").write_text(json.dumps(results, indent=1) + "\n")
    methods = [*models, "wall_extension", "keep_unknown"]
    metric_chart(results, args.out / "metrics.png", methods)  # type: ignore[arg-type]
    lines = ["| set | windows | method | occ IoU | occ P | occ R | occ F1 | occ F1 (1 cell) | free F1 | accuracy | "
             "coverage |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, per in results.items():
        for meth in [*models, *(f"{m} (no closing)" for m in models), "wall_extension", "keep_unknown"]:
            rr = per[meth]
            o, f = rr["occupied"], rr["free"]  # type: ignore[index]
            lines.append(f"| {name} | {per['samples']} | {meth} | {o['iou']:.3f} | {o['precision']:.3f} | "
                         f"{o['recall']:.3f} | {o['f1']:.3f} | {rr['occupied_within_1']['f1']:.3f} | "  # type: ignore[index]
                         f"{f['f1']:.3f} | {rr['accuracy']:.3f} | "  # type: ignore[index]
                         f"{rr['coverage']:.3f} |")  # type: ignore[index]
    lines += ["", "Occupied F1 of each model minus the wall-extension baseline's, with the 95 % interval of a paired "
              "bootstrap over worlds (2,000 resamples; windows of one world are not independent):", "",
              "| set | model | worlds | F1 difference | 95 % interval |", "|---|---|---|---|---|"]
    for name, per in results.items():
        for mid, mg in per["margin_vs_wall_extension"].items():  # type: ignore[attr-defined]
            lines.append(f"| {name} | {mid} | {mg['worlds']} | {mg['difference']:+.3f} | "
                         f"[{mg['low']:+.3f}, {mg['high']:+.3f}] |")
    (args.out / "eval.md").write_text("\n".join(lines) + "\n")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0
