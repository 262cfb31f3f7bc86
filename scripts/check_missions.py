"""Every shipped single-trial mission, run as a user runs it (``prednav trial --mission F``, its own
prediction, speed, seed and latency mode), ``--runs`` times each: a shipped mission must reach its
goal in its own default mode. A figure, not a test (measured latencies make a run vary):

    python scripts/check_missions.py [--runs 3] [--json docs/results/missions.json]

Experiment files (``[[cells]]`` / ``[matrix]``) are left out: they are batches, summarised by
``prednav experiment``. Runs one trial at a time, and wants an otherwise idle machine: with
measured latencies a loaded CPU makes every stage slower, and the car plans late.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"


def single_missions() -> list[Path]:
    """The mission files that are one trial each (experiments hold cells or a matrix)."""
    return [p for p in sorted(MISSIONS.glob("*.toml"))
            if "[[cells]]" not in (t := p.read_text()) and "[matrix]" not in t]


def run_once(path: Path) -> dict[str, Any]:
    out = subprocess.run([sys.executable, "-m", "stack.cli", "trial", "--mission", str(path), "--json",
                          "--no-record"], capture_output=True, text=True, cwd=ROOT, timeout=900,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        res = json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {"outcome": "error", "reason": (out.stderr or out.stdout)[-300:]}
    return {k: res.get(k) for k in ("outcome", "reason", "time_to_goal_s", "min_clearance_m", "realtime_factor",
                                    "plan_failures", "dt_failure_rate")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3, help="runs per mission (default 3)")
    ap.add_argument("--json", type=Path, help="write the results here")
    args = ap.parse_args()
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    paths = single_missions()
    results: dict[str, list[dict[str, Any]]] = {p.stem: [] for p in paths}
    with tqdm(total=len(paths) * args.runs, unit="trial") as bar:
        for p in paths:
            for _ in range(args.runs):
                bar.set_postfix_str(p.stem)
                results[p.stem].append(run_once(p))
                bar.update()
    table = [f"| mission | success | outcomes (runs: {args.runs}) |", "|---|---|---|"]
    for name, runs in results.items():
        ok = sum(r["outcome"] == "success" for r in runs)
        table.append(f"| {name} | {ok}/{len(runs)} | {', '.join(str(r['outcome']) for r in runs)} |")
    sys.stdout.write("\n".join(table) + "\n")
    if args.json:
        args.json.write_text(json.dumps({"runs": args.runs, "cpus": os.cpu_count(), "missions": results},
                                        indent=2) + "\n")
    failing = [n for n, runs in results.items() if any(r["outcome"] != "success" for r in runs)]
    if failing:
        sys.stderr.write("not every run reached the goal: " + ", ".join(failing) + "\n")
        sys.exit(1)


if __name__ == "__main__":
    main()
