"""The mapper bridge: nav_msgs JSON decoding, frames, rejections, and the socket path."""

from __future__ import annotations

import json
import math
import socket
import time

import numpy as np
import pytest

from stack.core import OccupancyGrid, Pose2D
from stack.core.config import BridgeConfig
from stack.runtime.bridge import messages as mm
from stack.runtime.bridge.mapper_bridge import MapperBridge, MapperClient


def grid() -> OccupancyGrid:
    data = np.zeros((4, 6), dtype=np.int8)
    data[0, :] = 100
    data[3, 5] = -1
    return OccupancyGrid(data, 0.1, Pose2D(-1.0, 2.0, 0.0))


def test_odometry_round_trip_and_quaternion_yaw() -> None:
    msg = mm.decode(mm.encode_odometry(Pose2D(1.0, -2.0, 2.5), 1.2, -0.3, 12.25))
    assert isinstance(msg, mm.OdometryMessage)
    assert (msg.pose.x, msg.pose.y, msg.v, msg.yaw_rate, msg.stamp_s) == (1.0, -2.0, 1.2, -0.3, 12.25)
    assert msg.pose.yaw == pytest.approx(2.5)
    # a ROS 1 message as rosbridge writes it: secs/nsecs, a leading slash in the frame id
    ros1 = {"type": "odometry", "header": {"stamp": {"secs": 3, "nsecs": 500000000}, "frame_id": "/map"},
            "pose": {"pose": {"position": {"x": 0, "y": 0, "z": 0},
                              "orientation": {"x": 0, "y": 0, "z": math.sin(0.5), "w": math.cos(0.5)}}},
            "twist": {"twist": {"linear": {"x": 0.5}, "angular": {"z": 0.1}}}}
    m1 = mm.decode(ros1)
    assert m1.frame_id == "map" and m1.stamp_s == 3.5 and m1.pose.yaw == pytest.approx(1.0)


@pytest.mark.parametrize("compact", [True, False])
def test_grid_round_trip_row_major(compact: bool) -> None:
    g = grid()
    msg = mm.decode(json.loads(json.dumps(mm.encode_grid(g, 1.0, compact=compact))))
    assert isinstance(msg, mm.GridMessage)
    assert np.array_equal(msg.grid.data, g.data) and msg.grid.resolution == 0.1
    assert msg.grid.origin == g.origin
    raw = mm.encode_grid(g, 1.0, compact=False)
    assert raw["data"][:6] == [100] * 6 and raw["data"][-1] == -1  # row 0 first


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda m: m.pop("header"), "missing field 'header'"),
    (lambda m: m["info"].update(width=5), "data has 24 cells, info says 5 x 4"),
    (lambda m: m["info"].update(resolution="x"), "resolution must be a finite number"),
    (lambda m: m.update(type="laser_scan"), "unknown message type 'laser_scan'"),
    (lambda m: m.update(data=[200] * 24), "int8"),
])
def test_malformed_messages_name_the_field(mutate, message: str) -> None:
    m = mm.encode_grid(grid(), 1.0, compact=False)
    mutate(m)
    with pytest.raises(mm.MessageError, match=message):
        mm.decode(m)


def _wait(cond, timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not cond():
        time.sleep(0.005)
    return bool(cond())


def test_socket_path_accepts_poses_and_grids_and_rejects_other_frames() -> None:
    with MapperBridge(BridgeConfig(port=0, max_line_bytes=4096)) as bridge:
        assert bridge.odometry() is None and bridge.latest_map() is None
        with MapperClient(*bridge.address) as client:
            t = time.monotonic()
            client.send_odometry(Pose2D(1.0, 2.0, 0.5), 0.8, 0.1, 100.0)
            client.send_grid(grid(), 100.0)
            client.send(mm.encode_odometry(Pose2D(9.0, 9.0), 0.0, 0.0, 101.0, frame_id="odom"))
            client._sock.sendall(b"{not json\n")
            assert _wait(lambda: bridge.stats().rejected == 2)
        odo, stamped = bridge.odometry(), bridge.latest_map()
        assert odo is not None and odo.pose_world.x == 1.0 and odo.v == 0.8 and odo.stamp_s >= t
        assert stamped is not None and stamped.seq == 0 and stamped.stamp_s == 100.0
        assert np.array_equal(stamped.grid.data, grid().data)
        s = bridge.stats()
        assert (s.odometry, s.maps) == (1, 1)
        with socket.create_connection(bridge.address) as sock:  # an over-long line closes the connection
            sock.sendall(b"x" * 5000 + b"\n")
            assert _wait(lambda: "longer than 4096" in bridge.stats().last_error)


def test_example_sender_replays_a_simulated_drive() -> None:
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / "send_mapper_messages.py"
    spec = importlib.util.spec_from_file_location("send_mapper_messages", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with MapperBridge(BridgeConfig(port=0)) as bridge:
        host, port = bridge.address
        assert module.main(["--world", "l_turn:1", "--port", str(port), "--speed", "50",
                            "--drive-speed", "4"]) == 0
        assert _wait(lambda: bridge.stats().maps > 0 and bridge.odometry() is not None)
        s = bridge.stats()
        assert s.rejected == 0 and s.odometry > 10
