"""Trials: outcomes, errors never escape, aborts, the JSON the CLI prints, the replayable log."""

import json
from pathlib import Path

import pytest

from stack.cli import main
from stack.core import InvalidPoseError, UnknownNameError
from stack.runtime.control_cycle import ControlCycle
from stack.runtime.loop import Controls, LiveStatus
from stack.runtime.missions import MissionWorld, TrialSpec
from stack.runtime.outcome import Outcome
from stack.runtime.telemetry import read_records
from stack.runtime.trial import run_trial

SHORT = TrialSpec(world=MissionWorld(generator="straight", seed=3), v_max=3.0, timeout_s=4.0, latency="budget")


def test_a_stage_exception_ends_the_trial_as_error_with_its_traceback(tmp_path: Path, monkeypatch) -> None:
    def boom(self, *args, **kwargs):
        raise RuntimeError("planner exploded")

    monkeypatch.setattr(ControlCycle, "run", boom)
    result = run_trial(SHORT, log_path=tmp_path / "t.jsonl")
    assert result.outcome is Outcome.ERROR
    assert "planner exploded" in result.message and "Traceback" in result.message
    last = list(read_records(tmp_path / "t.jsonl"))[-1]
    assert last["kind"] == "result" and last["outcome"] == "error" and "planner exploded" in last["message"]


def test_abort_and_observer() -> None:
    controls = Controls()
    seen: list[LiveStatus] = []

    def watch(s: LiveStatus) -> None:
        seen.append(s)
        if s.t_s >= 1.0:
            controls.abort = True

    result = run_trial(SHORT, controls=controls, observer=watch)
    assert result.outcome is Outcome.ABORTED
    assert 1.0 <= result.metrics.duration_s <= 1.3
    assert seen and seen[-1].v_max == 3.0 and seen[-1].observed_map is not None


def test_end_of_a_simulated_trial_is_aborted() -> None:
    controls = Controls()

    def watch(s: LiveStatus) -> None:
        if s.t_s >= 1.0:
            controls.end = True  # the operator's end: in simulation the ground truth judges, so aborted

    result = run_trial(SHORT, controls=controls, observer=watch)
    assert result.outcome is Outcome.ABORTED and result.message == "ended by the operator"
    assert 1.0 <= result.metrics.duration_s <= 1.3


def test_estop_brakes_and_holds() -> None:
    controls = Controls()
    speeds: list[float] = []

    def watch(s: LiveStatus) -> None:
        if s.t_s >= 3.0:
            controls.estop = True
        if s.t_s >= 3.6:
            speeds.append(s.speed_mps)

    spec = TrialSpec(world=SHORT.world, v_max=3.0, timeout_s=5.0, latency="budget")
    result = run_trial(spec, controls=controls, observer=watch)
    assert result.outcome in (Outcome.TIMEOUT, Outcome.PLANNER_FAILURE)
    assert result.metrics.max_speed_mps > 1.0  # it was moving before the e-stop
    assert speeds and max(speeds) < 0.05  # and stood still after it


def test_the_log_records_each_estop_and_clear_and_the_outcome(tmp_path: Path) -> None:
    controls = Controls()
    changed: list[float] = []  # when the observer engaged or released the e-stop [s]

    def watch(s: LiveStatus) -> None:
        engage = 1.0 <= s.t_s < 2.0 or 3.0 <= s.t_s < 3.5  # two e-stops, each cleared
        if engage != controls.estop:
            changed.append(s.t_s)
        controls.estop = engage

    log = tmp_path / "estops.jsonl"
    result = run_trial(TrialSpec(world=SHORT.world, v_max=3.0, timeout_s=4.0, latency="budget"), controls=controls,
                       observer=watch, log_path=log)
    events = [r for r in read_records(log) if r["kind"] == "event"]
    marks = [(e["what"], e["t"]) for e in events if e["what"] in ("estop", "estop_clear")]
    assert [w for w, _ in marks] == ["estop", "estop_clear", "estop", "estop_clear"]
    assert len(changed) == 4 and all(0 <= t - c <= 0.021 for (_, t), c in zip(marks, changed, strict=True))  # next tick
    assert events[-1]["what"] == "outcome" and events[-1]["outcome"] == result.outcome.value


def test_bad_input_fails_before_anything_runs() -> None:
    with pytest.raises(UnknownNameError, match="valid:"):
        run_trial(TrialSpec(world=MissionWorld(generator="mazee", seed=0)))
    with pytest.raises(UnknownNameError, match="prediction mode"):
        run_trial(TrialSpec(world=SHORT.world, prediction="clairvoyant"))
    with pytest.raises(InvalidPoseError, match="start"):
        run_trial(TrialSpec(world=MissionWorld(map="small_house", start=(100.0, 100.0, 0.0), goal=(0.0, 0.0))))


def test_cli_json_has_the_documented_fields(tmp_path: Path, capsys) -> None:
    log = tmp_path / "cli.jsonl"
    rc = main(["trial", "--world", "straight:3", "--v-max", "3", "--timeout", "3", "--latency", "budget",
               "--json", "--log", str(log)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("outcome", "time_to_goal_s", "path_length_m", "max_speed_mps", "min_clearance_m"):
        assert key in out
    assert out["outcome"] in {o.value for o in Outcome}
    kinds = {r["kind"] for r in read_records(log)}
    assert {"header", "poses", "map", "plan", "result"} <= kinds


def test_cli_bad_input_is_a_clear_error(capsys) -> None:
    assert main(["trial", "--map", "small_house", "--start", "1,2", "--goal", "3,4"]) == 2
    assert "--start must be 3 comma-separated numbers" in capsys.readouterr().err
