"""Paired comparison of two experiment cells (issue 18): trial i of every cell runs the same world
and seed, so two cells are compared trial by trial, not as two independent rates.

For each named comparison (``[[comparisons]] a = "..." b = "..."`` in an experiment file): the 2x2
table of paired outcomes (success or not in a and in b), the exact McNemar test on the discordant
pairs (a two-sided binomial test of b-only against a-only successes, n = their sum: right for
the small counts a cell of 30-100 pairs gives), the paired difference in time to goal (b - a) over
the trials both reach the goal with its 95 % bootstrap interval, and each side's failures by kind.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0  # the interval is deterministic: the same rows give the same summary


@dataclass(frozen=True, slots=True)
class PairedComparison:
    """Cell ``b`` against cell ``a`` over the trials both ran (same world and seed)."""

    a: str  # cell labels
    b: str
    pairs: int
    both: int  # both reached the goal
    a_only: int
    b_only: int
    neither: int
    mcnemar_p: float  # exact, two-sided, on (a_only, b_only)
    time_pairs: int  # trials both succeeded with a time to goal
    time_diff_mean_s: float | None  # mean of b - a [s] over those; negative: b is faster
    time_diff_ci_s: tuple[float, float] | None  # 95 % bootstrap interval of that mean
    failures_a: dict[str, int] = field(default_factory=dict)  # reason (else outcome) -> count
    failures_b: dict[str, int] = field(default_factory=dict)


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """Two-sided exact McNemar p-value: P(a binomial(n, 1/2) is at least as far from n/2 as the
    observed split), n = the discordant pairs; 1.0 without any."""
    if a_only < 0 or b_only < 0:
        raise ValueError(f"counts must be >= 0, got {a_only}, {b_only}")
    n = a_only + b_only
    if n == 0:
        return 1.0
    k = min(a_only, b_only)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def bootstrap_mean_ci(values: Sequence[float], level: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                      seed: int = BOOTSTRAP_SEED) -> tuple[float, float] | None:
    """Percentile bootstrap interval of the mean; None for no values."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return None
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def pairing_errors(rows_by_cell: Mapping[int, Sequence[Mapping[str, Any]]]) -> list[str]:
    """Where cells did not run the same world and seed at the same trial index (empty: paired)."""
    errors = []
    ref: dict[int, tuple[Any, Any]] = {}
    for cell, rows in sorted(rows_by_cell.items()):
        for r in rows:
            key = (r.get("world"), r.get("seed"))
            first = ref.setdefault(int(r["trial"]), key)
            if key != first:
                errors.append(f"cell {cell} trial {r['trial']}: world {key[0]} seed {key[1]}, "
                              f"other cells {first[0]} seed {first[1]}")
    return errors


def _failure(row: Mapping[str, Any]) -> str:
    return str(row.get("reason") or row.get("outcome"))


def _time(row: Mapping[str, Any]) -> float | None:
    t = row.get("time_to_goal_s")
    return None if t in (None, "") else float(t)


def compare(a: str, rows_a: Sequence[Mapping[str, Any]], b: str,
            rows_b: Sequence[Mapping[str, Any]]) -> PairedComparison:
    """Compare two cells' rows, matched by trial index (trials only one cell ran are left out)."""
    by_trial = {int(r["trial"]): r for r in rows_b}
    table = Counter[tuple[bool, bool]]()
    diffs: list[float] = []
    fail_a, fail_b = Counter[str](), Counter[str]()
    for ra in rows_a:
        rb = by_trial.get(int(ra["trial"]))
        if rb is None:
            continue
        sa, sb = ra.get("outcome") == "success", rb.get("outcome") == "success"
        table[(sa, sb)] += 1
        if not sa:
            fail_a[_failure(ra)] += 1
        if not sb:
            fail_b[_failure(rb)] += 1
        ta, tb = _time(ra), _time(rb)
        if sa and sb and ta is not None and tb is not None:
            diffs.append(tb - ta)
    a_only, b_only = table[(True, False)], table[(False, True)]
    return PairedComparison(a, b, sum(table.values()), table[(True, True)], a_only, b_only, table[(False, False)],
                            mcnemar_exact(a_only, b_only), len(diffs),
                            float(np.mean(diffs)) if diffs else None, bootstrap_mean_ci(diffs),
                            dict(sorted(fail_a.items())), dict(sorted(fail_b.items())))
