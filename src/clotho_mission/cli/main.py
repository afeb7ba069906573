"""The one entry point, ``clotho-mission``: a thin face over the pipeline.

Each sub-command lives in its own module under ``clotho_mission.cli`` with ``register(subparsers)``
(adds its parser and sets ``func``) so commands can grow without touching each other.
Errors from the tool (:class:`ClothoError`) become a message on stderr and their exit status,
never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from clotho_mission import __version__
from clotho_mission.errors import ClothoError

#: sub-command modules, in the order ``--help`` lists them
COMMAND_MODULES = (
    "plan_cmd",
    "verify_cmd",
    "export_cmd",
    "upload_cmd",
    "start_cmd",
    "signing_cmd",
    "daemon_cmd",
    "bench_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clotho-mission",
        description="Flyable, time-deconflicted MAVLink missions for fleets of fixed-wing UAVs.",
    )
    parser.add_argument("--version", action="version", version=f"clotho-mission {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"clotho_mission.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"clotho_mission.cli.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ClothoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
