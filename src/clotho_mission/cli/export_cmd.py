"""``clotho-mission export PLAN``: ground-station files from an existing fleet_plan.json.

Per vehicle ``<id>.plan`` (QGroundControl) and ``<id>.waypoints`` (QGC WPL 110: Mission Planner,
MAVProxy), and one ``fleet.geojson``; every file is written atomically by
:func:`clotho_mission.formats.outputs.write_outputs`, the same function ``plan`` uses, so both
commands write the same bytes for the same plan.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from clotho_mission.errors import VerificationError
from clotho_mission.formats import OUTPUT_KINDS


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "export",
        help="write .plan / .waypoints / GeoJSON files from a fleet_plan.json",
        description=(
            "Write ground-station files from an existing fleet plan: <id>.plan (QGroundControl) "
            "and <id>.waypoints (QGC WPL 110, for Mission Planner / MAVProxy) per vehicle, and "
            "fleet.geojson (planned paths, mission legs, waypoints, no-fly zones)."
        ),
    )
    parser.add_argument(
        "plan", metavar="PLAN", help="fleet_plan.json written by `clotho-mission plan`"
    )
    parser.add_argument(
        "--format",
        dest="formats",
        action="append",
        choices=OUTPUT_KINDS,
        help="file format to write; repeat for several (default: all three)",
    )
    parser.add_argument(
        "-o", "--output", metavar="DIR", help="output directory (default: the plan's directory)"
    )
    parser.add_argument("--json", action="store_true", help="print the written files as JSON")
    parser.add_argument(
        "--unverified",
        action="store_true",
        help="write files even from a plan whose verification failed (for analysis, not to fly)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # the fleet plan pulls in the timing stage (OR-Tools): imported when the command runs
    from clotho_mission.formats.fleet_plan import read_fleet_plan
    from clotho_mission.formats.outputs import write_outputs

    plan = read_fleet_plan(args.plan)
    if plan.verification and not args.unverified:
        raise VerificationError(
            f"{args.plan} failed verification ({len(plan.verification)} violation(s)), so no "
            "mission files are written; re-plan it, or pass --unverified to export it for analysis:"
            "\n  " + "\n  ".join(plan.verification)
        )
    out_dir = Path(args.output) if args.output else Path(args.plan).resolve().parent
    kinds = tuple(dict.fromkeys(args.formats or OUTPUT_KINDS))
    written = write_outputs(out_dir, plan, kinds, source=str(args.plan))
    if args.json:
        print(json.dumps({"files": [str(p) for p in written]}, indent=2))
    else:
        for path in written:
            print(f"wrote {path}")
    return 0
