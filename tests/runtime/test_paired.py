"""Paired statistics of two experiment cells (stack/runtime/batch/paired.py): the exact McNemar
test, the bootstrap interval, the 2x2 table and the pairing check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stack.runtime.batch.paired import bootstrap_mean_ci, compare, mcnemar_exact, pairing_errors


def test_mcnemar_exact_matches_the_binomial_tail() -> None:
    assert mcnemar_exact(0, 0) == 1.0  # no discordant pair: no evidence
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32)  # 5 of 5 one way: 2 * (1/2)^5
    assert mcnemar_exact(9, 1) == pytest.approx(2 * (1 + 10) / 1024)
    assert mcnemar_exact(1, 9) == mcnemar_exact(9, 1)  # two-sided
    # against the tail summed by hand for a larger split
    n, k = 40, 12
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n
    assert mcnemar_exact(k, n - k) == pytest.approx(2 * tail)
    with pytest.raises(ValueError):
        mcnemar_exact(-1, 2)


def test_bootstrap_interval_holds_the_mean_and_is_reproducible() -> None:
    x = np.random.default_rng(1).normal(-0.5, 1.0, 60)
    lo, hi = bootstrap_mean_ci(x)
    assert lo < x.mean() < hi
    assert hi - lo == pytest.approx(2 * 1.96 * x.std(ddof=1) / math.sqrt(x.size), rel=0.2)  # ~ the normal one
    assert bootstrap_mean_ci(x) == (lo, hi)  # seeded: the same rows give the same summary
    assert bootstrap_mean_ci([]) is None
    assert bootstrap_mean_ci([2.0, 2.0]) == (2.0, 2.0)


def _row(trial: int, outcome: str, t: float | None = None, reason: str | None = None,
         world: str = "w", seed: int | None = None) -> dict:
    return {"trial": trial, "outcome": outcome, "time_to_goal_s": t, "reason": reason, "world": f"{world}{trial}",
            "seed": trial if seed is None else seed}


def test_compare_counts_the_paired_table_times_and_failures() -> None:
    a = [_row(0, "success", 10.0), _row(1, "success", 12.0), _row(2, "collision", reason="collision_known_wall"),
         _row(3, "timeout", reason="stuck_timeout"), _row(4, "success", 9.0)]
    b = [_row(0, "success", 9.0), _row(1, "planner_failure", reason="no_path"), _row(2, "success", 11.0),
         _row(3, "collision", reason="collision_unknown_wall"), _row(4, "success", 8.0),
         _row(5, "success", 1.0)]  # trial 5 only b ran: not a pair
    c = compare("A", a, "B", b)
    assert (c.pairs, c.both, c.a_only, c.b_only, c.neither) == (5, 2, 1, 1, 1)
    assert c.mcnemar_p == 1.0
    assert c.time_pairs == 2 and c.time_diff_mean_s == pytest.approx(-1.0)  # b faster by 1 s on trials 0 and 4
    assert c.time_diff_ci_s == (pytest.approx(-1.0), pytest.approx(-1.0))
    assert c.failures_a == {"collision_known_wall": 1, "stuck_timeout": 1}
    assert c.failures_b == {"collision_unknown_wall": 1, "no_path": 1}
    # a failure without a reason counts under its outcome
    assert compare("A", [_row(0, "error")], "B", [_row(0, "success", 1.0)]).failures_a == {"error": 1}


def test_pairing_errors_name_the_trials_that_differ() -> None:
    paired = {0: [_row(0, "success"), _row(1, "success")], 1: [_row(0, "collision"), _row(1, "success")]}
    assert pairing_errors(paired) == []
    broken = {0: [_row(0, "success"), _row(1, "success")], 1: [_row(0, "success"), _row(1, "success", seed=7)]}
    (err,) = pairing_errors(broken)
    assert "cell 1 trial 1" in err and "seed 7" in err
