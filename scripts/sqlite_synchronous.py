"""Commit latency of the server's SQLite engine: synchronous=FULL (as shipped) against NORMAL.

300 one-row commits through ``server.db.make_engine`` in a temp dir on the disk given (default:
the current directory's); prints p50/p99 per mode. A benchmark, not a test (docs/hostile-input.md).

    .venv/bin/python scripts/sqlite_synchronous.py [DIR]
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sqlalchemy import event, text

from server import db

N = 300


def measure(directory: Path, mode: str) -> tuple[str, float, float]:
    with tempfile.TemporaryDirectory(dir=directory) as d:
        engine = db.make_engine(db.sqlite_url(Path(d) / "bench.sqlite"))
        if mode != "FULL":
            @event.listens_for(engine, "connect")
            def _mode(conn: Any, _record: Any) -> None:
                conn.execute(f"PRAGMA synchronous={mode}")
        with engine.begin() as c:
            c.execute(text("CREATE TABLE t (x TEXT)"))
        times = []
        for _ in range(N):
            t0 = time.perf_counter()
            with engine.begin() as c:
                c.execute(text("INSERT INTO t VALUES (:x)"), {"x": "y" * 200})
            times.append((time.perf_counter() - t0) * 1e3)
        with engine.connect() as c:
            got = str(c.execute(text("PRAGMA synchronous")).scalar())
        engine.dispose()
    times.sort()
    return got, statistics.median(times), times[int(0.99 * len(times))]


def main() -> None:
    directory = Path(sys.argv[1]) if len(sys.argv) > 1 else Path.cwd()
    for mode in ("FULL", "NORMAL"):
        got, p50, p99 = measure(directory, mode)
        sys.stdout.write(f"synchronous={mode} (pragma {got}): {N} commits, p50 {p50:.2f} ms, p99 {p99:.2f} ms\n")


if __name__ == "__main__":
    main()
