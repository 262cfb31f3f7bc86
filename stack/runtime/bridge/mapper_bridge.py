"""MapperBridge: the MapSource of the real car, fed by an external mapper over TCP on 127.0.0.1.

The bridge listens (``BridgeConfig.host``/``port``); a mapper process (an RTAB-Map/ROS bridge
node, scripts/send_mapper_messages.py, a test) connects and writes newline-delimited JSON
messages (mapper_messages.py, docs/hardware.md). Several connections may be open; the latest
message of each kind wins. Messages in another frame than ``BridgeConfig.frame_id`` or
malformed lines are counted and logged, never fatal; a line over ``max_line_bytes`` closes its
connection. MapperClient is the sending side.
"""

from __future__ import annotations

import json
import logging
import socket
import socketserver
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from stack.core import OccupancyGrid, OdometryReading, Pose2D
from stack.core.config import BridgeConfig
from stack.core.errors import VehicleLinkError
from stack.core.interfaces import StampedMap
from stack.runtime.bridge import messages as mm

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class BridgeStats:
    odometry: int  # odometry messages accepted
    maps: int  # grids accepted
    rejected: int  # malformed or wrong-frame messages
    last_error: str  # the latest rejection's reason ("" if none)
    connections: int  # connections accepted so far


class MapperBridge:
    """Receives poses and grids; implements MapSource. Use as a context manager or start()/close()."""

    def __init__(self, config: BridgeConfig | None = None, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config if config is not None else BridgeConfig()
        self._clock = clock
        self._lock = threading.Lock()
        self._odometry: OdometryReading | None = None
        self._map: StampedMap | None = None
        self._n_odo = self._n_map = self._rejected = self._connections = 0
        self._last_error = ""
        self._server: socketserver.ThreadingTCPServer | None = None
        self._thread: threading.Thread | None = None
        self.header_stamp_s: float | None = None  # the mapper's stamp of the latest odometry

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> MapperBridge:
        bridge = self

        class Handler(socketserver.StreamRequestHandler):
            def handle(self) -> None:
                bridge._serve(self.rfile)

        class Server(socketserver.ThreadingTCPServer):
            allow_reuse_address = True
            daemon_threads = True

        try:
            self._server = Server((self.config.host, self.config.port), Handler)
        except OSError as e:
            raise VehicleLinkError(f"mapper bridge cannot listen on {self.config.host}:{self.config.port}: {e}") from e
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05},
                                        name="mapper-bridge", daemon=True)
        self._thread.start()
        log.info("mapper bridge listening on %s:%d", *self.address)
        return self

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) it listens on (the real port when configured with 0)."""
        if self._server is None:
            return self.config.host, self.config.port
        host, port = self._server.server_address[:2]
        return str(host), int(port)

    def close(self) -> None:
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None

    def __enter__(self) -> MapperBridge:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ MapSource

    def odometry(self) -> OdometryReading | None:
        with self._lock:
            return self._odometry

    def latest_map(self) -> StampedMap | None:
        with self._lock:
            return self._map

    def stats(self) -> BridgeStats:
        with self._lock:
            return BridgeStats(self._n_odo, self._n_map, self._rejected, self._last_error, self._connections)

    # ------------------------------------------------------------------ receiving

    def _serve(self, rfile) -> None:  # one connection
        with self._lock:
            self._connections += 1
        limit = self.config.max_line_bytes
        while True:
            line = rfile.readline(limit + 1)
            if not line:
                return
            if len(line) > limit:
                self._reject(f"message longer than {limit} bytes: connection closed")
                return
            if line.strip():
                self.ingest(line)

    def ingest(self, line: bytes | str) -> bool:
        """Take one JSON line; False (and counted) when it is rejected."""
        try:
            msg = mm.decode(json.loads(line))
        except (ValueError, TypeError) as e:  # JSONDecodeError and MessageError are ValueErrors
            self._reject(str(e))
            return False
        if msg.frame_id != self.config.frame_id:
            self._reject(f"{type(msg).__name__} in frame {msg.frame_id!r}, expected {self.config.frame_id!r}")
            return False
        now = self._clock()
        with self._lock:
            if isinstance(msg, mm.OdometryMessage):
                self._odometry = OdometryReading(msg.pose, msg.v, msg.yaw_rate, now)
                self.header_stamp_s = msg.stamp_s
                self._n_odo += 1
            else:
                seq = self._map.seq + 1 if self._map is not None else 0
                self._map = StampedMap(msg.grid, msg.stamp_s, now, seq)
                self._n_map += 1
        return True

    def _reject(self, reason: str) -> None:
        with self._lock:
            self._rejected += 1
            self._last_error = reason
        log.warning("mapper message rejected: %s", reason)


class MapperClient:
    """The sending side: connects to a bridge and writes messages (scripts, tests, a ROS node)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *, frame_id: str = "map",
                 timeout_s: float = 2.0) -> None:
        self.frame_id = frame_id
        try:
            self._sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as e:
            raise VehicleLinkError(f"cannot connect to the mapper bridge at {host}:{port}: {e}") from e
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def send(self, message: dict) -> None:
        self._sock.sendall((json.dumps(message, separators=(",", ":")) + "\n").encode())

    def send_odometry(self, pose: Pose2D, v: float, yaw_rate: float, stamp_s: float) -> None:
        self.send(mm.encode_odometry(pose, v, yaw_rate, stamp_s, self.frame_id))

    def send_grid(self, grid: OccupancyGrid, stamp_s: float) -> None:
        self.send(mm.encode_grid(grid, stamp_s, self.frame_id))

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> MapperClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
