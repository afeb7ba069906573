"""``clotho-mission verify PLAN``: an independent, dense re-check of a fleet plan.

Reads fleet_plan.json and checks, without trusting how it was made: every pair's minimum 3-D
distance over time (samples <= 0.05 s, refined at every close approach) against the safety
distance, speed and acceleration bounds and the consistency of each trajectory with s'' = u,
curvature and sharpness bounds and curvature continuity of each path, and clearance from every
no-fly zone. Prints one row per check and every violation with its vehicles, time and place.
Exit status 0 when clean, 1 on any violation, 2 when the file cannot be read.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from rich.console import Console
from rich.table import Table

from clotho_mission.formats.fleet_plan import FleetPlan, read_fleet_plan
from clotho_mission.timing.verify import VerificationReport, VerifyVehicle, Violation, verify_fleet


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "verify",
        help="re-check a fleet plan densely: separation, speeds, flyability, zones",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "plan", metavar="PLAN", help="fleet_plan.json (or the directory holding it)"
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument(
        "--step",
        type=float,
        default=0.05,
        metavar="S",
        help="coarsest sampling step in seconds for the separation check (default 0.05)",
    )
    parser.set_defaults(func=run)


def verify_plan(
    plan: FleetPlan, max_step_s: float = 0.05
) -> tuple[VerificationReport, list[Violation]]:
    """Verify a read fleet plan; vehicles without a trajectory are violations of their own."""
    missing = [
        Violation("trajectory", (v.id,), f"{v.id}: the plan has no timed trajectory")
        for v in plan.vehicles
        if v.trajectory is None
    ]
    vehicles = [
        VerifyVehicle(v.id, v.path, v.trajectory, v.altitude_m, v.aircraft)
        for v in plan.vehicles
        if v.trajectory is not None
    ]
    report = verify_fleet(
        vehicles, plan.zones, plan.deconfliction.safety_distance_m, max_step_s=max_step_s
    )
    return report, missing


def report_to_json(
    plan: FleetPlan, report: VerificationReport, extra: list[Violation]
) -> dict[str, Any]:
    violations = list(extra) + list(report.violations)
    return {
        "plan": plan.name,
        "ok": not violations,
        "safety_distance_m": report.safety_distance_m,
        "min_separation_m": None
        if math.isinf(report.min_separation_m)
        else report.min_separation_m,
        "checks": report.checks,
        "pairs": [
            {
                "a": p.a,
                "b": p.b,
                "min_m": p.min_m,
                "t_s": p.t_s,
                "east_m": p.place_en_m[0],
                "north_m": p.place_en_m[1],
            }
            for p in report.pairs
        ],
        "violations": [
            {
                "kind": v.kind,
                "vehicles": list(v.vehicles),
                "t_s": v.t_s,
                "east_m": None if v.place_en_m is None else v.place_en_m[0],
                "north_m": None if v.place_en_m is None else v.place_en_m[1],
                "message": v.message,
            }
            for v in violations
        ],
    }


def run(args: argparse.Namespace) -> int:
    from pathlib import Path as FsPath

    target = FsPath(args.plan)
    if target.is_dir():
        target = target / "fleet_plan.json"
    plan = read_fleet_plan(target)
    report, extra = verify_plan(plan, args.step)
    violations = extra + list(report.violations)
    if args.json:
        print(json.dumps(report_to_json(plan, report, extra), indent=2))
        return 1 if violations else 0
    console = Console()
    kinds = {
        "separation": ("pairs", "every pair >= safety distance"),
        "speed": ("trajectories", "speed within limits"),
        "acceleration": ("trajectories", "acceleration within limits"),
        "trajectory": (
            "trajectories",
            "trajectory consistent with s'' = u, starts at A, ends at B",
        ),
        "curvature": ("segments", "|kappa| <= kappa_max"),
        "sharpness": ("segments", "|sigma| <= sigma_max"),
        "continuity": ("segments", "position, heading and curvature continuous at joins"),
        "zone": ("zones", "clear of every no-fly zone"),
    }
    table = Table(title=f"verify {plan.name}")
    table.add_column("check")
    table.add_column("items", justify="right")
    table.add_column("result")
    for kind, (count_key, label) in kinds.items():
        n_bad = sum(1 for v in violations if v.kind == kind)
        table.add_row(
            label,
            str(report.checks.get(count_key, 0)),
            "[red]FAIL[/] " + str(n_bad) if n_bad else "[green]ok[/]",
        )
    console.print(table)
    if report.pairs:
        worst = min(report.pairs, key=lambda p: p.min_m)
        console.print(
            f"closest pair: {worst.a} / {worst.b} at {worst.min_m:.2f} m (t = {worst.t_s:.2f} s, "
            f"E {worst.place_en_m[0]:.0f} m, N {worst.place_en_m[1]:.0f} m); safety distance "
            f"{report.safety_distance_m:g} m"
        )
    for v in violations:
        console.print(f"[red]violation[/] {v.kind}: {v.message}", highlight=False)
    console.print(
        "[green]plan verified[/]" if not violations else f"[red]{len(violations)} violation(s)[/]"
    )
    return 1 if violations else 0
