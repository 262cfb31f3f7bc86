"""Experiment batches: every trial of an ExperimentSpec in worker processes (or on Ray), then a
per-trial CSV, a Table-I-style summary (success k/n, rate, 95% Wilson interval per cell) in
Markdown and CSV, and a plot of success rate with its intervals.

Deterministic for a fixed spec: trial i of every cell runs the same world and seed, so cells
are paired, and results are ordered by (cell, trial) whatever order the workers finish in.
"""

from __future__ import annotations

import csv
import logging
import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stack.runtime.batch.holdout import check_holdout
from stack.runtime.batch.paired import PairedComparison, compare, pairing_errors
from stack.runtime.batch.stats import wilson_interval
from stack.runtime.missions import ExperimentSpec, TrialSpec, cell_label
from stack.runtime.outcome import Outcome
from stack.runtime.provenance import flat_overrides

log = logging.getLogger(__name__)

CSV_FIELDS = ["cell", "label", "trial", "world", "prediction", "v_max", "seed", "outcome",
              "time_to_goal_s", "path_length_m", "max_speed_mps", "mean_speed_mps", "min_clearance_m",
              "duration_s", "replans", "plan_failures", "recoveries", "dt_solves", "dt_failures",
              "dt_failure_rate", "unknown_share", "predicted_share", "predicted_occupied_share",
              "predicted_free_share", "realtime_factor", "mean_tracking_error_m",
              "max_tracking_error_m", "model", "reason", "message"]
# A successful drive should see at most this share of its DT solves fail (the summary counts those above).
DT_FAILURE_LIMIT = 0.05
NOT_RUN = frozenset({Outcome.ABORTED.value, Outcome.INTERRUPTED.value})  # stopped by someone, not judged


@dataclass(frozen=True, slots=True)
class CellSummary:
    """Success statistics of one experiment cell."""

    label: str
    prediction: str
    v_max: float
    n: int
    successes: int
    rate: float
    ci_low: float
    ci_high: float
    mean_time_to_goal_s: float | None  # over successful trials
    outcomes: dict[str, int]
    reasons: dict[str, int] = field(default_factory=dict)  # FailureReason value -> count, failures only
    mean_dt_failure_rate: float | None = None  # failed / all DT solves, mean over successful trials
    dt_failure_over_limit: float | None = None  # share of successful trials above DT_FAILURE_LIMIT
    not_run: int = 0  # trials stopped by someone (aborted, interrupted): left out of n, counted apart


@dataclass(frozen=True, slots=True)
class ExperimentResult:
    """What a batch gives: per-cell statistics, the file's paired comparisons, and whether every
    cell ran the same world and seed at each trial index (``pairing_errors`` empty)."""

    cells: list[CellSummary]
    comparisons: list[PairedComparison]
    pairing_errors: list[str]


@dataclass(frozen=True, slots=True)
class TrialJob:
    """One trial of a batch, as sent to a worker process (picklable; the worker reads no environment)."""

    cell: int
    trial: int
    spec: TrialSpec
    log_dir: Path | None  # where its telemetry log goes; None: no log
    home: Path | None  # the data dir whose models a learned mode names (None: shipped only)


def run_one(job: TrialJob) -> dict[str, Any]:
    """Run one trial in a worker; returns its CSV row (errors become outcome ``error`` rows)."""
    from stack.runtime.trial import run_trial

    cell, trial, spec = job.cell, job.trial, job.spec
    log_path = job.log_dir / f"cell{cell:02d}_trial{trial:03d}.jsonl" if job.log_dir is not None else None
    row: dict[str, Any] = {"cell": cell, "trial": trial, "world": spec.world.label,
                           "prediction": spec.prediction, "v_max": spec.v_max, "seed": spec.seed}
    try:
        summary = run_trial(spec, log_path=log_path, home=job.home).summary()
    except Exception as exc:  # bad world or mode: recorded, the batch goes on
        summary = {"outcome": "error", "message": f"{type(exc).__name__}: {exc}"}
    row.update({k: summary.get(k) for k in CSV_FIELDS if k in summary})
    return row


def _run_local(jobs: list[TrialJob], workers: int,
               progress: Callable[[dict[str, Any]], None]) -> list[dict[str, Any]]:
    if workers <= 1:
        rows = []
        for job in jobs:
            rows.append(run_one(job))
            progress(rows[-1])
        return rows
    rows = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_one, job) for job in jobs]
        for fut in as_completed(futures):
            rows.append(fut.result())
            progress(rows[-1])
    return rows


def _run_ray(jobs: list[TrialJob], address: str | None,
             progress: Callable[[dict[str, Any]], None]) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("the ray executor needs Ray: pip install 'prednav[ray]'") from exc
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False)
    remote = ray.remote(run_one)
    pending = [remote.remote(job) for job in jobs]
    rows = []
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        rows.append(ray.get(done[0]))
        progress(rows[-1])
    return rows


def run_experiment(spec: ExperimentSpec, out_dir: Path, *, workers: int = 1, executor: str = "local",
                   address: str | None = None, keep_logs: bool = True,
                   progress: Callable[[dict[str, Any]], None] | None = None,
                   home: Path | None = None) -> ExperimentResult:
    """Run every trial and write trials.csv, summary.md, summary.csv, success.png and, for the
    file's comparisons, comparisons.csv to out_dir (and success_vs_vmax.png for a speed sweep).
    Learned modes name models of data dir ``home`` (None: the shipped model only); every worker
    gets ``home`` with its job."""
    out_dir.mkdir(parents=True, exist_ok=True)
    log_dir = out_dir / "logs" if keep_logs else None
    home = Path(home).resolve() if home is not None else None  # workers may run elsewhere (Ray)
    jobs = [TrialJob(c, i, t, log_dir, home) for c, i, t in spec.trial_specs()]
    t0 = time.perf_counter()
    step = progress or (lambda row: None)
    if executor == "local":
        rows = _run_local(jobs, max(1, workers), step)
    elif executor == "ray":
        rows = _run_ray(jobs, address, step)
    else:
        raise ValueError(f"unknown executor {executor!r}; valid: local, ray")
    wall = time.perf_counter() - t0
    rows.sort(key=lambda r: (r["cell"], r["trial"]))
    for r in rows:
        r["label"] = cell_label(spec.cells[r["cell"]])
    write_csv(out_dir / "trials.csv", rows)
    return _summarise_into(out_dir, spec, rows, wall, workers if executor == "local" else 0, home)


def resummarise(spec: ExperimentSpec, out_dir: Path, home: Path | None = None) -> ExperimentResult:
    """Rewrite summary.md, summary.csv, comparisons.csv and the plots from out_dir/trials.csv,
    running nothing: e.g. after adding ``[[comparisons]]`` to the file a batch ran. The file must
    be the one that ran (the same cells in the same order); rows of cells it does not have are refused."""
    path = out_dir / "trials.csv"
    if not path.is_file():
        raise FileNotFoundError(f"no {path}: run the experiment first")
    with path.open(newline="") as f:
        rows: list[dict[str, Any]] = [{**r, "cell": int(r["cell"]), "trial": int(r["trial"])}
                                      for r in csv.DictReader(f)]
    labels = [cell_label(c) for c in spec.cells]
    for r in rows:
        if r["cell"] >= len(labels) or r.get("label") not in (None, "", labels[r["cell"]]):
            raise ValueError(f"{path}: cell {r['cell']} ({r.get('label')!r}) is not cell {r['cell']} of "
                             f"{spec.name} ({labels[r['cell']] if r['cell'] < len(labels) else 'none'!r})")
    return _summarise_into(out_dir, spec, rows, None, 0, home)


def _summarise_into(out_dir: Path, spec: ExperimentSpec, rows: list[dict[str, Any]], wall_s: float | None,
                    workers: int, home: Path | None) -> ExperimentResult:
    """Statistics of ``rows``, written as summary.md/csv, comparisons.csv and the plots."""
    result = ExperimentResult(summarise(spec, rows), compare_cells(spec, rows), pairing_errors(_by_cell(rows)))
    write_summary(out_dir, spec, result, wall_s, workers, check_holdout(spec, home).line())
    plot_summary(out_dir / "success.png", spec, result.cells)
    plot_speed_sweep(out_dir / "success_vs_vmax.png", spec, result.cells)
    return result


def _by_cell(rows: list[dict[str, Any]]) -> dict[int, list[dict[str, Any]]]:
    out: dict[int, list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault(int(r["cell"]), []).append(r)
    return out


def judged(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The trials that ran to an outcome of their own: an aborted or interrupted one says nothing
    about the mode (someone stopped it), so rates and comparisons leave it out."""
    return [r for r in rows if r.get("outcome") not in NOT_RUN]


def compare_cells(spec: ExperimentSpec, rows: list[dict[str, Any]]) -> list[PairedComparison]:
    """The experiment file's ``[[comparisons]]``, each over the trials both cells ran to an outcome."""
    index = {cell_label(c): i for i, c in enumerate(spec.cells)}
    by_cell = _by_cell(judged(rows))
    return [compare(c.a, by_cell.get(index[c.a], []), c.b, by_cell.get(index[c.b], [])) for c in spec.comparisons]


def write_csv(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)


def summarise(spec: ExperimentSpec, rows: list[dict[str, Any]]) -> list[CellSummary]:
    """Per-cell success k/n with the 95% Wilson interval, mean time to goal and the DT failure
    rate of the successful trials (its mean, and the share of them above DT_FAILURE_LIMIT); n
    counts the judged trials only (``not_run`` the aborted and interrupted ones)."""
    out = []
    for c, cell in enumerate(spec.cells):
        everyone = [r for r in rows if r["cell"] == c]
        mine = judged(everyone)
        k = sum(1 for r in mine if r.get("outcome") == "success")
        n = len(mine)
        lo, hi = wilson_interval(k, n)
        times = [float(r["time_to_goal_s"]) for r in mine
                 if r.get("outcome") == "success" and r.get("time_to_goal_s") is not None]
        rates = [float(r["dt_failure_rate"]) for r in mine
                 if r.get("outcome") == "success" and r.get("dt_failure_rate") not in (None, "")]
        outcomes: dict[str, int] = {}
        reasons: dict[str, int] = {}
        for r in mine:
            outcomes[str(r.get("outcome"))] = outcomes.get(str(r.get("outcome")), 0) + 1
            if r.get("reason"):
                reasons[str(r["reason"])] = reasons.get(str(r["reason"]), 0) + 1
        out.append(CellSummary(cell_label(cell), cell.prediction, cell.v_max, n, k, k / n if n else 0.0,
                               lo, hi, sum(times) / len(times) if times else None, outcomes, reasons,
                               sum(rates) / len(rates) if rates else None,
                               sum(x > DT_FAILURE_LIMIT for x in rates) / len(rates) if rates else None,
                               len(everyone) - len(mine)))
    return out


def write_summary(out_dir: Path, spec: ExperimentSpec, result: ExperimentResult, wall_s: float | None,
                  workers: int, holdout: str = "") -> None:
    """summary.md (a Table-I-style table, the paired comparisons, the held-out verdict),
    summary.csv and comparisons.csv."""
    cells = result.cells
    if spec.pairs:
        maps = sorted({str(p.map) for p in spec.pairs})
        where = f"{len(spec.pairs)} fixed routes on {len(maps)} maps ({', '.join(Path(m).stem for m in maps)})"
    else:
        where = f"worlds {', '.join(spec.worlds)} (world seeds from {spec.world_seed_offset})"
    ran = ("re-summarised from trials.csv" if wall_s is None else f"wall time {wall_s:.1f} s"
           + (f" with {workers} workers" if workers else "") + f" on {os.cpu_count()} CPUs")
    lines = [f"# {spec.name}", "", spec.description, "",
             f"{spec.trials} trials per cell over {where}; {ran}.", "",
             "| cell | prediction | v_max [m/s] | success | rate | 95% Wilson CI | mean time to goal [s] | outcomes "
             f"| failure reasons | DT failure rate, mean of successes | successes above {DT_FAILURE_LIMIT:.0%} |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in cells:
        t = f"{s.mean_time_to_goal_s:.2f}" if s.mean_time_to_goal_s is not None else "–"
        oc = ", ".join(f"{k} {v}" for k, v in sorted(s.outcomes.items()))
        if s.not_run:
            oc += f"; not run {s.not_run} (aborted or interrupted, not in n)"
        why = _kinds(dict(sorted(s.reasons.items())))
        dt = f"{s.mean_dt_failure_rate:.1%}" if s.mean_dt_failure_rate is not None else "–"
        over = f"{s.dt_failure_over_limit:.0%}" if s.dt_failure_over_limit is not None else "–"
        lines.append(f"| {s.label} | {s.prediction} | {s.v_max:g} | {s.successes}/{s.n} | {s.rate:.2f} | "
                     f"[{s.ci_low:.2f}, {s.ci_high:.2f}] | {t} | {oc} | {why} | {dt} | {over} |")
    if spec.config:
        given = ", ".join(f"`{k}={v}`" for k, v in flat_overrides(spec.config).items())
        lines += ["", f"Every cell ran with the overrides {given} (under the cell's own)."]
    lines += ["", _pairing_line(result.pairing_errors)]
    if result.comparisons:
        lines += ["", "## Paired comparisons", "",
                  "Outcomes of the same trial (world and seed) in cells a and b; the exact McNemar test on "
                  "the discordant pairs; time to goal b - a over the trials both reached the goal (mean, 95% "
                  "bootstrap interval; negative: b is faster).", "",
                  "| a | b | pairs | both succeed | a only | b only | neither | McNemar p "
                  "| time to goal b - a [s] | failures of a | failures of b |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        lines += [_comparison_row(c) for c in result.comparisons]
    if holdout:
        lines += ["", holdout]
    (out_dir / "summary.md").write_text("\n".join(lines) + "\n")
    if result.comparisons:
        _write_comparisons(out_dir / "comparisons.csv", result.comparisons)
    with (out_dir / "summary.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["label", "prediction", "v_max", "successes", "n", "rate", "ci_low", "ci_high",
                    "mean_time_to_goal_s", "mean_dt_failure_rate", "dt_failure_over_limit"])
        for s in cells:
            w.writerow([s.label, s.prediction, s.v_max, s.successes, s.n, f"{s.rate:.4f}",
                        f"{s.ci_low:.4f}", f"{s.ci_high:.4f}",
                        "" if s.mean_time_to_goal_s is None else f"{s.mean_time_to_goal_s:.3f}",
                        "" if s.mean_dt_failure_rate is None else f"{s.mean_dt_failure_rate:.4f}",
                        "" if s.dt_failure_over_limit is None else f"{s.dt_failure_over_limit:.4f}"])


def _pairing_line(errors: list[str]) -> str:
    if not errors:
        return "Paired: every cell ran the same world and seed at each trial index (checked on the results)."
    shown = "; ".join(errors[:5]) + (f"; and {len(errors) - 5} more" if len(errors) > 5 else "")
    return f"**Not paired**: {len(errors)} trials differ in world or seed between cells ({shown})."


def _kinds(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items()) or "–"


def _comparison_row(c: PairedComparison) -> str:
    if c.time_diff_mean_s is not None and c.time_diff_ci_s is not None:
        t = f"{c.time_diff_mean_s:+.2f} [{c.time_diff_ci_s[0]:+.2f}, {c.time_diff_ci_s[1]:+.2f}] (n={c.time_pairs})"
    else:
        t = "–"
    return (f"| {c.a} | {c.b} | {c.pairs} | {c.both} | {c.a_only} | {c.b_only} | {c.neither} | {c.mcnemar_p:.3g} "
            f"| {t} | {_kinds(c.failures_a)} | {_kinds(c.failures_b)} |")


def _write_comparisons(path: Path, comparisons: list[PairedComparison]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["a", "b", "pairs", "both", "a_only", "b_only", "neither", "mcnemar_p", "time_pairs",
                    "time_diff_mean_s", "time_diff_ci_low_s", "time_diff_ci_high_s", "failures_a", "failures_b"])
        for c in comparisons:
            ci = c.time_diff_ci_s or ("", "")
            w.writerow([c.a, c.b, c.pairs, c.both, c.a_only, c.b_only, c.neither, f"{c.mcnemar_p:.6g}",
                        c.time_pairs, "" if c.time_diff_mean_s is None else f"{c.time_diff_mean_s:.4f}",
                        *(x if x == "" else f"{x:.4f}" for x in ci), _kinds(c.failures_a), _kinds(c.failures_b)])


def plot_summary(path: Path, spec: ExperimentSpec, cells: list[CellSummary]) -> None:
    """Success rate per cell with 95% Wilson intervals, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(cells) + 1.5), 3.6), dpi=120)
    x = range(len(cells))
    rates = [c.rate for c in cells]
    err = [[max(c.rate - c.ci_low, 0.0) for c in cells], [max(c.ci_high - c.rate, 0.0) for c in cells]]
    ax.bar(x, rates, color="#4C78A8", alpha=0.85)
    ax.errorbar(x, rates, yerr=err, fmt="none", ecolor="black", capsize=4, lw=1)
    for i, c in enumerate(cells):
        ax.text(i, min(c.ci_high + 0.03, 1.03), f"{c.successes}/{c.n}", ha="center", fontsize=8)
    ax.set_xticks(list(x), [c.label for c in cells], rotation=20, ha="right", fontsize=8)
    ax.set_ylim(0, 1.1)
    ax.set_ylabel("success rate (95% Wilson CI)")
    ax.set_title(spec.name, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_speed_sweep(path: Path, spec: ExperimentSpec, cells: list[CellSummary]) -> bool:
    """Success rate against v_max, one line per prediction mode with 95% Wilson bands, when some
    mode was run at three or more speeds (a sweep); False (nothing written) otherwise."""
    modes: dict[str, list[CellSummary]] = {}
    for c in cells:
        modes.setdefault(c.prediction, []).append(c)
    if not any(len({c.v_max for c in cs}) >= 3 for cs in modes.values()):
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=120)
    for mode, cs in modes.items():
        cs = sorted(cs, key=lambda c: c.v_max)
        v = [c.v_max for c in cs]
        ax.plot(v, [c.rate for c in cs], "o-", label=mode)
        ax.fill_between(v, [c.ci_low for c in cs], [c.ci_high for c in cs], alpha=0.15)
    ax.set_xlabel("v_max [m/s]")
    ax.set_ylabel("success rate (95% Wilson CI)")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    ax.set_title(spec.name, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True
