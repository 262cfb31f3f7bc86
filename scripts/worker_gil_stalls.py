"""Where the worker's heartbeat would stall: the GIL held in one call, by trial phase (docs/reliability.md).

Runs trials in this process as the worker does (``server.worker``: the same imports, its warm-up
trial first unless ``--cold``), beside a thread that wakes every 5 ms as the heartbeat thread
would. Every gap above ``--min-ms`` is recorded with its phase (``setup``: before the trial's first
tracking tick, the car at rest; ``driving``: after it) and the main thread's frames as the sampler
got the GIL back (the call that held it, or the one just after). A measurement, not a test: the
figures depend on the machine and its load, printed with them.

    .venv/bin/python scripts/worker_gil_stalls.py [--cold] [--world straight:1] [--prediction zero-shot]
                                                  [--trials 3] [--home DIR] [--min-ms 40] [--top 10]
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

PERIOD_S = 0.005


@dataclass(frozen=True, slots=True)
class Gap:
    ms: float
    phase: str  # "import", "warm-up", "setup N", "driving N"
    where: str  # the main thread's innermost frames, innermost first


class Sampler:
    """A thread that wakes every PERIOD_S and records the gaps longer than ``min_ms``."""

    def __init__(self, min_ms: float) -> None:
        self.min_ms, self.phase, self.gaps = min_ms, "import", list[Gap]()
        self._main = threading.main_thread().ident
        threading.Thread(target=self._run, daemon=True, name="gil-sampler").start()

    def _run(self) -> None:
        last = time.monotonic()
        while True:
            time.sleep(PERIOD_S)
            now = time.monotonic()
            gap_ms, last = (now - last) * 1e3, now
            if gap_ms > self.min_ms:
                frame = sys._current_frames().get(self._main) if self._main is not None else None
                stack = traceback.extract_stack(frame)[-5:] if frame is not None else []
                where = " <- ".join(f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in reversed(stack))
                self.gaps.append(Gap(gap_ms, self.phase, where))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cold", action="store_true", help="skip the worker's warm-up trial")
    ap.add_argument("--world", default="straight:1", help="GENERATOR:SEED or a shipped MAP[@SEED]")
    ap.add_argument("--prediction", default="zero-shot")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--timeout-s", type=float, default=1.0, help="each trial's simulated time limit")
    ap.add_argument("--home", type=Path, default=None, help="the data dir whose models --prediction may name")
    ap.add_argument("--min-ms", type=float, default=40.0)
    ap.add_argument("--top", type=int, default=10)
    args = ap.parse_args()

    sampler = Sampler(args.min_ms)
    from server.specs import parse_world
    from server.worker import warm_up
    from stack.runtime.loop import Controls
    from stack.runtime.missions import TrialSpec
    from stack.runtime.trial import run_trial

    class PhaseControls(Controls):
        """Controls whose first e-stop read (the first tracking tick's) starts the driving phase."""

        first_tick: float | None = None

        @property
        def estop(self) -> bool:
            if self.first_tick is None:
                self.first_tick = time.monotonic()
                sampler.phase = sampler.phase.replace("setup", "driving")
            return False

        @estop.setter
        def estop(self, value: bool) -> None:
            pass

    out = sys.stdout.write
    out(f"load average at start {os.getloadavg()[0]:.1f}\n")
    if not args.cold:
        sampler.phase = "warm-up"
        out(f"warm-up trial: {warm_up(args.home or Path('prednav-data')):.2f} s\n")
    spec = TrialSpec(world=parse_world(args.world), prediction=args.prediction, timeout_s=args.timeout_s)
    for k in range(args.trials):
        sampler.phase, controls, t0 = f"setup {k}", PhaseControls(), time.monotonic()
        result = run_trial(spec, controls=controls, home=args.home)
        setup_s = (controls.first_tick or time.monotonic()) - t0
        worst = {p: max((g.ms for g in sampler.gaps if g.phase == f"{p} {k}"), default=0.0)
                 for p in ("setup", "driving")}
        out(f"trial {k} ({args.world}, {args.prediction}): {result.outcome.value}, set-up {setup_s:.2f} s, "
            f"{time.monotonic() - t0:.2f} s in all; worst gap: set-up {worst['setup']:.0f} ms, "
            f"driving {worst['driving']:.0f} ms\n")
    out(f"load average at the end {os.getloadavg()[0]:.1f}; the {args.top} longest gaps over {args.min_ms:g} ms:\n")
    for g in sorted(sampler.gaps, key=lambda g: -g.ms)[:args.top]:
        out(f"{g.ms:7.0f} ms  {g.phase:10s} {g.where}\n")


if __name__ == "__main__":
    main()
