"""``prednav bench``: per-stage latency percentiles on this machine.

Each module of this package defines ``CASES: dict[str, Callable[[], Callable[[], object]]]``:
a setup function per stage name that builds realistic inputs once and returns the callable to
time. The runner times every case ``repeats`` times after a warm-up and reports p50/p95/p99.
"""

from __future__ import annotations

import importlib
import pkgutil
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

Setup = Callable[[], Callable[[], object]]


@dataclass(frozen=True, slots=True)
class StageTiming:
    """Latency percentiles of one stage [ms] over ``n`` timed calls."""

    p50_ms: float
    p95_ms: float
    p99_ms: float
    n: int


def all_cases() -> dict[str, Setup]:
    """Every registered bench case, by stage name."""
    cases: dict[str, Setup] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        cases.update(module.CASES)
    return cases


def time_case(setup: Setup, repeats: int, warmup: int = 3, warmup_s: float = 0.5) -> StageTiming:
    """Build the case once, warm it up, then time ``repeats`` calls with perf_counter.

    The warm-up lasts ``warmup`` calls and at least ``warmup_s``: with 3 calls only, whichever
    stage ran first paid for the process's cold start in its tail (predict_shipped p95 12.7 ms
    when timed first, 8.2 ms when timed after another stage)."""
    fn = setup()
    start, done = time.perf_counter(), 0
    while done < warmup or time.perf_counter() - start < warmup_s:
        fn()
        done += 1
    samples = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples[i] = (time.perf_counter() - t0) * 1e3
    p50, p95, p99 = np.percentile(samples, [50, 95, 99])
    return StageTiming(float(p50), float(p95), float(p99), repeats)


def run_bench(
    names: Iterable[str] | None, repeats: int, progress: Callable[[str], None] | None = None
) -> dict[str, StageTiming]:
    """Time the named cases (all when ``names`` is None)."""
    from stack.core import UnknownNameError

    cases = all_cases()
    selected = list(cases) if names is None else list(names)
    for name in selected:
        if name not in cases:
            raise UnknownNameError("bench stage", name, cases)
    out: dict[str, StageTiming] = {}
    for name in selected:
        if progress is not None:
            progress(name)
        out[name] = time_case(cases[name], repeats)
    return out
