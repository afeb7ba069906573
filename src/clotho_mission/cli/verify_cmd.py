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
from typing import TYPE_CHECKING, Any

import numpy as np

from clotho_mission.errors import VerificationError
from clotho_mission.scenario.model import Wind, WindBand

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table
else:  # rich is imported when a command first builds one (cli.lazy_rich)
    from clotho_mission.cli.lazy_rich import Console, Table

# The fleet plan and the verification pull in the timing stage (OR-Tools): imported when the
# command runs, so that `clotho-mission --help` starts quickly.
if TYPE_CHECKING:
    from clotho_mission.formats.fleet_plan import FleetPlan
    from clotho_mission.safety.fleet import WholeFlightReport
    from clotho_mission.timing.verify import VerificationReport, Violation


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
    parser.add_argument(
        "--as-flown",
        action="store_true",
        help=(
            "also rebuild what the mission items command (straight legs at the commanded speeds, "
            "speed changes at the acceleration limits) and report its minimum pairwise distance "
            "and zone clearance beside the planned ones; exit 1 if it breaks either"
        ),
    )
    parser.set_defaults(func=run)


def as_commanded_check(plan: FleetPlan) -> dict[str, Any]:
    """The planned fleet against what its mission items command (the cost of densification).

    Separation is the minimum 3-D distance of every pair while both are on their routes (t = 0 at
    A for all, as planned); clearance is the distance from the raw zones, negative when a leg
    cuts into one. Both are computed the same way for the planned curve (sampled every 1 m) and
    for the commanded legs, so the two columns compare like with like. Speeds are read in each
    autopilot's airspeed convention and flown at ArduPlane's TECS rate limits; a waypoint the
    autopilot could not sequence (shorter than the minimum spacing at its speed) is a violation.
    """
    from clotho_mission.mission.as_flown import as_commanded_trajectory, sequencing_violations
    from clotho_mission.mission.densify import grown_zone_union, leg_clearances
    from clotho_mission.safety.separation import closest_approaches

    frame = plan.frame
    union = grown_zone_union(plan.zones)
    tracks = {}
    vehicles: list[dict[str, Any]] = []
    sequencing: list[str] = []
    for v in plan.vehicles:
        if v.mission is None:
            raise VerificationError(f"{v.id}: the plan has no mission items to check as flown")
        autopilot = v.mission.autopilot
        temp = (plan.scenario_echo.get("site") or {}).get("temperature_c")
        wind = plan_wind(plan).vector_at(v.altitude_m)
        track = as_commanded_trajectory(
            v.mission.items, frame, autopilot=autopilot, site_temperature_c=temp, wind_en_ms=wind
        )
        skipped = sequencing_violations(
            v.mission.items, frame, autopilot=autopilot, site_temperature_c=temp, wind_en_ms=wind
        )
        sequencing += [f"as commanded, {v.id}: {w.describe()}" for w in skipped]
        # the route ends at the goal B: a run-out waypoint beyond it belongs to the end phase
        goal_e, goal_n, _ = v.path.end_pose
        at_goal = int(np.argmin(np.hypot(track.east_m - goal_e, track.north_m - goal_n)))
        track = type(track)(*(np.asarray(x)[: at_goal + 1] for x in track))
        tracks[v.id] = track
        curve = v.path.sample_spacing(1.0)
        vehicles.append(
            {
                "id": v.id,
                "planned_zone_clearance_m": _min_or_none(
                    leg_clearances(curve.east_m, curve.north_m, union)
                ),
                "commanded_zone_clearance_m": _min_or_none(
                    leg_clearances(track.east_m, track.north_m, union)
                ),
                "commanded_arrival_s": float(track.t_s[-1]),
                "planned_arrival_s": None if v.trajectory is None else v.trajectory.arrival_s,
            }
        )
    approaches = closest_approaches(tracks)
    commanded_pairs: list[dict[str, Any]] = [
        {"a": p.a, "b": p.b, "min_m": p.min_m, "t_s": p.t_s} for p in approaches
    ]
    commanded_min = min((p.min_m for p in approaches), default=math.inf)
    planned = {(p.a, p.b): p.min_m for p in plan.separation.pairs} if plan.separation else {}
    pairs: list[dict[str, Any]] = [
        {**p, "planned_min_m": planned.get((p["a"], p["b"]), planned.get((p["b"], p["a"])))}
        for p in commanded_pairs
    ]
    safety = plan.deconfliction.safety_distance_m
    problems = (
        [
            f"as commanded, {p['a']} and {p['b']} come {p['min_m']:.2f} m apart at t = {p['t_s']:.1f} s "
            f"(safety distance {safety:g} m)"
            for p in pairs
            if p["min_m"] < safety
        ]
        + [
            f"as commanded, a leg of {v['id']} cuts {-v['commanded_zone_clearance_m']:.2f} m into a zone"
            for v in vehicles
            if v["commanded_zone_clearance_m"] is not None and v["commanded_zone_clearance_m"] < 0
        ]
        + sequencing
    )
    return {
        "min_separation_m": None if math.isinf(commanded_min) else commanded_min,
        "pairs": pairs,
        "vehicles": vehicles,
        "violations": problems,
    }


def _min_or_none(values: Any) -> float | None:
    finite = [float(x) for x in values if math.isfinite(x)]
    return min(finite) if finite else None


def plan_wind(plan: FleetPlan) -> Wind:
    """The wind the plan was made for (its echoed scenario's ``wind:`` bands; none: still air)."""
    bands = plan.scenario_echo.get("wind") or []
    return Wind(
        tuple(WindBand(float(b["speed"]), float(b["from_deg"]), b.get("below_m")) for b in bands)
    )


def whole_flight_check(plan: FleetPlan) -> list[WholeFlightReport]:
    """Every phase of every pair (hold, run-in, route, end), as planned and as the items command
    it (clotho_mission.safety)."""
    from clotho_mission.safety.fleet import Flight, check_whole_flights

    site = plan.scenario_echo.get("site") or {}
    wind = plan_wind(plan)
    flights = [
        Flight(
            v.id,
            tuple(v.mission.items),
            v.path,
            v.trajectory,
            v.altitude_m,
            v.aircraft,
            autopilot=v.mission.autopilot,
            site_temperature_c=site.get("temperature_c"),
            wind_en_ms=wind.vector_at(v.altitude_m),
            wind_max_ms=max((b.speed_ms for b in wind.bands), default=0.0),
        )
        for v in plan.vehicles
        if v.mission is not None and v.trajectory is not None
    ]
    safety = plan.deconfliction.safety_distance_m
    return list(check_whole_flights(flights, plan.frame, safety, ("planned", "commanded")))


def verify_plan(
    plan: FleetPlan,
    max_step_s: float = 0.05,
    whole: list[WholeFlightReport] | None = None,
) -> tuple[VerificationReport, list[Violation]]:
    """Verify a read fleet plan; vehicles without a trajectory are violations of their own, and
    so is every loss of separation in any phase of the whole flight."""
    from clotho_mission.timing.verify import VerifyVehicle, Violation, verify_fleet

    missing: list[Violation] = []
    safety = plan.deconfliction.safety_distance_m
    for model in whole if whole is not None else whole_flight_check(plan):
        missing += [
            Violation(
                "whole-flight",
                (hit.a, hit.b),
                f"{hit.message(safety)}, {model.model}",
                hit.t_s,
                hit.place_en_m,
            )
            for hit in model.losses
        ]

    missing += [
        Violation("trajectory", (v.id,), f"{v.id}: the plan has no timed trajectory")
        for v in plan.vehicles
        if v.trajectory is None
    ]
    vehicles = [
        VerifyVehicle(
            v.id,
            v.path,
            v.trajectory,
            v.altitude_m,
            v.aircraft,
            plan_wind(plan).vector_at(v.altitude_m),
        )  # fmt: skip
        for v in plan.vehicles
        if v.trajectory is not None
    ]
    report = verify_fleet(
        vehicles,
        plan.zones,
        plan.deconfliction.safety_distance_m,
        max_step_s=max_step_s,
        start_tolerance_s=plan.deconfliction.start_tolerance_s,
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
        "start_tolerance_s": None
        if math.isinf(report.start_tolerance_s)
        else report.start_tolerance_s,
        "required_start_tolerance_s": plan.deconfliction.start_tolerance_s,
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
    from clotho_mission.formats.fleet_plan import read_fleet_plan

    plan = read_fleet_plan(target)
    whole = whole_flight_check(plan)
    report, extra = verify_plan(plan, args.step, whole)
    violations = extra + list(report.violations)
    flown = as_commanded_check(plan) if args.as_flown else None
    failed = bool(violations) or bool(flown and flown["violations"])
    if args.json:
        doc = report_to_json(plan, report, extra)
        doc["whole_flight"] = [w.to_dict() for w in whole]
        doc["whole_flight_unchecked"] = [v.id for v in plan.vehicles if v.mission is None]
        if flown is not None:
            doc["as_commanded"] = flown
            doc["ok"] = not failed
        print(json.dumps(doc, indent=2))
        return 1 if failed else 0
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
        "whole-flight": ("pairs", "every phase (hold, run-in, route, end) >= safety distance"),
        "tolerance": (
            "tolerance",
            f"pairs survive start-time errors of {plan.deconfliction.start_tolerance_s:g} s",
        ),
    }
    table = Table(title=f"verify {plan.name}")
    table.add_column("check")
    table.add_column("items", justify="right")
    table.add_column("result")
    unchecked = [v.id for v in plan.vehicles if v.mission is None]
    for kind, (count_key, label) in kinds.items():
        n_bad = sum(1 for v in violations if v.kind == kind)
        result = "[red]FAIL[/] " + str(n_bad) if n_bad else "[green]ok[/]"
        if kind == "whole-flight" and unchecked and not n_bad:
            result = "[yellow]not checked[/]"
        table.add_row(label, str(report.checks.get(count_key, 0)), result)
    console.print(table)
    if report.pairs:
        worst = min(report.pairs, key=lambda p: p.min_m)
        console.print(
            f"closest pair: {worst.a} / {worst.b} at {worst.min_m:.2f} m (t = {worst.t_s:.2f} s, "
            f"E {worst.place_en_m[0]:.0f} m, N {worst.place_en_m[1]:.0f} m); safety distance "
            f"{report.safety_distance_m:g} m"
        )
    if math.isfinite(report.start_tolerance_s):
        worst_tol = min(report.tolerances, key=lambda p: p.tolerance_s)
        console.print(
            f"start-time tolerance: {report.start_tolerance_s:.2f} s ({worst_tol.a} / "
            f"{worst_tol.b}); required {plan.deconfliction.start_tolerance_s:g} s"
        )
    _print_whole_flight(console, whole)
    if unchecked:
        console.print(
            f"[yellow]note[/] the whole flight of {', '.join(unchecked)} is not checked: the plan "
            "has no mission items for it (holds, run-ins and ends come from the items)",
            highlight=False,
        )
    for v in violations:
        console.print(f"[red]violation[/] {v.kind}: {v.message}", highlight=False)
    if flown is not None:
        _print_as_commanded(console, plan, flown)
    n_bad = len(violations) + (len(flown["violations"]) if flown else 0)
    console.print("[green]plan verified[/]" if not failed else f"[red]{n_bad} violation(s)[/]")
    return 1 if failed else 0


def _print_as_commanded(console: Console, plan: FleetPlan, flown: dict[str, Any]) -> None:
    def metres(x: float | None) -> str:
        return "-" if x is None else f"{x:.2f}"

    table = Table(title="planned vs as commanded by the mission items")
    for name in (
        "vehicle",
        "zone clearance planned m",
        "as commanded m",
        "arrival planned s",
        "as commanded s",
    ):
        table.add_column(name, justify="left" if name == "vehicle" else "right")
    for v in flown["vehicles"]:
        table.add_row(
            v["id"],
            metres(v["planned_zone_clearance_m"]),
            metres(v["commanded_zone_clearance_m"]),
            "-" if v["planned_arrival_s"] is None else f"{v['planned_arrival_s']:.1f}",
            f"{v['commanded_arrival_s']:.1f}",
        )
    console.print(table)
    if flown["pairs"]:
        worst = min(flown["pairs"], key=lambda p: p["min_m"])
        planned = plan.separation.min_m if plan.separation else math.inf
        console.print(
            f"minimum separation: planned {planned:.2f} m, as commanded {worst['min_m']:.2f} m "
            f"({worst['a']} / {worst['b']} at t = {worst['t_s']:.1f} s); safety distance "
            f"{plan.deconfliction.safety_distance_m:g} m"
        )
    for line in flown["violations"]:
        console.print(f"[red]violation[/] as-flown: {line}", highlight=False)


def _print_whole_flight(console: Console, whole: list[WholeFlightReport]) -> None:
    """The closest approach per pair of phases, planned beside as commanded."""
    if not whole:
        return
    table = Table(title="whole flight: closest approach per pair of phases")
    table.add_column("phases")
    for w in whole:
        table.add_column(f"{w.model} m", justify="right")
        table.add_column("pair / when")
    for key in sorted({k for w in whole for k in w.per_phase}):
        row = [key]
        for w in whole:
            a = w.per_phase.get(key)
            if a is None:
                row += ["-", ""]
                continue
            when = f" t = {a.t_s:.0f} s" if a.t_s is not None else ""
            colour = "red" if a.min_m < w.safety_distance_m and not a.advisory else "green"
            row += [f"[{colour}]{a.min_m:.1f}[/]", f"{a.a} / {a.b}{when}"]
        table.add_row(*row)
    console.print(table)
    for w in whole:
        for a in w.advice:
            console.print(
                f"[yellow]advice[/] {a.message(w.safety_distance_m)}: launch them one at a time",
                highlight=False,
            )
