"""MCAP export of trial logs: a real trial's log read back with the mcap reader (topics, Foxglove
schemas, message counts against the log's records, time order, grid geometry), the CLI and the
REST endpoint giving the same bytes, and the log checks (schema_version, header, torn lines)."""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

from server.app import create_app
from server.settings import Settings
from server.tables import Trial
from stack.cli import main
from stack.core import OccupancyGrid, Pose2D
from stack.core.errors import LogFormatError
from stack.runtime.loop import Controls, LiveStatus
from stack.runtime.missions import MissionWorld, TrialSpec
from stack.runtime.telemetry import LOG_SCHEMA_VERSION, TelemetryWriter, decode_grid, read_records
from stack.runtime.tools.mcap_export import McapExportConfig, export_mcap
from stack.runtime.trial import run_trial

# A short generated world, fixed latency budgets; the oracle predictor gives prediction records.
SPEC = TrialSpec(world=MissionWorld(generator="straight", seed=3), v_max=3.0, timeout_s=4.0, latency="budget",
                 prediction="oracle")

FOXGLOVE = {
    "/truth": "foxglove.Grid", "/map": "foxglove.Grid", "/prediction": "foxglove.Grid",
    "/tf": "foxglove.FrameTransform", "/pose": "foxglove.PoseInFrame", "/route": "foxglove.SceneUpdate",
    "/goal": "foxglove.SceneUpdate", "/plan/rrt": "foxglove.SceneUpdate", "/plan/smoothed": "foxglove.SceneUpdate",
    "/plan/trajectory": "foxglove.SceneUpdate", "/events": "foxglove.Log",
}
JSON = {"/command": "prednav.Command", "/state": "prednav.VehicleState", "/plan/status": "prednav.PlanStatus",
        "/stage_timings": "prednav.StageTimings", "/result": "prednav.Result"}


class JsonDecoderFactory(McapDecoderFactory):
    """The reader's decoder for JSON channels (the mcap package ships only the protobuf one)."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Callable[[bytes], Any] | None:
        return json.loads if message_encoding == "json" else None


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real trial's log, with a v_max and a goal change (event records) at t = 1 s."""
    path = tmp_path_factory.mktemp("mcap") / "trial.jsonl"
    controls = Controls()
    sent: list[bool] = []

    def watch(s: LiveStatus) -> None:
        if s.t_s >= 1.0 and not sent:
            sent.append(True)
            controls.v_max = 2.5
            controls.goal_xy = s.goal_xy
    run_trial(SPEC, log_path=path, controls=controls, observer=watch)
    return path


@pytest.fixture(scope="module")
def exported(trial_log: Path) -> Path:
    out = trial_log.with_suffix(".mcap")
    export_mcap(trial_log, out)
    return out


def read_back(path: Path) -> tuple[dict[str, str], list[tuple[str, int, Any]], Any]:
    """(schema per topic, [(topic, log_time, decoded)] in file order, summary), CRCs validated."""
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[ProtobufDecoderFactory(), JsonDecoderFactory()])
        summary = reader.get_summary()
        messages = [(channel.topic, message.log_time, decoded)
                    for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False)]
    schemas = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
    return schemas, messages, summary


def test_a_trial_log_reads_back_in_foxglove_schemas_with_one_message_per_record(
        trial_log: Path, exported: Path) -> None:
    records = list(read_records(trial_log))
    kinds = Counter(r["kind"] for r in records)
    rows = [row for r in records if r["kind"] == "poses" for row in r["rows"]]
    events = [r for r in records if r["kind"] == "event"]
    assert records[0]["schema_version"] == LOG_SCHEMA_VERSION
    assert kinds["map"] and kinds["prediction"] and kinds["plan"]
    assert {e["what"] for e in events} == {"v_max", "goal", "outcome"}

    schemas, messages, summary = read_back(exported)
    assert {t: s for t, s in schemas.items() if t in FOXGLOVE} == FOXGLOVE
    assert {t: s for t, s in schemas.items() if t in JSON} == JSON
    assert set(schemas) == set(FOXGLOVE) | set(JSON)
    assert sum(s.startswith("foxglove.") for s in schemas.values()) >= 6
    counts = Counter(topic for topic, _, _ in messages)
    assert counts == {
        "/truth": 1, "/route": 1, "/goal": 1 + sum(e["what"] == "goal" for e in events), "/result": 1,
        "/map": kinds["map"], "/prediction": kinds["prediction"],
        "/tf": len(rows), "/pose": len(rows), "/command": len(rows), "/state": len(rows),
        "/plan/rrt": kinds["plan"], "/plan/smoothed": kinds["plan"], "/plan/trajectory": kinds["plan"],
        "/plan/status": kinds["plan"], "/stage_timings": kinds["plan"] + kinds["map"],
        "/events": len(events) + 1,
    }
    assert summary.statistics.message_count == len(messages)

    times = [t for _, t, _ in messages]
    assert times == sorted(times), "messages are not in log-time order"
    for topic in schemas:
        own = [t for top, t, _ in messages if top == topic]
        assert own == sorted(own), f"{topic} is not in log-time order"
    assert [t for top, t, _ in messages if top == "/map"] == [round(r["t"] * 1e9) for r in records
                                                              if r["kind"] == "map"]
    assert [t for top, t, _ in messages if top == "/tf"] == [round(row[0] * 1e9) for row in rows]


def test_grids_keep_the_logs_cells_cell_size_and_origin(trial_log: Path, exported: Path) -> None:
    logged = [decode_grid(r["grid"]) for r in read_records(trial_log) if r["kind"] == "map"]
    _, messages, _ = read_back(exported)
    grids = [m for topic, _, m in messages if topic == "/map"]
    for grid, msg in zip(logged, grids, strict=True):
        assert msg.frame_id == "map"
        assert msg.column_count == grid.width and len(msg.data) // msg.row_stride == grid.height
        assert msg.cell_size.x == msg.cell_size.y == pytest.approx(grid.resolution)
        assert (msg.pose.position.x, msg.pose.position.y) == pytest.approx((grid.origin.x, grid.origin.y))
        field = {f.name: f for f in msg.fields}["occupancy"]
        cells = np.frombuffer(msg.data, dtype=np.int8).reshape(grid.height, msg.row_stride)
        codes = cells[:, field.offset::msg.cell_stride]
        np.testing.assert_array_equal(codes, grid.data)
        red = cells[:, {f.name: f for f in msg.fields}["red"].offset::msg.cell_stride].view(np.uint8)
        assert (red[grid.data == 0] == 255).all() and (red[grid.data == 100] == 0).all()  # free white, walls black


def test_grids_as_codes_only(trial_log: Path, tmp_path: Path) -> None:
    first = next(decode_grid(r["grid"]) for r in read_records(trial_log) if r["kind"] == "map")
    out = export_mcap(trial_log, tmp_path / "codes.mcap", McapExportConfig(grid_colours=False)).path
    grid = next(m for topic, _, m in read_back(out)[1] if topic == "/map")
    assert [f.name for f in grid.fields] == ["occupancy"] and grid.cell_stride == 1
    np.testing.assert_array_equal(np.frombuffer(grid.data, dtype=np.int8).reshape(first.data.shape), first.data)


def test_the_car_pose_is_map_to_base_link(trial_log: Path, exported: Path) -> None:
    rows = [row for r in read_records(trial_log) if r["kind"] == "poses" for row in r["rows"]]
    _, messages, _ = read_back(exported)
    tfs = [m for topic, _, m in messages if topic == "/tf"]
    for row, tf in zip(rows, tfs, strict=True):
        assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "base_link")
        yaw = 2 * np.arctan2(tf.rotation.z, tf.rotation.w)
        assert (tf.translation.x, tf.translation.y, yaw) == pytest.approx((row[1], row[2], row[3]), abs=1e-9)
    commands = [m for topic, _, m in messages if topic == "/command"]
    assert [(c["speed_mps"], c["steering_rad"], c["brake"]) for c in commands] == [
        (row[6], row[7], bool(row[8])) for row in rows]


def test_cli_and_rest_endpoint_give_the_same_file(trial_log: Path, exported: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli.mcap"
    assert main(["log", "export", str(trial_log), "--mcap", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert out.read_bytes() == exported.read_bytes()
    assert report["mcap_bytes"] == out.stat().st_size and report["topics"]["/map"]["schema"] == "foxglove.Grid"

    app = create_app(Settings(home=tmp_path / "home", token="mcap-export-test-token", start_worker=False))
    with TestClient(app) as client:
        with app.state.sessions() as s:
            with_log = Trial(state="done", world="straight:3", v_max=3.0, prediction="oracle", config={},
                             log_path=str(trial_log))
            without = Trial(state="queued", world="straight:3", v_max=3.0, prediction="none", config={})
            s.add_all([with_log, without])
            s.commit()
            ids = with_log.id, without.id
        r = client.get(f"/api/trials/{ids[0]}/log.mcap")
        assert r.status_code == 200, r.text
        assert r.content == exported.read_bytes()
        assert f'filename="trial-{ids[0]}.mcap"' in r.headers["content-disposition"]
        assert client.get(f"/api/trials/{ids[1]}/log.mcap").status_code == 404  # no log yet
        assert client.get("/api/trials/999/log.mcap").status_code == 404  # no such trial


def _grid() -> OccupancyGrid:
    data = np.full((4, 6), -1, dtype=np.int8)
    data[1, 2], data[2, 3] = 100, 0
    return OccupancyGrid(data, 0.1, Pose2D(-1.0, 2.0, 0.0))


def _log(path: Path, records: list[tuple[str, float, dict[str, Any]]]) -> Path:
    with TelemetryWriter(path) as w:
        for kind, t, fields in records:
            w.write(kind, t, **fields)
    return path


def test_the_exporter_checks_the_header_and_its_schema_version(tmp_path: Path) -> None:
    with pytest.raises(LogFormatError, match="schema_version 99"):
        export_mcap(_log(tmp_path / "new.jsonl", [("header", 0.0, {"schema_version": 99})]), tmp_path / "o.mcap")
    with pytest.raises(LogFormatError, match="first record is not a header"):
        export_mcap(_log(tmp_path / "nohead.jsonl", [("map", 0.1, {"grid": _grid()})]), tmp_path / "o.mcap")
    legacy = export_mcap(_log(tmp_path / "old.jsonl", [("header", 0.0, {"goal": [1.0, 2.0]}),
                                                       ("map", 0.1, {"grid": _grid(), "stamp": 0.0})]),
                         tmp_path / "old.mcap")
    assert legacy.schema_version == 0 and legacy.topics["/map"].messages == 1  # a log from before versioning


def test_a_torn_last_line_exports_what_came_before_it(tmp_path: Path) -> None:
    path = _log(tmp_path / "torn.jsonl", [("header", 0.0, {"schema_version": 1}),
                                         ("map", 0.1, {"grid": _grid(), "stamp": 0.0})])
    with path.open("a") as f:
        f.write('{"kind":"map","t":0.4,"grid":{"resol')  # the trial was cut off mid-write
    result = export_mcap(path, tmp_path / "torn.mcap")
    assert result.records == {"header": 1, "map": 1}
    with path.open("a") as f:
        f.write('\n{"kind":"event","t":0.5,"what":"x"}\n')  # ... but a bad line before others is an error
    with pytest.raises(LogFormatError, match="line 3 is not a JSON record"):
        export_mcap(path, tmp_path / "torn.mcap")


def test_records_out_of_order_come_out_in_time_order_within_the_window(tmp_path: Path) -> None:
    rows = [[0.5 + 0.02 * k, 0.1 * k, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0] for k in range(10)]
    # a pose batch is written after the maps of its time span (as the recorder does, at its 10th row)
    records = [("header", 0.0, {"schema_version": 1}), ("map", 0.52, {"grid": _grid(), "stamp": 0.5}),
               ("map", 0.9, {"grid": _grid(), "stamp": 0.8}), ("poses", 0.5, {"rows": rows})]
    path = _log(tmp_path / "late.jsonl", records)
    _, messages, _ = read_back(export_mcap(path, tmp_path / "late.mcap").path)
    times = [t for _, t, _ in messages]
    assert times == sorted(times) and len([1 for topic, _, _ in messages if topic == "/tf"]) == 10
    with pytest.raises(LogFormatError, match="behind"):  # the map at 0.52 s is out before the 0.5 s pose comes
        export_mcap(path, tmp_path / "late2.mcap", McapExportConfig(reorder_window_s=0.05))


def test_non_finite_numbers_become_null_on_json_channels(tmp_path: Path) -> None:
    path = _log(tmp_path / "inf.jsonl", [("header", 0.0, {"schema_version": 1}),
                                        ("result", 1.0, {"outcome": "timeout", "min_clearance_m": float("inf")})])
    assert "Infinity" in path.read_text()  # the log's writer allows them; JSON channels may not
    _, messages, _ = read_back(export_mcap(path, tmp_path / "inf.mcap").path)
    result = next(m for topic, _, m in messages if topic == "/result")
    assert result["min_clearance_m"] is None and result["outcome"] == "timeout"
