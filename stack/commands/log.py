"""``prednav log export``: a trial's telemetry log (JSON lines) as MCAP for Foxglove and other tools."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from stack.commands._home import add_home_option, resolve_home
from stack.core.errors import LogFormatError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "log",
        help="convert and inspect trial logs",
        description="Trial logs: the JSON-lines telemetry that every trial writes (docs/log_format.md).",
    )
    lsub = p.add_subparsers(dest="log_command", metavar="ACTION")
    lsub.required = True
    e = lsub.add_parser(
        "export",
        help="write a trial log as MCAP (Foxglove's schemas) for Foxglove Studio and other MCAP tools",
        description="Convert a trial's JSON-lines log to one MCAP file with Foxglove's well-known schemas:\n"
        "  the ground truth, observed and planning maps      foxglove.Grid (/truth, /map, /prediction)\n"
        "  map -> base_link (the rear axle)                  foxglove.FrameTransform (/tf), PoseInFrame (/pose)\n"
        "  goal, route, RRT path, smoothed path, DT knots    foxglove.SceneUpdate (/goal, /route, /plan/...)\n"
        "  events and the result                             foxglove.Log (/events)\n"
        "  command, speed, plan statuses, stage timings      JSON-schema channels\n"
        "Times are the trial's (t = 0 at its start). Open the file in Foxglove (File > Open local file).\n"
        "Topics, frames and units: docs/log_format.md. Needs the [foxglove] extra.",
        epilog="examples:\n"
        "  prednav trial --world office:7 --log run.jsonl && prednav log export run.jsonl --mcap run.mcap\n"
        "  prednav log export trial-000012.jsonl --mcap t12.mcap --json   # a log in the data dir's logs/",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    e.add_argument("log", type=Path, metavar="LOG",
                   help="the trial log (JSON lines); a bare file name that is not here is looked up in "
                   "the data dir's logs/")
    e.add_argument("--mcap", type=Path, required=True, metavar="OUT.mcap", help="the MCAP file to write")
    e.add_argument("--json", action="store_true",
                   help="print one JSON object (path, size, topics with schema and message count) to stdout")
    add_home_option(e, "its logs/, where bare LOG names are found")
    e.set_defaults(handler=_export)


def _find(value: Path, home_flag: Path | None) -> Path:
    if value.is_file() or value.parent != Path("."):
        return value
    in_home = resolve_home(home_flag) / "logs" / value.name
    return in_home if in_home.is_file() else value


def _export(args: argparse.Namespace) -> int:
    from stack.runtime.tools.mcap_export import export_mcap

    src = _find(args.log, args.home)
    if not src.is_file():
        raise LogFormatError(f"{args.log}: no such log file (nor in {resolve_home(args.home) / 'logs'})")
    size = src.stat().st_size
    from tqdm import tqdm

    # A bar on a terminal only (disable=None), so that scripts and --json get clean output.
    with tqdm(total=size, unit="B", unit_scale=True, desc=src.name, disable=None, leave=False,
              file=sys.stderr) as bar:
        result = export_mcap(src, args.mcap, progress=bar.update)
    if args.json:
        sys.stdout.write(json.dumps({
            "log": str(src), "mcap": str(result.path), "log_bytes": size, "mcap_bytes": result.bytes,
            "schema_version": result.schema_version, "duration_s": result.duration_s, "records": result.records,
            "topics": {t.topic: {"schema": t.schema, "encoding": t.encoding, "messages": t.messages}
                       for t in result.topics.values()}}) + "\n")
    else:
        sys.stdout.write(f"{result.path}: {len(result.topics)} topics, {result.messages} messages, "
                         f"{result.duration_s:.1f} s, {result.bytes / 1e3:.0f} kB (log {size / 1e3:.0f} kB)\n")
    return 0
