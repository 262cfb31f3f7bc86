"""Route-paired comparison of two experiment outputs over the same fixed routes.

    python scripts/route_paired.py BEFORE_DIR AFTER_DIR --step K [--prediction MODE]

AFTER's trial k ran route k * K of BEFORE's route list (a subset file such as
missions/buildings_known40.toml takes every third route of missions/buildings.toml: K = 3).
Prints the 2x2 table of outcomes, the exact McNemar p-value and the mean difference in time to
goal (AFTER - BEFORE) over routes both finish, with a 95 % bootstrap interval. The trials' seeds
may differ, so this pairs routes, not whole trials (docs/results.md, "Real buildings").
"""

from __future__ import annotations

import argparse
import csv
import random
import statistics
import sys
from math import comb
from pathlib import Path


def mcnemar(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value of b and c discordant pairs."""
    n = b + c
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(comb(n, i) for i in range(min(b, c) + 1)) / 2**n)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path, help="experiment output dir (its trials.csv)")
    ap.add_argument("after", type=Path, help="experiment output dir over a subset of the same routes")
    ap.add_argument("--step", type=int, default=1, help="AFTER's route k is BEFORE's route k * STEP")
    ap.add_argument("--prediction", help="only BEFORE's rows of this prediction mode")
    args = ap.parse_args(argv)
    with (args.before / "trials.csv").open() as f:
        before = [r for r in csv.DictReader(f) if args.prediction in (None, r["prediction"])]
    with (args.after / "trials.csv").open() as f:
        after = list(csv.DictReader(f))
    both = only_after = only_before = neither = 0
    diffs: list[float] = []
    for k, row in enumerate(after):
        old = before[k * args.step]
        ok0, ok1 = old["outcome"] == "success", row["outcome"] == "success"
        if ok0 and ok1:
            both += 1
            diffs.append(float(row["time_to_goal_s"]) - float(old["time_to_goal_s"]))
        elif ok1:
            only_after += 1
        elif ok0:
            only_before += 1
        else:
            neither += 1
    rng = random.Random(0)
    boots = sorted(statistics.mean(rng.choices(diffs, k=len(diffs))) for _ in range(2000)) if diffs else []
    line = (f"both {both}, only after {only_after}, only before {only_before}, neither {neither}; "
            f"exact McNemar p = {mcnemar(only_after, only_before):.3g}")
    if diffs:
        line += (f"; time to goal after - before over {both}: {statistics.mean(diffs):+.2f} s "
                 f"(95% bootstrap CI [{boots[50]:+.2f}, {boots[1949]:+.2f}])")
    sys.stdout.write(line + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
