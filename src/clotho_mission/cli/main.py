"""The one entry point, ``clotho-mission``: a thin face over the pipeline.

Each sub-command lives in its own module under ``clotho_mission.cli`` with ``register(subparsers)``
(adds its parser and sets ``func``) so commands can grow without touching each other. They are
listed here by name, imported plainly: a command module that cannot be imported is an error,
never a command that silently disappears. The modules import their heavy dependencies only when
their command runs, so ``--help`` stays fast.
Errors from the tool (:class:`ClothoError`) become a message on stderr and their exit status,
never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from clotho_mission import __version__
from clotho_mission.cli import (
    bench_cmd,
    daemon_cmd,
    export_cmd,
    plan_cmd,
    robustness_cmd,
    signing_cmd,
    simulate_cmd,
    start_cmd,
    upload_cmd,
    verify_cmd,
)
from clotho_mission.errors import ClothoError

#: sub-command modules, in the order ``--help`` lists them
COMMAND_MODULES = (
    plan_cmd,
    verify_cmd,
    export_cmd,
    upload_cmd,
    start_cmd,
    simulate_cmd,
    signing_cmd,
    daemon_cmd,
    robustness_cmd,
    bench_cmd,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clotho-mission",
        description="Flyable, time-deconflicted MAVLink missions for fleets of fixed-wing UAVs.",
    )
    parser.add_argument("--version", action="version", version=f"clotho-mission {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMAND_MODULES:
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
