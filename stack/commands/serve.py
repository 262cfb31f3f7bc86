"""``prednav serve``: the server (REST under /api, OpenAPI at /docs) and its trial worker.

Bound to 127.0.0.1 unless told otherwise; flags override the ``PREDNAV_*`` environment
variables (PREDNAV_HOME, PREDNAV_TOKEN, PREDNAV_HOST, PREDNAV_PORT, PREDNAV_VISER_PORT). The data
dir is resolved here (``--home``, else PREDNAV_HOME, else ./prednav-data) like every other command's.
The server package is imported inside the handler: the stack never imports it at module level.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from stack.commands._home import add_home_option, resolve_home


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "serve",
        help="run the server: REST API, trial worker and (later) the operator console",
        description="Run the prednav server: REST under /api (OpenAPI at /docs), a background worker "
        "running trials one at a time, SQLite in the data dir. Mutating calls need the bearer token, "
        "generated into DATA_DIR/token on first start (or PREDNAV_TOKEN).",
        epilog="examples:\n  prednav serve\n  prednav serve --home /data/prednav --port 8001\n"
        "  PREDNAV_TOKEN=... prednav serve --host 0.0.0.0   # reachable from the network: keep the token secret",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_home_option(p, "SQLite, logs, token, models, datasets")
    p.add_argument("--host", help="address to bind; env PREDNAV_HOST, default 127.0.0.1")
    p.add_argument("--port", type=int, help="HTTP port; env PREDNAV_PORT, default 8000")
    p.add_argument("--viser-port", type=int, help="port of the live 3D view; env PREDNAV_VISER_PORT, default 8080")
    p.add_argument("--token", help="bearer token of mutating calls; env PREDNAV_TOKEN (prefer the env: "
                   "flags show in ps)")
    p.add_argument("--missions", type=Path, metavar="DIR",
                   help="mission/experiment folder (default: the shipped ones, stack/missions)")
    p.add_argument("--vesc-port", metavar="DEV", help="the VESC's serial device: enables vehicle 'vesc' trials "
                   "(overrides the hardware config's [vesc].port); env PREDNAV_VESC_PORT")
    p.add_argument("--hardware-config", type=Path, metavar="FILE", help="a racecar.toml (VESC, safety, mapper "
                   "bridge; docs/hardware.md): enables vehicle 'vesc' trials; env PREDNAV_HARDWARE_CONFIG")
    p.add_argument("--access-log", action="store_true", help="log every HTTP request (off: status polling is chatty)")
    p.set_defaults(handler=_run, quiet=False)  # a service: its INFO lines (address, token file) are its output


def _run(args: argparse.Namespace) -> int:
    # The stack never imports the server; this command is the one deliberate crossing, listed as
    # such in the import-linter contract (pyproject.toml), and imported only when it runs.
    from server import serve

    return serve.run(home=resolve_home(args.home), host=args.host, port=args.port, viser_port=args.viser_port,
                     token=args.token, missions_dir=args.missions, access_log=args.access_log,
                     vesc_port=args.vesc_port, hardware_config=args.hardware_config)
