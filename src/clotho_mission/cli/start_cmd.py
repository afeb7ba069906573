"""``clotho-mission start --fleet fleet.yaml [--at UTC]``: release the whole fleet from its hold.

Arms nothing. Every vehicle's mission is read back and checked against the plan, then at one
moment (now, or ``--at``) every vehicle's current item is set to its first route item (the first
NAV_WAYPOINT after the NAV_LOITER_UNLIM hold) with MAV_CMD_DO_SET_MISSION_CURRENT. Exit status 0
only when every vehicle acknowledged.
"""

from __future__ import annotations

import argparse
import json
from datetime import datetime, timezone
from typing import Any

from rich.console import Console
from rich.table import Table

from clotho_mission.cli.upload_cmd import add_fleet_arguments, load_missions
from clotho_mission.errors import InputError
from clotho_mission.fleet.clock import Clock
from clotho_mission.fleet.config import load_fleet
from clotho_mission.fleet.release import ReleaseResult, release_fleet


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "start",
        help="release every vehicle from its hold at the same moment (arms nothing)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_fleet_arguments(parser)
    parser.add_argument(
        "--at",
        metavar="UTC",
        help="release moment, ISO 8601 in UTC (e.g. 2026-12-14T22:30:00Z); default: now",
    )
    parser.add_argument(
        "--partial",
        action="store_true",
        help="release the vehicles that are ready even if some are not",
    )
    parser.set_defaults(func=run)


def parse_utc(text: str) -> float:
    """An ISO 8601 time to Unix seconds; it must say UTC (Z or +00:00) or carry no zone."""
    value = text.strip()
    try:
        moment = datetime.fromisoformat(
            value[:-1] + "+00:00" if value.endswith(("Z", "z")) else value
        )
    except ValueError:
        raise InputError.single(
            "--at", "", f'expected an ISO 8601 UTC time like "2026-12-14T22:30:00Z", got "{text}"'
        ) from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=timezone.utc)
    elif moment.utcoffset() != timezone.utc.utcoffset(None):
        raise InputError.single("--at", "", f'expected a UTC time (ending in Z), got "{text}"')
    return moment.timestamp()


def run(args: argparse.Namespace, clock: Clock | None = None) -> int:
    config = load_fleet(args.fleet)
    at = parse_utc(args.at) if args.at else None
    missions = load_missions(config)
    results = release_fleet(config, missions, at_utc_s=at, clock=clock, allow_partial=args.partial)
    print_results(results, as_json=args.json)
    return 0 if results and all(r.acknowledged for r in results) else 1


def _utc(seconds: float | None) -> str:
    if seconds is None:
        return ""
    return datetime.fromtimestamp(seconds, tz=timezone.utc).isoformat(timespec="milliseconds")


def print_results(results: list[ReleaseResult], *, as_json: bool) -> None:
    if as_json:
        rows = [dict(r.to_dict(), sent_at_utc=_utc(r.sent_at_utc_s)) for r in results]
        print(json.dumps({"vehicles": rows}, indent=2))
        return
    table = Table(title="start (release from hold)")
    for column in ("vehicle", "item", "sent at (UTC)", "acknowledged", "error"):
        table.add_column(column)
    for r in results:
        table.add_row(
            r.id,
            "" if r.seq is None else str(r.seq),
            _utc(r.sent_at_utc_s),
            "[green]yes[/green]" if r.acknowledged else "[red]NO[/red]",
            r.error or "",
        )
    Console(width=max(120, Console().width)).print(table)
