"""Storage faults: tell a full disk from a bug, keep a reserve to record results on a full disk,
and answer requests that cannot be stored with a JSON 507/503 that names the cause.

SQLite reports a full disk as ``database or disk is full`` (SQLITE_FULL) and the OS as
``OSError(ENOSPC)``; both become ``StorageError`` here. The reserve is a file of zeros
(``Settings.reserve_path``) that the supervisor deletes when a write finds the disk full: the
space it frees lets the results in hand be recorded with their real cause at once, while the
API reports the fault until the operator frees space (docs/reliability.md).
"""

from __future__ import annotations

import errno
import logging
import os
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError

log = logging.getLogger(__name__)

FULL_MARKERS = ("database or disk is full", "disk i/o error", "no space left")
LOCKED_MARKERS = ("database is locked", "database table is locked")


class StorageError(RuntimeError):
    """A write to the data dir failed for a reason outside the request (full disk, I/O error)."""


def is_disk_full(exc: BaseException) -> bool:
    """True for a full disk (or an I/O error SQLite reports alike) however it surfaced."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EIO):
        return True
    return any(m in str(exc).lower() for m in FULL_MARKERS)


def describe(exc: BaseException) -> str:
    """One line for the operator: what failed, without the SQL statement SQLAlchemy appends."""
    text = str(getattr(exc, "orig", None) or exc).splitlines()[0] if str(exc) else type(exc).__name__
    return f"{type(getattr(exc, 'orig', None) or exc).__name__}: {text}"


class Reserve:
    """A file of zeros in the data dir, released when the disk is full and re-made when space returns."""

    def __init__(self, path: Path, size: int) -> None:
        self.path, self.size = path, size

    @property
    def held(self) -> bool:
        try:
            return self.size > 0 and self.path.stat().st_size >= self.size
        except OSError:
            return False

    def ensure(self) -> bool:
        """Make the reserve if it is missing; False when there is no room for it (yet)."""
        if self.size <= 0 or self.held:
            return True
        tmp = self.path.with_suffix(".tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            try:
                os.posix_fallocate(fd, 0, self.size)  # real blocks, not a sparse file
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, self.path)
            return True
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            log.warning("no room for the %d-byte storage reserve %s: %s", self.size, self.path, exc)
            return False

    def release(self) -> bool:
        """Free the reserve's space; True when there was one."""
        if not self.held:
            return False
        self.path.unlink(missing_ok=True)
        log.warning("disk full: released the storage reserve %s (%d bytes) to record results", self.path, self.size)
        return True


def install_handlers(app: FastAPI) -> None:
    """JSON answers for requests that failed on storage (507/503) or found the worker unable to
    answer (503), never a plain-text 500."""
    from server.supervisor import WorkerUnavailable

    @app.exception_handler(WorkerUnavailable)
    async def _worker(request: Request, exc: WorkerUnavailable) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=503, headers={"Retry-After": "1"})

    @app.exception_handler(StorageError)
    async def _storage(request: Request, exc: StorageError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=507)

    @app.exception_handler(OperationalError)
    async def _sqlite(request: Request, exc: OperationalError) -> JSONResponse:
        msg = describe(exc)
        if is_disk_full(exc):
            return JSONResponse({"detail": f"the server could not store this: {msg} (free space in the "
                                           "data dir, PREDNAV_HOME)"}, status_code=507)
        if any(m in msg.lower() for m in LOCKED_MARKERS):
            return JSONResponse({"detail": f"the database is busy: {msg}; try again"}, status_code=503,
                                headers={"Retry-After": "1"})
        log.error("database error on %s %s: %s", request.method, request.url.path, msg)
        return JSONResponse({"detail": f"database error: {msg}"}, status_code=503)

    @app.exception_handler(OSError)
    async def _os(request: Request, exc: OSError) -> JSONResponse:
        if is_disk_full(exc):
            return JSONResponse({"detail": f"the server could not store this: {describe(exc)} (free space "
                                           "in the data dir, PREDNAV_HOME)"}, status_code=507)
        log.error("I/O error on %s %s: %s", request.method, request.url.path, describe(exc))
        return JSONResponse({"detail": f"I/O error: {describe(exc)}"}, status_code=503)
