"""The batch-throughput figure of ``prednav bench``: a real batch through the experiment runner."""

from __future__ import annotations

import pytest

from stack.runtime.tools.bench import throughput


def test_throughput_runs_the_batch_and_derives_its_rates_from_it() -> None:
    seen: list[dict] = []
    doc = throughput.batch_throughput(trials_per_cell=2, workers=2, progress=seen.append,
                                      cells=(("none", 2.0),), worlds=["straight"])  # short, for the test
    assert doc["trials"] == 2 == len(seen) and doc["workers"] == 2
    assert doc["trials_per_min"] == pytest.approx(2 / doc["wall_s"] * 60, rel=0.01)
    assert doc["projected_400_trials_min"] == pytest.approx(400 / doc["trials_per_min"], rel=0.01)
    assert 0 < doc["worker_busy_share"] <= 1  # the trials' loop time cannot exceed workers x wall
    assert doc["successes"] == sum(r["outcome"] == "success" for r in seen)
