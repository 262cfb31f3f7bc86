"""A minimal viser client speaking its websocket protocol (viser/infra/_infra.py): what a browser
receives, decoded, so tests can check the scene a real client gets and send it clicks and inputs.

Wire format (server -> client): [8 B msgpack length][8 B compressed length][zstd(msgpack)][binary
buffers]; the msgpack holds ``{"messages": [...]}``, each with its ``type`` (the message class
name). Client -> server: one msgpack dict per message. Subprotocol ``viser-v<version>``.
"""

from __future__ import annotations

import threading
from typing import Any

import msgspec
import viser
import zstandard
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect


def decode_frame(frame: bytes) -> list[dict[str, Any]]:
    n = int.from_bytes(frame[:8], "little")
    c = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + c], max_output_size=n)
    return list(msgspec.msgpack.decode(inner)["messages"])


class ViserClient:
    """Connects, records every message received (in a thread) until ``close``."""

    def __init__(self, port: int, host: str = "127.0.0.1", view: str | None = None) -> None:
        """``view``: the view key, in the WebSocket path as the console's address puts it."""
        path = f"/view/{view}" if view else ""
        self.ws = connect(f"ws://{host}:{port}{path}", subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
                          max_size=None, open_timeout=10)
        self.messages: list[dict[str, Any]] = []
        self.lock = threading.Lock()
        self._thread = threading.Thread(target=self._recv, daemon=True)
        self._thread.start()
        self.send_camera()  # viser counts a client as connected from its first camera message

    def send_camera(self, position: tuple[float, float, float] = (0.0, -8.0, 10.0),
                    look_at: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.send({"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": list(position),
                   "fov": 1.0, "near": 0.01, "far": 1000.0, "image_height": 800, "image_width": 1280,
                   "look_at": list(look_at), "up_direction": [0.0, 0.0, 1.0]})

    def _recv(self) -> None:
        try:
            for frame in self.ws:
                if isinstance(frame, bytes):
                    msgs = decode_frame(frame)
                    with self.lock:
                        self.messages.extend(msgs)
        except ConnectionClosed:
            return

    def snapshot(self) -> list[dict[str, Any]]:
        with self.lock:
            return list(self.messages)

    def scene_nodes(self) -> dict[str, str]:
        """Scene node name -> message type of its latest creation (removed nodes dropped)."""
        nodes: dict[str, str] = {}
        for m in self.snapshot():
            t = m.get("type", "")
            if t == "RemoveSceneNodeMessage":
                nodes.pop(m["name"], None)
            elif "name" in m and t.endswith("Message") and "props" in m:
                nodes[m["name"]] = t
        return nodes

    def count(self, type_: str, name: str | None = None) -> int:
        return sum(1 for m in self.snapshot() if m.get("type") == type_ and (name is None or m.get("name") == name))

    def gui_uuid(self, label: str) -> str | None:
        for m in self.snapshot():
            if m.get("type", "").startswith("Gui") and (m.get("props") or {}).get("label") == label:
                return str(m["uuid"])
        return None

    def markdown(self, startswith: str | tuple[str, ...]) -> str | None:
        """The latest content of the GUI markdown created beginning with ``startswith`` (e.g. the
        Status field: "**LIVE**" or "**REPLAY**"; viser coalesces a creation and its first updates)."""
        uuid: str | None = None
        content: str | None = None
        for m in self.snapshot():
            t = m.get("type", "")
            props = m.get("props") or {}
            if t == "GuiMarkdownMessage" and str(props.get("_markdown", "")).startswith(startswith):
                uuid, content = str(m["uuid"]), str(props["_markdown"])
            elif t == "GuiUpdateMessage" and uuid is not None and m.get("uuid") == uuid and "_markdown" in (
                    m.get("updates") or {}):
                content = str(m["updates"]["_markdown"])
        return content

    def send(self, message: dict[str, Any]) -> None:
        self.ws.send(msgspec.msgpack.encode(message))

    def set_gui(self, uuid: str, value: Any) -> None:
        self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    def click(self, origin: tuple[float, float, float], direction: tuple[float, float, float]) -> None:
        self.send({"type": "ScenePointerMessage", "event_type": "click", "ray_origin": list(origin),
                   "ray_direction": list(direction), "screen_pos": [[0.5, 0.5]], "modifier": None})

    def close(self) -> None:
        self.ws.close()
        self._thread.join(2.0)
