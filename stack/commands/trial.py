"""``prednav trial``: one simulated trial from a mission file or an explicit map/start/goal."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from stack.commands._history import add_record_option, open_history
from stack.commands._home import add_home_option, resolve_home
from stack.commands._overrides import add_set_option, set_overrides
from stack.core import ConfigError


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise ConfigError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return vals


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "trial",
        help="run one simulated trial",
        description="Run one simulated trial (simulated time, as fast as the CPU allows) and report "
        "its outcome: success | collision | timeout | planner_failure | aborted | error.",
        epilog="examples:\n  prednav trial --mission missions/l_turn_3mps.toml --json\n"
        "  prednav trial --map building_31 --start 3,4,0 --goal 20,4 --v-max 4\n"
        "  prednav trial --world office:7 --v-max 4 --prediction oracle",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--mission", type=Path, metavar="FILE", help="a mission TOML file (see missions/)")
    src.add_argument("--map", metavar="MAP", help="a map YAML file or a shipped map name, optionally @SEED "
                     "(with --start/--goal)")
    src.add_argument("--world", metavar="SPEC", help="a world spec: GENERATOR:SEED or MAP[@SEED]")
    p.add_argument("--start", metavar="X,Y,YAW", help="start pose [m, m, rad] (with --map)")
    p.add_argument("--goal", metavar="X,Y", help="goal position [m] (with --map)")
    p.add_argument("--v-max", type=float, help="maximum speed [m/s] (default: the mission's, else 3)")
    p.add_argument("--prediction", help="none | zero-shot | oracle | MODEL_ID (default: none)")
    p.add_argument("--seed", type=int, help="seed of sensor noise and planner randomness")
    p.add_argument("--timeout", type=float, help="simulated time limit [s]")
    p.add_argument("--latency", choices=["measured", "budget"],
                   help="stage latencies: measured compute times or fixed budgets")
    p.add_argument("--log", type=Path, metavar="FILE", help="write the telemetry log (JSON lines) here")
    p.add_argument("--json", action="store_true", help="print one JSON object with the outcome and metrics")
    add_set_option(p, "; over the mission file's own config")
    add_home_option(p, "the models that --prediction MODEL_ID names; its trial history")
    add_record_option(p)
    p.set_defaults(handler=_run)


def _spec(args: argparse.Namespace):  # -> TrialSpec
    import dataclasses

    from stack.runtime.missions import MissionWorld, TrialSpec, load_mission
    from stack.world.spec import parse_spec

    if args.mission is not None:
        spec = load_mission(args.mission)
        if args.start or args.goal:
            raise ConfigError("--start/--goal go with --map; a mission file sets its own")
    elif args.map is not None:
        if (args.start is None) != (args.goal is None):
            raise ConfigError("give both --start X,Y,YAW and --goal X,Y (or neither, to choose them)")
        start = _floats(args.start, 3, "--start") if args.start else None
        goal = _floats(args.goal, 2, "--goal") if args.goal else None
        world = parse_spec(args.map, default_seed=args.seed or 0)  # MAP[@SEED]; --seed picks start/goal
        if world.kind != "map":
            raise ConfigError(f"--map {args.map!r} is a generator world; give it as --world {args.map}")
        spec = TrialSpec(world=MissionWorld.of(world, start, goal))
    else:
        if args.start or args.goal:
            raise ConfigError("--start/--goal go with --map; a --world chooses its own")
        spec = TrialSpec(world=MissionWorld.of(parse_spec(args.world)))
    overrides = {k: v for k, v in (("v_max", args.v_max), ("prediction", args.prediction),
                                   ("seed", args.seed), ("timeout_s", args.timeout),
                                   ("latency", args.latency)) if v is not None}
    if args.overrides:
        from stack.core.config import merge_overrides

        overrides["config"] = merge_overrides(spec.config, set_overrides(args))
    return dataclasses.replace(spec, **overrides)


def _run(args: argparse.Namespace) -> int:
    from stack.runtime.outcome import Outcome
    from stack.runtime.provenance import TrialProvenance
    from stack.runtime.trial import run_trial

    spec = _spec(args)
    home = resolve_home(args.home)
    provenance = TrialProvenance.of(spec, args.mission.stem if args.mission is not None else None)
    history = open_history(home, args.record)
    log_path = args.log
    if log_path is None and history is not None:  # a recorded trial keeps its log where the server's go
        history.logs_dir.mkdir(parents=True, exist_ok=True)
        log_path = history.logs_dir / f"cli-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.jsonl"
    started_at = datetime.now(UTC).replace(tzinfo=None)
    try:
        result = run_trial(spec, log_path=log_path, home=home)
        summary: dict[str, object] = {**result.summary(), **provenance.as_dict(), "trial_id": None}
        if history is not None:
            summary["trial_id"] = history.record_trial(spec, summary, provenance, started_at=started_at)
    finally:
        if history is not None:
            history.close()
    if args.json:
        sys.stdout.write(json.dumps(summary) + "\n")
    else:
        m = result.metrics
        ttg = f"{m.time_to_goal_s:.2f} s" if m.time_to_goal_s is not None else "-"
        sys.stdout.write(
            f"{result.outcome.value}: time to goal {ttg}, path {m.path_length_m:.1f} m, max speed "
            f"{m.max_speed_mps:.2f} m/s, min clearance {m.min_clearance_m:.2f} m, {m.replans} replans, "
            f"{m.realtime_factor:.1f}x real time\n")
        if result.message and result.outcome is not Outcome.SUCCESS:
            sys.stdout.write(result.message.rstrip() + "\n")
        if summary["trial_id"] is not None:
            sys.stdout.write(f"recorded as trial {summary['trial_id']} in {home / 'prednav.sqlite'}\n")
    return 0
