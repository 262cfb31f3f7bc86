"""The external mapper's messages: nav_msgs/Odometry and nav_msgs/OccupancyGrid as JSON objects.

One JSON object per line (docs/hardware.md has the full format). The fields are those of the
ROS messages as rosbridge writes them, plus a ``type``::

    {"type": "odometry", "header": {"stamp": {"sec": 12, "nanosec": 5e8}, "frame_id": "map"},
     "child_frame_id": "base_link",
     "pose": {"pose": {"position": {"x": .., "y": .., "z": ..},
                       "orientation": {"x": .., "y": .., "z": .., "w": ..}}},
     "twist": {"twist": {"linear": {"x": ..}, "angular": {"z": ..}}}}
    {"type": "occupancy_grid", "header": {..},
     "info": {"resolution": 0.05, "width": W, "height": H,
              "origin": {"position": {..}, "orientation": {..}}},
     "data": [-1, 0, 100, ...]}          # row-major int8, row 0 at the origin (+y rows)

ROS 1 stamps (``secs``/``nsecs``) are accepted too, and ``data_b64`` (base64 of the int8
bytes) may replace ``data`` to keep large grids small. Twist is in the child (body) frame:
linear.x is the forward speed, angular.z the yaw rate. Yaw comes from the quaternion.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stack.core import ConfigError, OccupancyGrid, Pose2D


class MessageError(ConfigError):
    """A mapper message is malformed; the text says which field."""


@dataclass(frozen=True, slots=True)
class OdometryMessage:
    frame_id: str
    stamp_s: float  # header stamp [s] (the mapper's clock)
    pose: Pose2D  # base_link in frame_id
    v: float  # forward speed [m/s]
    yaw_rate: float  # [rad/s]


@dataclass(frozen=True, slots=True)
class GridMessage:
    frame_id: str
    stamp_s: float
    grid: OccupancyGrid


def yaw_of(q: dict[str, Any]) -> float:
    """Yaw [rad] of a quaternion {x, y, z, w} (rotation about z of a planar pose)."""
    x, y, z, w = (_num(q, k, "orientation") for k in ("x", "y", "z", "w"))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_of(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def decode(msg: Any) -> OdometryMessage | GridMessage:
    """A parsed JSON line -> a message; MessageError names what is wrong."""
    if not isinstance(msg, dict):
        raise MessageError("a message must be a JSON object")
    kind = msg.get("type")
    frame_id, stamp = _header(msg)
    if kind == "odometry":
        pose = _get(_get(msg, "pose"), "pose")
        p = _get(pose, "position")
        twist = _get(_get(msg, "twist"), "twist")
        return OdometryMessage(frame_id, stamp, Pose2D(_num(p, "x", "position"), _num(p, "y", "position"),
                                                       yaw_of(_get(pose, "orientation"))),
                               _num(_get(twist, "linear"), "x", "twist.linear"),
                               _num(_get(twist, "angular"), "z", "twist.angular"))
    if kind == "occupancy_grid":
        info = _get(msg, "info")
        w, h = int(_num(info, "width", "info")), int(_num(info, "height", "info"))
        res = _num(info, "resolution", "info")
        origin = _get(info, "origin")
        o = _get(origin, "position")
        if "data_b64" in msg:
            data = np.frombuffer(base64.b64decode(msg["data_b64"]), dtype=np.int8)
        else:
            data = np.asarray(_get(msg, "data"), dtype=np.int16)
            if data.size and (data.min() < -128 or data.max() > 127):
                raise MessageError("occupancy_grid.data values must be int8")
            data = data.astype(np.int8)
        if w <= 0 or h <= 0 or data.size != w * h:
            raise MessageError(f"occupancy_grid: data has {data.size} cells, info says {w} x {h}")
        if not res > 0:
            raise MessageError(f"occupancy_grid.info.resolution must be > 0, got {res}")
        grid = OccupancyGrid(data.reshape(h, w), res, Pose2D(_num(o, "x", "origin"), _num(o, "y", "origin"),
                                                             yaw_of(_get(origin, "orientation"))))
        return GridMessage(frame_id, stamp, grid)
    raise MessageError(f"unknown message type {kind!r}; valid: odometry, occupancy_grid")


def encode_odometry(pose: Pose2D, v: float, yaw_rate: float, stamp_s: float, frame_id: str = "map") -> dict:
    """The JSON object of an odometry message (what a bridge sends)."""
    return {"type": "odometry", "header": _stamp_header(stamp_s, frame_id), "child_frame_id": "base_link",
            "pose": {"pose": {"position": {"x": pose.x, "y": pose.y, "z": 0.0},
                              "orientation": quaternion_of(pose.yaw)}},
            "twist": {"twist": {"linear": {"x": v, "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": yaw_rate}}}}


def encode_grid(grid: OccupancyGrid, stamp_s: float, frame_id: str = "map", *, compact: bool = True) -> dict:
    """The JSON object of an occupancy grid message; ``compact`` sends ``data_b64``."""
    o = grid.origin
    msg: dict[str, Any] = {
        "type": "occupancy_grid", "header": _stamp_header(stamp_s, frame_id),
        "info": {"resolution": grid.resolution, "width": grid.width, "height": grid.height,
                 "origin": {"position": {"x": o.x, "y": o.y, "z": 0.0}, "orientation": quaternion_of(o.yaw)}}}
    if compact:
        msg["data_b64"] = base64.b64encode(grid.data.tobytes()).decode("ascii")
    else:
        msg["data"] = grid.data.ravel().tolist()
    return msg


def _stamp_header(stamp_s: float, frame_id: str) -> dict:
    sec = math.floor(stamp_s)
    return {"stamp": {"sec": sec, "nanosec": round((stamp_s - sec) * 1e9)}, "frame_id": frame_id}


def _header(msg: dict) -> tuple[str, float]:
    header = _get(msg, "header")
    frame_id = header.get("frame_id", "")
    if not isinstance(frame_id, str):
        raise MessageError("header.frame_id must be a string")
    stamp = _get(header, "stamp")
    if "sec" in stamp:
        t = _num(stamp, "sec", "stamp") + _num(stamp, "nanosec", "stamp") * 1e-9
    else:
        t = _num(stamp, "secs", "stamp") + _num(stamp, "nsecs", "stamp") * 1e-9
    return frame_id.lstrip("/"), t


def _get(obj: Any, key: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise MessageError(f"missing field {key!r}")
    return obj[key]


def _num(obj: Any, key: str, where: str) -> float:
    v = _get(obj, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise MessageError(f"{where}.{key} must be a finite number, got {v!r}")
    return float(v)
