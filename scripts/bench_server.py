"""What the server benchmarks in scripts/ share (loadtest.py, soak.py): a free loopback port and a
wait that treats connection errors as "not yet"."""

from __future__ import annotations

import socket
import time
from typing import Any

import httpx


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait(cond: Any, timeout_s: float, what: str) -> Any:
    """``cond()``'s first truthy value within ``timeout_s`` (HTTP errors count as not yet)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            value = cond()
        except httpx.HTTPError:
            value = None
        if value:
            return value
        time.sleep(0.1)
    raise TimeoutError(f"timed out waiting for {what}")
