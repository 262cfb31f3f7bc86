"""TrialRecorder: the one bookkeeper of simulated and hardware trials.

The same reports give the same metrics whether or not a log is written and whether its output
runs at once (simulation) or on the car's writer thread (WallClock.post); the unknown and
predicted shares count a plan's DT knots on the maps that plan was made on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stack.core import FREE, OCCUPIED, UNKNOWN, DriveCommand, OccupancyGrid, Pose2D, State
from stack.core.config import StackConfig
from stack.runtime.control_cycle import ControlCycle, CycleResult
from stack.runtime.latency import LatencyRecorder
from stack.runtime.onboard import WallClock
from stack.runtime.recorder import LiveStatus, MapUpdate, TrialRecorder
from stack.runtime.telemetry import TelemetryWriter, decode_grid, read_records

ORIGIN = Pose2D(-2.0, -4.0, 0.0)


def hall(value: int = FREE) -> OccupancyGrid:
    return OccupancyGrid.filled((160, 400), value, 0.05, ORIGIN)  # 20 x 8 m


@pytest.fixture(scope="module")
def cycle() -> CycleResult:
    result = ControlCycle(StackConfig(), np.random.default_rng(0)).run(hall(), State(0.0, 0.0, 2.0, 0.0, 0.0),
                                                                      (15.0, 0.0), 3.0, 0.0)
    assert result.ok and result.trajectory is not None
    return result


def feed(recorder: TrialRecorder, cycle: CycleResult) -> None:
    """One scripted trial: a map, a plan, 25 ticks driving along x at 2 m/s, a status."""
    observed, planning = hall(UNKNOWN), hall()
    recorder.map(0.1, MapUpdate(observed, planning, 0.0, 0.002))
    recorder.cycle(cycle, observed, planning)
    command = DriveCommand(2.0, 0.0)
    for k in range(25):
        t = 0.02 * k
        truth = State(2.0 * t, 0.01 * k, 2.0, 0.0, 0.0)
        recorder.tracking(t, truth, cycle)
        recorder.sample(t, truth, command, 1.0 - 0.01 * k)
    recorder.event(0.3, "v_max", v_max=2.5)
    recorder.status(0.4, State(0.8, 0.0, 2.0, 0.0, 0.0), v_max=3.0, goal_xy=(15.0, 0.0), observed=observed,
                    planning=planning, command=command)


def recorder(telemetry: TelemetryWriter | None = None, post=None, seen: list | None = None) -> TrialRecorder:
    latency = LatencyRecorder("budget")
    observer = seen.append if seen is not None else None
    if post is None:
        return TrialRecorder(telemetry, observer, latency)
    return TrialRecorder(telemetry, observer, latency, post=post)


def metrics(r: TrialRecorder):
    return r.metrics(duration_s=0.5, wall_s=0.1, recoveries=0, time_to_goal_s=None)


def test_identical_reports_give_identical_metrics(tmp_path: Path, cycle: CycleResult) -> None:
    bare, logged = recorder(), recorder(TelemetryWriter(tmp_path / "a.jsonl"))
    feed(bare, cycle)
    feed(logged, cycle)
    m = metrics(bare)
    assert m == metrics(logged)
    assert m.replans == 1 and m.plan_failures == 0
    assert m.path_length_m == pytest.approx(24 * np.hypot(0.04, 0.01))
    assert m.max_speed_mps == m.mean_speed_mps == 2.0
    assert m.min_clearance_m == pytest.approx(0.76)
    assert m.max_tracking_error_m > 0.0 and set(m.stage_latency) == set(cycle.stage_s)
    # every knot lies in unknown space of the observed map and in free space of the planning map
    assert m.unknown_share == 1.0 and m.predicted_share == 1.0


def test_shares_without_a_prediction(cycle: CycleResult) -> None:
    r = recorder()
    observed = hall(UNKNOWN)
    r.cycle(cycle, observed, observed)  # "none": the observed map is the planning map
    m = metrics(r)
    assert (m.unknown_share, m.predicted_share) == (1.0, 0.0)
    r.cycle(cycle, hall(), hall())
    assert metrics(r).unknown_share == 0.5


def test_predicted_share_splits_into_occupied_and_free(cycle: CycleResult) -> None:
    """Only predicted-occupied cells can change a plan (unknown is free to the planner): the two
    are counted apart, and they add up to predicted_share."""
    observed = hall(UNKNOWN)
    planning = hall()
    x = cycle.trajectory.states[:, 0]
    half = float(np.median(x))  # the planning map predicts occupied beyond the trajectory's median x
    col = int((half - ORIGIN.x) / planning.resolution)
    data = planning.data.copy()
    data[:, col:] = OCCUPIED
    planning = OccupancyGrid(data, planning.resolution, ORIGIN)
    r = recorder()
    r.cycle(cycle, observed, planning)
    m = metrics(r)
    occupied = planning.values_at(cycle.trajectory.states[:, :2], outside=UNKNOWN) == OCCUPIED
    assert 0.0 < m.predicted_occupied_share < 1.0
    assert m.predicted_occupied_share == pytest.approx(occupied.mean())
    assert m.predicted_free_share == pytest.approx(1.0 - occupied.mean())
    assert m.predicted_occupied_share + m.predicted_free_share == pytest.approx(m.predicted_share)


def test_the_writer_thread_writes_the_same_log(tmp_path: Path, cycle: CycleResult) -> None:
    direct = TelemetryWriter(tmp_path / "direct.jsonl")
    r = recorder(direct)
    feed(r, cycle)
    r.result(0.5, {"outcome": "success"})
    direct.close()
    clock, threaded, seen = WallClock(), TelemetryWriter(tmp_path / "threaded.jsonl"), []
    r2 = recorder(threaded, post=clock.post, seen=seen)
    clock.start()
    feed(r2, cycle)
    r2.result(0.5, {"outcome": "success"})
    clock.close()  # drains the writer thread
    threaded.close()
    assert metrics(r2) == metrics(r)
    assert (tmp_path / "threaded.jsonl").read_text() == (tmp_path / "direct.jsonl").read_text()
    records = list(read_records(tmp_path / "threaded.jsonl"))
    assert [rec["kind"] for rec in records] == ["map", "prediction", "plan", "poses", "poses", "event", "poses",
                                                "result"]
    assert np.array_equal(decode_grid(records[0]["grid"]).data, hall(UNKNOWN).data)
    assert sum(len(rec["rows"]) for rec in records if rec["kind"] == "poses") == 25
    assert len(seen) == 1 and isinstance(seen[0], LiveStatus) and seen[0].distance_to_goal_m == 14.2


def test_dt_failure_rate_counts_failed_solves_over_all_solves(cycle: CycleResult) -> None:
    import dataclasses

    r = recorder()
    assert metrics(r).dt_failure_rate == 0.0  # no solve yet
    r.cycle(cycle, hall(), hall())  # one solve, succeeded
    r.cycle(dataclasses.replace(cycle, dt_solves=2, dt_failures=1), hall(), hall())  # rescued by the retry
    r.cycle(dataclasses.replace(cycle, dt_solves=2, dt_failures=2), hall(), hall())  # both failed
    m = metrics(r)
    assert (m.dt_solves, m.dt_failures) == (5, 3)
    assert m.dt_failure_rate == pytest.approx(0.6)
