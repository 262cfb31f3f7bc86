"""Experiment batches: outputs, Wilson summary, paired comparisons, determinism across worker counts."""

import csv
from pathlib import Path

import pytest

from stack.runtime.batch.experiment import run_experiment
from stack.runtime.missions import parse_experiment

SPEC = parse_experiment({
    "name": "tiny", "trials": 2, "worlds": ["straight"], "timeout_s": 3.0, "world_seed_offset": 10_000,
    "cells": [{"prediction": "none", "v_max": 3.0, "latency": "budget"},
              {"prediction": "oracle", "v_max": 3.0, "latency": "budget"}],
    "comparisons": [{"a": "none @ 3 m/s", "b": "oracle @ 3 m/s"}],
})


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "trials.csv").open() as f:
        return list(csv.DictReader(f))


def test_batch_writes_csv_summary_and_plot(tmp_path: Path) -> None:
    result = run_experiment(SPEC, tmp_path / "a", workers=2)
    cells = result.cells
    rows = _rows(tmp_path / "a")
    assert [(r["cell"], r["trial"]) for r in rows] == [("0", "0"), ("0", "1"), ("1", "0"), ("1", "1")]
    assert {r["world"] for r in rows} == {"straight:10000", "straight:10001"}
    assert len(cells) == 2 and all(c.n == 2 for c in cells)
    for c in cells:
        assert 0.0 <= c.ci_low <= c.rate <= c.ci_high <= 1.0
    md = (tmp_path / "a" / "summary.md").read_text()
    assert "95% Wilson CI" in md and "none @ 3 m/s" in md
    assert (tmp_path / "a" / "success.png").stat().st_size > 1000
    assert (tmp_path / "a" / "summary.csv").read_text().startswith("label,prediction,v_max")
    assert len(list((tmp_path / "a" / "logs").glob("*.jsonl"))) == 4
    # the named comparison, over both trials, from the rows as written
    (comp,) = result.comparisons
    assert (comp.a, comp.b, comp.pairs) == ("none @ 3 m/s", "oracle @ 3 m/s", 2)
    ok = {(r["cell"], r["trial"]): r["outcome"] == "success" for r in rows}
    assert comp.both == sum(ok[("0", t)] and ok[("1", t)] for t in ("0", "1"))
    assert comp.both + comp.a_only + comp.b_only + comp.neither == 2
    assert result.pairing_errors == [] and "Paired: every cell ran the same world and seed" in md
    assert "## Paired comparisons" in md and "| none @ 3 m/s | oracle @ 3 m/s | 2 |" in md
    assert (tmp_path / "a" / "comparisons.csv").read_text().startswith("a,b,pairs,both,a_only,b_only")


def test_batch_is_deterministic_whatever_the_worker_count(tmp_path: Path) -> None:
    run_experiment(SPEC, tmp_path / "one", workers=1, keep_logs=False)
    run_experiment(SPEC, tmp_path / "two", workers=2, keep_logs=False)
    keys = ("cell", "trial", "world", "outcome", "path_length_m", "replans")
    one = [tuple(r[k] for k in keys) for r in _rows(tmp_path / "one")]
    two = [tuple(r[k] for k in keys) for r in _rows(tmp_path / "two")]
    assert one == two


def test_speed_sweep_plot_only_for_sweeps(tmp_path: Path) -> None:
    from stack.runtime.batch.experiment import CellSummary, plot_speed_sweep

    def cell(mode: str, v: float, k: int) -> CellSummary:
        return CellSummary(label=f"{mode} @ {v}", prediction=mode, v_max=v, successes=k, n=10, rate=k / 10,
                           ci_low=max(k / 10 - 0.2, 0.0), ci_high=min(k / 10 + 0.2, 1.0),
                           mean_time_to_goal_s=None, outcomes={"success": k})

    sweep = [cell(m, v, k) for m in ("none", "zero-shot") for v, k in ((2.0, 9), (3.0, 7), (4.0, 4))]
    assert plot_speed_sweep(tmp_path / "s.png", SPEC, sweep)
    assert (tmp_path / "s.png").stat().st_size > 1000
    assert not plot_speed_sweep(tmp_path / "t.png", SPEC, sweep[:2])  # two speeds: not a sweep
    assert not (tmp_path / "t.png").exists()


def test_summary_reports_the_dt_failure_rate_of_successful_trials() -> None:
    from stack.runtime.batch.experiment import DT_FAILURE_LIMIT, summarise

    rows = [{"cell": 0, "outcome": "success", "time_to_goal_s": 5.0, "dt_failure_rate": 0.0},
            {"cell": 0, "outcome": "success", "time_to_goal_s": 5.0, "dt_failure_rate": 0.2},
            {"cell": 0, "outcome": "collision", "dt_failure_rate": 0.9},  # a failure: not counted
            {"cell": 1, "outcome": "collision", "dt_failure_rate": 0.1}]
    none, oracle = summarise(SPEC, rows)
    assert none.mean_dt_failure_rate == 0.1
    assert none.dt_failure_over_limit == 0.5 and 0.0 < DT_FAILURE_LIMIT < 0.2
    assert oracle.mean_dt_failure_rate is None and oracle.dt_failure_over_limit is None  # no successes


def test_aborted_and_interrupted_trials_are_left_out_of_the_rate_and_the_pairs() -> None:
    from stack.runtime.batch.experiment import compare_cells, summarise

    spec = SPEC
    rows = [{"cell": 0, "trial": 0, "world": "w", "seed": 0, "outcome": "success", "time_to_goal_s": 5.0},
            {"cell": 0, "trial": 1, "world": "w", "seed": 1, "outcome": "aborted"},
            {"cell": 0, "trial": 2, "world": "w", "seed": 2, "outcome": "interrupted"},
            {"cell": 1, "trial": 0, "world": "w", "seed": 0, "outcome": "collision"},
            {"cell": 1, "trial": 1, "world": "w", "seed": 1, "outcome": "success", "time_to_goal_s": 6.0},
            {"cell": 1, "trial": 2, "world": "w", "seed": 2, "outcome": "success", "time_to_goal_s": 6.0}]
    none, oracle = summarise(spec, rows)
    assert (none.n, none.successes, none.rate, none.not_run, none.outcomes) == (1, 1, 1.0, 2, {"success": 1})
    assert (oracle.n, oracle.not_run) == (3, 0)
    (c,) = compare_cells(spec, rows)
    assert (c.pairs, c.a_only, c.b_only) == (1, 1, 0)  # only trial 0 ran to an outcome in both cells


def test_trials_csv_holds_the_dt_solve_counts(tmp_path: Path) -> None:
    run_experiment(SPEC, tmp_path / "a", workers=1, keep_logs=False)
    for r in _rows(tmp_path / "a"):
        solves, failures = int(r["dt_solves"]), int(r["dt_failures"])
        assert solves > 0 and 0 <= failures <= solves
        assert float(r["dt_failure_rate"]) == pytest.approx(failures / solves, abs=1e-4)
    assert "DT failure rate" in (tmp_path / "a" / "summary.md").read_text()


def test_summarise_only_rewrites_the_summary_from_trials_csv(tmp_path: Path) -> None:
    """A batch's trials.csv re-summarised with comparisons added to the file gives the same cells
    and the comparison, running nothing; a file with other cells is refused."""
    import dataclasses

    from stack.runtime.batch.experiment import resummarise

    plain = dataclasses.replace(SPEC, comparisons=())
    ran = run_experiment(plain, tmp_path / "a", workers=1, keep_logs=False)
    assert not (tmp_path / "a" / "comparisons.csv").exists()
    again = resummarise(SPEC, tmp_path / "a")
    assert again.cells == ran.cells
    (comp,) = again.comparisons
    assert comp.pairs == 2 and "re-summarised from trials.csv" in (tmp_path / "a" / "summary.md").read_text()
    assert (tmp_path / "a" / "comparisons.csv").is_file()
    other = parse_experiment({"name": "other", "trials": 2, "worlds": ["straight"],
                              "cells": [{"prediction": "oracle", "v_max": 4.0}, {"prediction": "none", "v_max": 3.0}]})
    with pytest.raises(ValueError, match="is not cell 0 of other"):
        resummarise(other, tmp_path / "a")
