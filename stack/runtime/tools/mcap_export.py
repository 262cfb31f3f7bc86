"""A trial's JSON-lines log as MCAP with Foxglove's well-known schemas (``prednav log export``).

The log (stack/runtime/telemetry.py, record schema in docs/log_format.md) is read once, record by
record; each record becomes messages on these topics, all in the ``map`` frame (the world frame
of the ground truth and the observed map; ``base_link`` is the car's rear axle, the paper's
reference point):

    /truth            foxglove.Grid            the ground truth, once at t = 0 (simulation only)
    /map              foxglove.Grid            the observed map, per ``map`` record
    /prediction       foxglove.Grid            the planning map (observed + prediction), per ``prediction`` record
    /tf               foxglove.FrameTransform  map -> base_link, per 50 Hz pose row
    /pose             foxglove.PoseInFrame     the car's pose in map, per pose row
    /route            foxglove.SceneUpdate     the world's reference route and start pose, at t = 0 (simulation)
    /goal             foxglove.SceneUpdate     the goal, at t = 0 and at each ``goal`` event
    /plan/rrt         foxglove.SceneUpdate     the raw RRT path, per ``plan`` record (a deletion when none)
    /plan/smoothed    foxglove.SceneUpdate     the pruned G2CBS path, per ``plan`` record
    /plan/trajectory  foxglove.SceneUpdate     the DT knots and the horizon point, per ``plan`` record
    /events           foxglove.Log             every ``event`` record, and the ``result`` as the last line
    /command          JSON (prednav.Command)   the 50 Hz command sent to the car, per pose row
    /state            JSON (prednav.VehicleState)  speed and steering angle, per pose row
    /plan/status      JSON (prednav.PlanStatus)    planner and DT statuses, per ``plan`` record
    /stage_timings    JSON (prednav.StageTimings)  plan-cycle compute time per ``plan``, prediction time per ``map``
    /result           JSON (prednav.Result)    the trial's result record, once

Values without a Foxglove schema (command, timings, statuses) go on JSON-schema channels, which
Foxglove plots field by field; the header and the result are also MCAP metadata records.
Grids carry the raw ROS codes (``occupancy``, int8: -1 unknown, 0 free, 100 occupied) and the
console's colours as ``red``/``green``/``blue``/``alpha`` so that the 3D panel draws them as is.

Time: log time = publish time = ``start_ns`` + the record's loop time since the trial's start
[ns]. Records are nearly time-ordered in the file (a pose batch is stamped with its first row
and written after its last; a plan at its start time, once done), so messages pass a reorder
buffer of ``reorder_window_s`` and come out in log-time order; a message further behind than
that raises LogFormatError rather than break the order.

mcap, mcap-protobuf-support and foxglove-schemas-protobuf (the ``[foxglove]`` extra) are imported
here only, when an export runs, so that the stack imports fast without them.
"""

from __future__ import annotations

import heapq
import json
import logging
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Literal

import numpy as np

from stack.core import OccupancyGrid, PrednavError
from stack.core.errors import LogFormatError
from stack.runtime.telemetry import LOG_SCHEMA_VERSION, decode_grid

if TYPE_CHECKING:
    from mcap.writer import Writer

Message = Any  # a foxglove_schemas_protobuf message (protobuf ships no type stubs)

log = logging.getLogger(__name__)

__all__ = ["McapExport", "McapExportConfig", "MissingExtraError", "TopicSummary", "export_mcap", "SUPPORTED_VERSIONS"]

SUPPORTED_VERSIONS = (1,)  # header ``schema_version``s this exporter reads (none: a log from before v1, same records)
MAP_FRAME, CAR_FRAME = "map", "base_link"
POSE_COLUMNS = ("t", "x", "y", "yaw", "v", "delta", "cmd_speed", "cmd_steer", "brake")  # a ``poses`` row
Z_LINES_M = 0.02  # paths and markers drawn just above the grids [m]

RGBA = tuple[float, float, float, float]
COLOURS: dict[str, RGBA] = {"rrt": (1.0, 0.55, 0.0, 1.0), "smoothed": (0.2, 0.45, 1.0, 1.0),
                            "trajectory": (0.1, 0.8, 0.2, 1.0), "goal": (0.9, 0.1, 0.1, 0.8),
                            "route": (0.6, 0.6, 0.6, 0.8), "start": (0.1, 0.6, 0.9, 1.0)}


class MissingExtraError(PrednavError):
    """The MCAP libraries (the ``[foxglove]`` extra) are not installed."""


@dataclass(frozen=True, slots=True)
class McapExportConfig:
    """How a log becomes MCAP."""

    start_ns: int = 0  # log time of the trial's t = 0 [ns since the Unix epoch]; 0: times are trial time
    reorder_window_s: float = 5.0  # how far a record may lag the latest one in the file [s]
    compression: Literal["zstd", "lz4", "none"] = "zstd"  # of the MCAP chunks
    chunk_size_bytes: int = 1024 * 1024
    line_width_m: float = 0.04  # thickness of the drawn paths [m]
    # Grids with the console's colours (red/green/blue/alpha fields) beside the codes, so that Foxglove's 3D
    # panel draws them as they are; False: the codes alone, 1 byte a cell instead of 5 (about 20 % smaller files)
    grid_colours: bool = True
    goal_radius_m: float = 0.3  # radius of the goal marker [m]

    def __post_init__(self) -> None:
        if self.start_ns < 0:
            raise ValueError(f"McapExportConfig.start_ns must be >= 0, got {self.start_ns}")
        if not (self.reorder_window_s >= 0 and math.isfinite(self.reorder_window_s)):
            raise ValueError(f"McapExportConfig.reorder_window_s must be >= 0, got {self.reorder_window_s}")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"McapExportConfig.compression must be zstd, lz4 or none, got {self.compression!r}")
        if self.chunk_size_bytes < 1024:
            raise ValueError(f"McapExportConfig.chunk_size_bytes must be >= 1024, got {self.chunk_size_bytes}")
        if not (self.line_width_m > 0 and self.goal_radius_m > 0):
            raise ValueError("McapExportConfig.line_width_m and goal_radius_m must be > 0")


@dataclass(frozen=True, slots=True)
class TopicSummary:
    """One channel of the written file."""

    topic: str
    schema: str  # e.g. "foxglove.Grid", "prednav.Command"
    encoding: Literal["protobuf", "json"]
    messages: int


@dataclass(frozen=True, slots=True)
class McapExport:
    """What ``export_mcap`` wrote."""

    path: Path
    schema_version: int  # the log's header ``schema_version`` (0: written before versioning)
    records: dict[str, int]  # records read per kind
    topics: dict[str, TopicSummary]
    duration_s: float  # log time of the last message [s since the trial's start]
    bytes: int  # size of the MCAP file

    @property
    def messages(self) -> int:
        return sum(t.messages for t in self.topics.values())


# ---------------------------------------------------------------------- JSON-schema channels

def _obj(title: str, description: str, props: dict[str, tuple[str | list[str], str]]) -> dict[str, Any]:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, "description": description,
            "type": "object", "properties": {k: {"type": t, "description": d} for k, (t, d) in props.items()}}


JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "prednav.Command": _obj("prednav.Command", "The 50 Hz command sent to the car (f1tenth_gym's action).", {
        "speed_mps": ("number", "commanded speed [m/s]"),
        "steering_rad": ("number", "commanded front steering angle [rad], left positive"),
        "brake": ("boolean", "brake engaged (speed ignored)")}),
    "prednav.VehicleState": _obj("prednav.VehicleState", "The car's state as measured: the simulator's truth, "
                                 "or on the car the estimate.", {
        "v_mps": ("number", "forward speed [m/s]"),
        "delta_rad": ("number", "front steering angle [rad]"),
        "yaw_rad": ("number", "heading in the map frame [rad]")}),
    "prednav.PlanStatus": _obj("prednav.PlanStatus", "One replanning cycle's statuses.", {
        "status": ("string", "planner status (stack/planning: ok, no_path, ...)"),
        "dt_status": (["string", "null"], "direct transcription status; null when no solve ran"),
        "rrt_iterations": ("integer", "RRT iterations this cycle"),
        "warm": ("boolean", "RRT was seeded with the previous raw path"),
        "reused": ("boolean", "the previous raw path was reused unchanged"),
        "dt_s": (["number", "null"], "the DT knot interval [s]"),
        "compute_ms": ("number", "wall time of the whole cycle [ms]")}),
    "prednav.StageTimings": _obj("prednav.StageTimings", "Compute times as they happen: plan_cycle_ms at each "
                                 "replan, predict_ms (and the map's stamp) at each new map.", {
        "plan_cycle_ms": ("number", "wall time of the replanning cycle [ms]"),
        "predict_ms": ("number", "wall time of the prediction on a new map [ms]"),
        "map_stamp_s": ("number", "when the observed map was made [s]")}),
    "prednav.Result": {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "prednav.Result",
                       "description": "The trial's result record (TrialResult.summary(); docs/log_format.md).",
                       "type": "object", "additionalProperties": True},
}


# ---------------------------------------------------------------------- reading the log

def _lines(f: IO[bytes], progress: Callable[[int], None] | None) -> Iterator[dict[str, Any]]:
    """The log's records; a torn last line (a crash mid-write) ends it, a bad line before that is an error."""
    n = 0
    for raw in f:
        n += 1
        if progress is not None:
            progress(len(raw))
        try:
            rec = json.loads(raw)
        except json.JSONDecodeError:
            if f.read(1):
                raise LogFormatError(f"line {n} is not a JSON record") from None
            log.info("the log's last line is torn (the trial was cut off); exported up to line %d", n - 1)
            return
        if not isinstance(rec, dict) or "kind" not in rec or "t" not in rec:
            raise LogFormatError(f"line {n} is not a telemetry record (no 'kind' and 't')")
        yield rec


def _version(header: dict[str, Any]) -> int:
    v = header.get("schema_version", 0)
    if not isinstance(v, int) or (v != 0 and v not in SUPPORTED_VERSIONS):
        raise LogFormatError(f"log schema_version {v!r} is not supported (this prednav reads "
                             f"{', '.join(map(str, SUPPORTED_VERSIONS))}); export it with the prednav that wrote it")
    return v


# ---------------------------------------------------------------------- the conversion

@dataclass(order=True, slots=True)
class _Pending:
    log_ns: int
    seq: int
    topic: str = field(compare=False)
    payload: Any = field(compare=False)  # a protobuf message, or a JSON-able dict
    schema: str | None = field(compare=False)  # the JSON schema's name (JSON_SCHEMAS) of a dict payload


class _Export:
    """Records -> messages -> reorder buffer -> writer (channels registered on first use)."""

    def __init__(self, writer: Writer, config: McapExportConfig) -> None:
        from foxglove_schemas_protobuf import Color_pb2, Grid_pb2, Pose_pb2, Quaternion_pb2, Vector3_pb2

        self.w, self.cfg = writer, config
        self.pb_grid, self.pb_pose, self.pb_quat, self.pb_vec = Grid_pb2, Pose_pb2, Quaternion_pb2, Vector3_pb2
        self.pb_color = Color_pb2
        self._heap: list[_Pending] = []
        self._n = 0
        self._written_ns = -1
        self._latest_ns = 0
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self.topics: dict[str, TopicSummary] = {}
        self._cells = _cell_table()

    # ----- output

    def emit(self, t_s: float, topic: str, payload: Any, schema: str | None = None) -> None:
        log_ns = self.ns(t_s)
        if log_ns < self._written_ns:
            raise LogFormatError(
                f"a {topic} message at t={t_s:.3f} s lies more than {self.cfg.reorder_window_s:g} s behind the "
                "log's latest record; export with a larger McapExportConfig.reorder_window_s")
        heapq.heappush(self._heap, _Pending(log_ns, self._n, topic, payload, schema))
        self._n += 1
        self._latest_ns = max(self._latest_ns, log_ns)
        horizon = self._latest_ns - round(self.cfg.reorder_window_s * 1e9)
        while self._heap and self._heap[0].log_ns < horizon:
            self._write(heapq.heappop(self._heap))

    def drain(self) -> None:
        while self._heap:
            self._write(heapq.heappop(self._heap))

    def _write(self, p: _Pending) -> None:
        if p.topic not in self._channels:
            self._register(p.topic, p)
        if isinstance(p.payload, dict):
            data = json.dumps(_finite(p.payload), separators=(",", ":"), allow_nan=False).encode()
        else:
            data = p.payload.SerializeToString()
        seq = self._sequence[p.topic] = self._sequence.get(p.topic, -1) + 1
        self.w.add_message(channel_id=self._channels[p.topic], log_time=p.log_ns, publish_time=p.log_ns,
                           data=data, sequence=seq)
        s = self.topics[p.topic]
        self.topics[p.topic] = TopicSummary(s.topic, s.schema, s.encoding, s.messages + 1)
        self._written_ns = p.log_ns

    def _register(self, topic: str, p: _Pending) -> None:
        from mcap_protobuf.schema import register_schema

        if p.schema is not None:
            name = p.schema
            if name not in self._schemas:
                self._schemas[name] = self.w.register_schema(name=name, encoding="jsonschema",
                                                             data=json.dumps(JSON_SCHEMAS[name]).encode())
            encoding: Literal["protobuf", "json"] = "json"
        else:
            name = type(p.payload).DESCRIPTOR.full_name
            if name not in self._schemas:
                self._schemas[name] = register_schema(self.w, type(p.payload))
            encoding = "protobuf"
        self._channels[topic] = self.w.register_channel(topic=topic, message_encoding=encoding,
                                                        schema_id=self._schemas[name])
        self.topics[topic] = TopicSummary(topic, name, encoding, 0)

    def json(self, t_s: float, topic: str, schema: str, values: dict[str, Any]) -> None:
        self.emit(t_s, topic, values, schema)

    # ----- records

    def header(self, rec: dict[str, Any]) -> None:
        meta = {k: v if isinstance(v, str) else json.dumps(v) for k, v in rec.items() if k not in ("truth", "kind")}
        self.w.add_metadata("prednav.header", meta)
        if rec.get("truth"):
            self.emit(0.0, "/truth", self.grid(0.0, decode_grid(rec["truth"])))
        if rec.get("goal") is not None:
            self.emit(0.0, "/goal", self.goal(0.0, rec["goal"]))
        if rec.get("route") is not None or rec.get("start") is not None:
            self.emit(0.0, "/route", self.route(rec.get("route"), rec.get("start")))

    def record(self, rec: dict[str, Any]) -> None:
        kind, t = rec["kind"], float(rec["t"])
        if kind == "poses":
            for row in rec["rows"]:
                self.pose_row(row)
        elif kind == "map":
            self.emit(t, "/map", self.grid(t, decode_grid(rec["grid"])))
            timing = {"predict_ms": rec.get("predict_ms"), "map_stamp_s": rec.get("stamp")}
            self.json(t, "/stage_timings", "prednav.StageTimings", {k: v for k, v in timing.items() if v is not None})
        elif kind == "prediction":
            self.emit(t, "/prediction", self.grid(t, decode_grid(rec["grid"])))
        elif kind == "plan":
            self.plan(t, rec)
        elif kind == "event":
            what = str(rec.get("what", "event"))
            extra = " ".join(f"{k}={v}" for k, v in rec.items() if k not in ("kind", "t", "what"))
            self.emit(t, "/events", self.log_line(t, f"{what} {extra}".strip(),
                                                  warning=what in ("recovery", "estop", "plan_failure")))
            if what == "goal" and rec.get("goal") is not None:
                self.emit(t, "/goal", self.goal(t, rec["goal"]))
        elif kind == "result":
            body = {k: v for k, v in rec.items() if k != "kind"}
            self.w.add_metadata("prednav.result", {k: v if isinstance(v, str) else json.dumps(v)
                                                   for k, v in body.items()})
            outcome = rec.get("outcome")
            text = f"result: {outcome or 'for the operator to judge'}" + (f" ({rec['message']})"
                                                                          if rec.get("message") else "")
            self.emit(t, "/events", self.log_line(t, text, warning=outcome not in (None, "success")))
            self.json(t, "/result", "prednav.Result", body)
        else:
            log.warning("skipped a record of unknown kind %r at t=%s", kind, t)

    def pose_row(self, row: list[float]) -> None:
        from foxglove_schemas_protobuf import FrameTransform_pb2, PoseInFrame_pb2

        if len(row) != len(POSE_COLUMNS):
            raise LogFormatError(f"a poses row has {len(row)} values, expected {len(POSE_COLUMNS)} {POSE_COLUMNS}")
        t, x, y, yaw, v, delta, cmd_speed, cmd_steer, brake = row
        ns = self.ns(t)
        tf = FrameTransform_pb2.FrameTransform(parent_frame_id=MAP_FRAME, child_frame_id=CAR_FRAME,
                                               translation=self.pb_vec.Vector3(x=x, y=y, z=0.0),
                                               rotation=self.quat(yaw))
        tf.timestamp.FromNanoseconds(ns)
        self.emit(t, "/tf", tf)
        pose = PoseInFrame_pb2.PoseInFrame(frame_id=MAP_FRAME, pose=self.pose(x, y, yaw))
        pose.timestamp.FromNanoseconds(ns)
        self.emit(t, "/pose", pose)
        self.json(t, "/command", "prednav.Command",
                  {"speed_mps": cmd_speed, "steering_rad": cmd_steer, "brake": bool(brake)})
        self.json(t, "/state", "prednav.VehicleState", {"v_mps": v, "delta_rad": delta, "yaw_rad": yaw})

    def plan(self, t: float, rec: dict[str, Any]) -> None:
        from foxglove_schemas_protobuf import SpherePrimitive_pb2

        for name in ("rrt", "smoothed"):
            self.emit(t, f"/plan/{name}", self.line_update(t, name, rec.get(name)))
        knots = rec.get("trajectory")
        horizon = rec.get("horizon")
        spheres = []
        if horizon is not None:
            d = 4 * self.cfg.line_width_m
            spheres.append(SpherePrimitive_pb2.SpherePrimitive(
                pose=self.pose(horizon[0], horizon[1], 0.0, Z_LINES_M), size=self.pb_vec.Vector3(x=d, y=d, z=d),
                color=self.colour("trajectory")))
        self.emit(t, "/plan/trajectory", self.line_update(t, "trajectory", knots, spheres=spheres))
        self.json(t, "/plan/status", "prednav.PlanStatus", {
            "status": rec.get("status"), "dt_status": rec.get("dt_status"),
            "rrt_iterations": rec.get("rrt_iterations"), "warm": rec.get("warm"), "reused": rec.get("reused"),
            "dt_s": rec.get("dt"), "compute_ms": rec.get("compute_ms")})
        if rec.get("compute_ms") is not None:
            self.json(t, "/stage_timings", "prednav.StageTimings", {"plan_cycle_ms": rec["compute_ms"]})

    # ----- message builders

    def ns(self, t_s: float) -> int:
        return self.cfg.start_ns + round(float(t_s) * 1e9)

    def quat(self, yaw: float) -> Any:
        return self.pb_quat.Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))

    def pose(self, x: float, y: float, yaw: float, z: float = 0.0) -> Any:
        return self.pb_pose.Pose(position=self.pb_vec.Vector3(x=x, y=y, z=z), orientation=self.quat(yaw))

    def colour(self, name: str) -> Any:
        r, g, b, a = COLOURS[name]
        return self.pb_color.Color(r=r, g=g, b=b, a=a)

    def grid(self, t_s: float, grid: OccupancyGrid) -> Message:
        """foxglove.Grid: cell (0, 0)'s lower-left corner at ``grid.origin``, rows along +y (as OccupancyGrid)."""
        from foxglove_schemas_protobuf import PackedElementField_pb2, Vector2_pb2

        F = PackedElementField_pb2.PackedElementField
        codes = np.ascontiguousarray(grid.data).view(np.uint8)
        fields = [F(name="occupancy", offset=0, type=F.INT8)]
        if self.cfg.grid_colours:
            cells = self._cells[codes]  # (H, W, 5): code, r, g, b, a
            fields += [F(name=c, offset=k + 1, type=F.UINT8) for k, c in enumerate(("red", "green", "blue", "alpha"))]
        else:
            cells = codes
        stride = len(fields)
        o = grid.origin
        msg = self.pb_grid.Grid(
            frame_id=MAP_FRAME, pose=self.pose(o.x, o.y, o.yaw), column_count=grid.width,
            cell_size=Vector2_pb2.Vector2(x=grid.resolution, y=grid.resolution),
            row_stride=stride * grid.width, cell_stride=stride, fields=fields, data=cells.tobytes())
        msg.timestamp.FromNanoseconds(self.ns(t_s))
        return msg

    def line_update(self, t_s: float, name: str, points: list[list[float]] | None, *,
                    spheres: list[Any] | None = None) -> Message:
        """A SceneUpdate that replaces entity ``name`` by the polyline ``points`` (deletes it when None)."""
        from foxglove_schemas_protobuf import (
            LinePrimitive_pb2,
            Point3_pb2,
            SceneEntity_pb2,
            SceneEntityDeletion_pb2,
            SceneUpdate_pb2,
        )

        ns = self.ns(t_s)
        if not points:
            deletion = SceneEntityDeletion_pb2.SceneEntityDeletion(
                type=SceneEntityDeletion_pb2.SceneEntityDeletion.MATCHING_ID, id=name)
            deletion.timestamp.FromNanoseconds(ns)
            return SceneUpdate_pb2.SceneUpdate(deletions=[deletion])
        line = LinePrimitive_pb2.LinePrimitive(
            type=LinePrimitive_pb2.LinePrimitive.LINE_STRIP, pose=self.pose(0.0, 0.0, 0.0),
            thickness=self.cfg.line_width_m, color=self.colour(name),
            points=[Point3_pb2.Point3(x=p[0], y=p[1], z=Z_LINES_M) for p in points])
        entity = SceneEntity_pb2.SceneEntity(frame_id=MAP_FRAME, id=name, lines=[line], spheres=spheres or [])
        entity.timestamp.FromNanoseconds(ns)
        return SceneUpdate_pb2.SceneUpdate(entities=[entity])

    def goal(self, t_s: float, goal: list[float]) -> Message:
        from foxglove_schemas_protobuf import CylinderPrimitive_pb2, SceneEntity_pb2, SceneUpdate_pb2

        d = 2 * self.cfg.goal_radius_m
        marker = CylinderPrimitive_pb2.CylinderPrimitive(
            pose=self.pose(goal[0], goal[1], 0.0, 0.05), size=self.pb_vec.Vector3(x=d, y=d, z=0.1),
            bottom_scale=1.0, top_scale=1.0, color=self.colour("goal"))
        entity = SceneEntity_pb2.SceneEntity(frame_id=MAP_FRAME, id="goal", cylinders=[marker])
        entity.timestamp.FromNanoseconds(self.ns(t_s))
        return SceneUpdate_pb2.SceneUpdate(entities=[entity])

    def route(self, route: list[list[float]] | None, start: list[float] | None) -> Message:
        """The world's reference route (a line) and the start pose (an arrow), in one SceneUpdate."""
        from foxglove_schemas_protobuf import ArrowPrimitive_pb2, SceneEntity_pb2, SceneUpdate_pb2

        out = SceneUpdate_pb2.SceneUpdate()
        if route:
            out.entities.extend(self.line_update(0.0, "route", route).entities)
        if start is not None:
            arrow = ArrowPrimitive_pb2.ArrowPrimitive(
                pose=self.pose(start[0], start[1], start[2] if len(start) > 2 else 0.0, Z_LINES_M),
                shaft_length=0.4, shaft_diameter=0.06, head_length=0.15, head_diameter=0.15,
                color=self.colour("start"))
            entity = SceneEntity_pb2.SceneEntity(frame_id=MAP_FRAME, id="start", arrows=[arrow])
            entity.timestamp.FromNanoseconds(self.ns(0.0))
            out.entities.append(entity)
        return out

    def log_line(self, t_s: float, text: str, *, warning: bool) -> Message:
        from foxglove_schemas_protobuf import Log_pb2

        msg = Log_pb2.Log(level=Log_pb2.Log.WARNING if warning else Log_pb2.Log.INFO, message=text, name="prednav")
        msg.timestamp.FromNanoseconds(self.ns(t_s))
        return msg


def _finite(value: Any) -> Any:
    """``value`` with NaN and infinities as null: JSON channels carry standard JSON (the log's writer allows them)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def _cell_table() -> np.ndarray:
    """(256, 5) uint8 per code (read as uint8): the code itself, then RGBA in the console's colours:
    free white, occupied black, codes in between grey by occupancy, unknown translucent grey."""
    table = np.zeros((256, 5), dtype=np.uint8)
    table[:, 0] = np.arange(256)
    codes = table[:, 0].view(np.int8).astype(np.int16)
    grey = (255 - np.round(2.55 * np.clip(codes, 0, 100))).astype(np.uint8)
    table[:, 1] = table[:, 2] = table[:, 3] = grey
    table[:, 4] = 255
    table[codes < 0, 1:] = (128, 128, 128, 96)
    return table


def export_mcap(log_path: str | Path, out_path: str | Path, config: McapExportConfig | None = None, *,
                progress: Callable[[int], None] | None = None) -> McapExport:
    """Write the trial log at ``log_path`` as MCAP to ``out_path``; ``progress`` gets the bytes read as it goes.

    LogFormatError: not a trial log (no header first), an unsupported ``schema_version``, or a
    malformed record. MissingExtraError: the ``[foxglove]`` extra is not installed.
    """
    try:
        import foxglove_schemas_protobuf  # noqa: F401
        from mcap.writer import CompressionType, Writer
    except ImportError as exc:
        raise MissingExtraError(f"MCAP export needs the [foxglove] extra ({exc.name} is missing): "
                                "pip install 'prednav[foxglove]'") from None
    cfg = config or McapExportConfig()
    src, out = Path(log_path), Path(out_path)
    if not src.is_file():
        raise LogFormatError(f"{src}: no such log file")
    counts: dict[str, int] = {}
    compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    out.parent.mkdir(parents=True, exist_ok=True)
    with src.open("rb") as f, out.open("wb") as sink:
        records = _lines(f, progress)
        first = next(records, None)
        if first is None or first.get("kind") != "header":
            raise LogFormatError(f"{src}: not a trial log (its first record is not a header)")
        version = _version(first)
        writer = Writer(sink, chunk_size=cfg.chunk_size_bytes, compression=compression[cfg.compression])
        writer.start(profile="", library=f"prednav log export (log schema v{LOG_SCHEMA_VERSION})")
        export = _Export(writer, cfg)
        counts["header"] = 1
        export.header(first)
        for rec in records:
            kind = str(rec["kind"])
            if kind == "header":
                raise LogFormatError(f"{src}: a second header record at t={rec['t']}")
            counts[kind] = counts.get(kind, 0) + 1
            try:
                export.record(rec)
            except (KeyError, TypeError, ValueError) as exc:
                if isinstance(exc, LogFormatError):
                    raise
                raise LogFormatError(f"{src}: malformed {kind} record at t={rec.get('t')}: {exc!r}") from exc
        export.drain()
        writer.finish()
    end_ns = export._written_ns
    return McapExport(out, version, counts, dict(sorted(export.topics.items())),
                      max(end_ns - cfg.start_ns, 0) / 1e9, out.stat().st_size)
