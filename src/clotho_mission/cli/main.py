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
import os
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
        code = int(args.func(args) or 0)
    except ClothoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = exc.exit_status
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        code = 130
    if argv is None and getattr(args, "exit_at_once", False):
        _exit_at_once(code)
    return code


def _exit_at_once(code: int) -> None:
    """End the program now, skipping the interpreter's teardown: a command that has written its
    files and reaped its children sets ``exit_at_once`` (``plan``: freeing numpy, scipy,
    shapely, OR-Tools and matplotlib module by module took 0.2-0.7 s after the work was done).
    Only for the program itself (``argv`` None), never for a caller of :func:`main`."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can reach it
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
