"""Limits on what one client can make the server hold or try (issue 22, item 9).

``BodyLimit``, a pure ASGI middleware: ``Content-Length`` over the limit is refused (413) at
once; a chunked body is counted as it arrives and refused as soon as it passes the limit; a body
not complete ``timeout_s`` after the request began is cut (408, connection closed), so a client
cannot hold a worker thread and a socket open by sending half a body.

``WrongTokenLimiter``: per-client exponential back-off on wrong bearer tokens (429).

``StatusFastPath``, a pure ASGI middleware: ``GET /api/status`` answered from the supervisor's
cached JSON before the rest of the app (routing, dependencies), with a per-client rate limit
(``RateLimiter``; 429 with ``Retry-After`` beyond it), so that status pollers, runaway ones
included, leave the event loop free for the control routes (the e-stop above all; docs/reliability.md).

``browser_may_connect``: the Origin and Host check of WebSocket upgrades (DNS rebinding, other
web pages the operator has open).
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping
from urllib.parse import urlsplit

from fastapi import HTTPException, status
from starlette.types import ASGIApp, Message, Receive, Scope, Send


class BodyLimit:
    def __init__(self, app: ASGIApp, max_bytes: int, timeout_s: float = 10.0) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.timeout_s = timeout_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None and (not length.isdigit() or int(length) > self.max_bytes):
            await self._refuse(send)
            return
        seen = 0
        deadline = time.monotonic() + self.timeout_s
        complete = False

        async def limited() -> Message:
            nonlocal seen, complete
            if complete:  # the body is in: later receives wait for the disconnect, unbounded
                return await receive()
            try:
                msg = await asyncio.wait_for(receive(), max(deadline - time.monotonic(), 0.0))
            except TimeoutError:
                raise HTTPException(status.HTTP_408_REQUEST_TIMEOUT,
                                    f"the request body did not arrive within {self.timeout_s:g} s",
                                    headers={"Connection": "close"}) from None
            if msg["type"] == "http.request":
                complete = not msg.get("more_body", False)
                seen += len(msg.get("body", b""))
                if seen > self.max_bytes:
                    raise HTTPException(status.HTTP_413_CONTENT_TOO_LARGE, self._detail)
            return msg

        await self.app(scope, limited, send)

    @property
    def _detail(self) -> str:
        return f"request body larger than {self.max_bytes} bytes"

    async def _refuse(self, send: Send) -> None:
        body = json.dumps({"detail": self._detail}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                                (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})


class WrongTokenLimiter:
    """Exponential back-off per client address on wrong bearer tokens.

    After ``free_failures`` wrong tokens in a row a client must wait 1 s, then 2, 4, ... up to
    ``max_backoff_s`` after each further one; while it waits every call that needs the token gets
    429 with ``Retry-After``, the right token included (otherwise the answer would still tell a
    guesser when it is right). A right token resets the count. Thread-safe (sync routes).
    """

    MAX_CLIENTS = 10_000  # the table of addresses is bounded; the oldest entries go first

    def __init__(self, free_failures: int = 5, max_backoff_s: float = 30.0) -> None:
        self.free_failures = free_failures
        self.max_backoff_s = max_backoff_s
        self._lock = threading.Lock()
        self._clients: OrderedDict[str, tuple[int, float]] = OrderedDict()  # address -> (failures, until)

    def wait_s(self, client: str, now: float | None = None) -> float:
        """How long ``client`` must still wait before its token is looked at [s] (0: go ahead)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            _, until = self._clients.get(client, (0, 0.0))
        return max(0.0, until - now)

    def failed(self, client: str, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        with self._lock:
            n, _ = self._clients.pop(client, (0, 0.0))
            n += 1
            extra = n - self.free_failures
            until = now + min(self.max_backoff_s, 2.0 ** (extra - 1)) if extra > 0 else 0.0
            self._clients[client] = (n, until)
            while len(self._clients) > self.MAX_CLIENTS:
                self._clients.popitem(last=False)

    def succeeded(self, client: str) -> None:
        with self._lock:
            self._clients.pop(client, None)


class RateLimiter:
    """A token bucket per client address: ``rate_per_s`` requests a second, bursts of ``burst``.

    Only the event loop calls it (no lock). The table of addresses is bounded; the oldest go first."""

    MAX_CLIENTS = 10_000

    def __init__(self, rate_per_s: float, burst: float) -> None:
        self.rate_per_s = rate_per_s
        self.burst = burst
        self._clients: OrderedDict[str, tuple[float, float]] = OrderedDict()  # address -> (tokens, at)

    def take(self, client: str, now: float | None = None) -> float:
        """0 when ``client`` may go ahead now (one token taken), else how long until it may [s]."""
        now = time.monotonic() if now is None else now
        tokens, at = self._clients.pop(client, (self.burst, now))
        tokens = min(self.burst, tokens + (now - at) * self.rate_per_s)
        wait = 0.0 if tokens >= 1.0 else (1.0 - tokens) / self.rate_per_s
        self._clients[client] = (tokens - 1.0 if wait == 0.0 else tokens, now)
        while len(self._clients) > self.MAX_CLIENTS:
            self._clients.popitem(last=False)
        return wait


class StatusFastPath:
    """``GET /api/status`` from ``status_json()`` (cached bytes) at the door, rate-limited per client.

    The route in server/routes/status.py stays for the OpenAPI document (and answers the same
    bytes if this middleware is not installed); under load this path costs a fraction of a
    request through the router. A client over ``limiter``'s rate gets 429 + ``Retry-After``, sent
    only once its next token is due (at most ``PACE_MAX_S`` later): a client that polls back to back
    is paced to about the rate instead of making the event loop answer it as fast as it asks
    (measured under 20 such clients: docs/reliability.md)."""

    PATH = "/api/status"
    PACE_MAX_S = 0.25  # the longest a refused request is held before its 429

    def __init__(self, app: ASGIApp, status_json: Callable[[], bytes], limiter: RateLimiter | None) -> None:
        self.app = app
        self.status_json = status_json
        self.limiter = limiter

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["path"] != self.PATH or scope["method"] != "GET":
            await self.app(scope, receive, send)
            return
        client, limiter = scope.get("client"), self.limiter
        if limiter is not None and (wait := limiter.take(client[0] if client else "unknown")) > 0.0:
            retry = max(1, math.ceil(wait))
            body = json.dumps({"detail": f"more than {limiter.rate_per_s:g} status requests a second from this "
                               f"client: retry in {retry} s (or follow /api/stream)"}).encode()
            await asyncio.sleep(min(wait, self.PACE_MAX_S))
            await _send_json(send, 429, body, [(b"retry-after", str(retry).encode())])
            return
        await _send_json(send, 200, self.status_json(), [])


async def _send_json(send: Send, code: int, body: bytes, extra: list[tuple[bytes, bytes]]) -> None:
    await send({"type": "http.response.start", "status": code,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *extra]})
    await send({"type": "http.response.body", "body": body})


LOOPBACK_NAMES = frozenset({"localhost", "localhost.localdomain"})


def split_host(host: str) -> tuple[str, str]:
    """``Host`` header (or netloc) -> (hostname lower-case without brackets, port or "")."""
    host = host.strip().lower()
    if host.startswith("["):  # [::1]:8000
        name, _, rest = host[1:].partition("]")
        return name, rest.removeprefix(":")
    name, _, port = host.rpartition(":") if host.count(":") == 1 else (host, "", "")
    return name, port


def host_allowed(host: str, allowed: tuple[str, ...]) -> bool:
    """An IP literal, localhost, or a configured name: a DNS-rebinding page's own name is none of these."""
    name, _ = split_host(host)
    if not name:
        return False
    if name in LOOPBACK_NAMES or name in allowed:
        return True
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def browser_may_connect(headers: Mapping[str, str], allowed_hosts: tuple[str, ...],
                        allowed_origins: tuple[str, ...]) -> str | None:
    """None if a WebSocket upgrade with these headers may go on, else why not.

    ``Host`` must pass ``host_allowed``; ``Origin``, when a browser sends one, must be the same
    origin as ``Host`` (scheme aside) or listed in ``allowed_origins``. Scripts send no Origin.
    """
    host = headers.get("host", "")
    if not host_allowed(host, allowed_hosts):
        return f"Host {host!r} is not allowed (an IP address, localhost, or PREDNAV_ALLOWED_HOSTS)"
    origin = headers.get("origin")
    if origin is None:
        return None
    if origin in allowed_origins:
        return None
    parts = urlsplit(origin)
    if parts.scheme in ("http", "https") and split_host(parts.netloc) == split_host(host):
        return None
    return f"Origin {origin!r} is not this server (same origin, or PREDNAV_CORS_ORIGINS)"
