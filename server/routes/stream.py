"""The live stream at /api/stream: a WebSocket, or Server-Sent Events for a plain GET.

Messages are JSON objects with a ``type``: ``status`` (the snapshot of GET /api/status, sent
first and then every replan), ``trial`` (a trial started or ended), ``estop`` / ``estop_ack``,
and with ``?maps=true`` also ``maps`` (observed and planning grids as PNG, at most 1 Hz).
An idle WebSocket sends ``ping`` every 0.5 s, so that a browser can tell a silent server from a
lost one within a second (the console greys out its values after 2 s without a message); an
idle SSE stream sends a comment every 15 s.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, WebSocket, WebSocketDisconnect, status
from fastapi.responses import StreamingResponse

from server.hub import CLOSED, Hub, Message
from server.limits import browser_may_connect
from server.schemas import StatusPublic

router = APIRouter(tags=["stream"])
log = logging.getLogger(__name__)

KEEPALIVE_S = 15.0  # SSE
WS_PING_S = 0.5  # WebSocket: the console's "connection lost" watchdog counts on it


def _first(app: Any, maps: bool) -> list[Message]:
    sup = app.state.supervisor
    out: list[Message] = [{"type": "status", **StatusPublic.model_validate(sup.status()).model_dump()}]
    latest = sup.latest_maps() if maps else None
    if latest is not None:
        out.append({"type": "maps", **latest})
    return out


async def _messages(hub: Hub, first: list[Message], maps: bool,
                    keepalive_s: float = KEEPALIVE_S) -> AsyncIterator[Message | None]:
    """First messages, then the hub's; None when nothing came for ``keepalive_s``."""
    q = hub.subscribe()
    try:
        for m in first:
            yield m
        while True:
            try:
                msg = await asyncio.wait_for(q.get(), keepalive_s)
            except TimeoutError:
                yield None
                continue
            if msg is CLOSED:
                return
            if msg.get("type") == "maps" and not maps:
                continue
            yield msg
    finally:
        hub.unsubscribe(q)


@router.websocket("/stream")
async def stream_ws(websocket: WebSocket, maps: bool = False) -> None:
    settings = websocket.app.state.settings
    refused = browser_may_connect(websocket.headers, settings.allowed_hosts, settings.cors_origins)
    if refused is not None:  # another web page, or a DNS-rebinding one: no live data (403 to the upgrade)
        log.warning("refused a /api/stream WebSocket: %s", refused)
        await websocket.close(code=status.WS_1008_POLICY_VIOLATION, reason=refused[:120])
        return
    await websocket.accept()
    try:
        async for msg in _messages(websocket.app.state.hub, _first(websocket.app, maps), maps, WS_PING_S):
            await websocket.send_json(msg if msg is not None else {"type": "ping"})
    except WebSocketDisconnect:
        return


@router.get("/stream", response_class=StreamingResponse,
            responses={200: {"content": {"text/event-stream": {}}, "description": "Server-Sent Events"}},
            operation_id="streamEvents", summary="Live stream (Server-Sent Events)")
async def stream_sse(request: Request, maps: Annotated[bool, Query(description="also send 'maps' messages "
                     "(observed and planning grids as PNG, at most 1 Hz)")] = False) -> StreamingResponse:
    """Server-Sent Events: ``event: <type>`` and ``data: <json>`` per message."""

    async def events() -> AsyncIterator[str]:
        async for msg in _messages(request.app.state.hub, _first(request.app, maps), maps):
            if msg is None:
                yield ": keepalive\n\n"
            else:
                yield f"event: {msg['type']}\ndata: {json.dumps(msg, separators=(',', ':'))}\n\n"

    return StreamingResponse(events(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})
