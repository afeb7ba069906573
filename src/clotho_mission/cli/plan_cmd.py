"""``clotho-mission plan SCENARIO -o OUT``: plan, deconflict, build missions, verify, write files."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table
else:  # rich is imported when a command first builds one (cli.lazy_rich)
    from clotho_mission.cli.lazy_rich import Console, Table


# The pipeline pulls in OR-Tools, shapely and matplotlib: imported when the command runs, so
# that `clotho-mission --help` and the other commands start quickly.
if TYPE_CHECKING:
    from clotho_mission.cli.plan_plots import PlanPlots
    from clotho_mission.fleet_paths import PendingPaths
    from clotho_mission.pipeline import PlanRun
    from clotho_mission.scenario.model import Scenario


#: below this start-time tolerance (s) the summary warns that the plan needs exact timing
LOW_TOLERANCE_S = 1.0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan and deconflict a fleet, write its missions and reports",
        description=(
            "Plan the shortest flyable path of every aircraft in SCENARIO, deconflict the fleet in "
            "time, turn the trajectories into MAVLink missions, verify the result densely and "
            "write OUT/fleet_plan.json, <id>.plan, <id>.waypoints, fleet.geojson, plots and "
            "report.md. Exit status 1 if the verification finds a violation (mission files are "
            "then not written), 2 for a bad scenario."
        ),
    )
    p.add_argument("scenario", help="scenario file (YAML)")
    p.add_argument("-o", "--out", required=True, help="output directory")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots (faster)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes that plan the aircraft's paths (default: one per core; 1: serial); the "
        "paths do not depend on it",
    )
    # its files are written and its helpers reaped when it returns: the program then ends at once
    p.set_defaults(func=run, exit_at_once=True)


def run(args: argparse.Namespace) -> int:
    from clotho_mission.cli.plan_plots import PlanPlots
    from clotho_mission.cli.scenario_aside import ScenarioAside

    if args.workers is not None and args.workers < 1:
        Console(stderr=True).print(f"error: --workers must be at least 1, got {args.workers}")
        return 2
    # the plots' child is forked first, holding nothing of the planner, and imports matplotlib
    # while this process imports the planner (--workers 1: nothing forked, drawn here)
    plots = None if args.no_plots else PlanPlots(Path(args.out), parallel=args.workers != 1)
    try:
        # a forked child reads and validates the scenario (pydantic, YAML) while this process
        # imports the planner (numpy, scipy, shapely); nothing later needs pydantic or YAML
        reading = ScenarioAside(args.scenario, parallel=args.workers != 1)
        from clotho_mission.fleet_paths import start_fleet_paths

        scenario = reading.result()
        # the planning processes start next (forked before any other thread runs, holding only
        # what planning needs) and plan while this process imports the rest of the pipeline
        with start_fleet_paths(scenario, args.workers) as planning:
            # rich too is imported while the aircraft plan
            return _run(args, scenario, planning, plots, Console(stderr=True))
    finally:
        if plots is not None:
            plots.close()  # stops the child if the run ended before its plots were collected


def _run(
    args: argparse.Namespace,
    scenario: Scenario,
    planning: PendingPaths,
    plots: PlanPlots | None,
    err: Console,
) -> int:
    from functools import partial

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from clotho_mission.forked import Forked
    from clotho_mission.formats.fleet_plan import write_fleet_plan
    from clotho_mission.formats.outputs import write_outputs
    from clotho_mission.pipeline import run_pipeline

    out = Path(args.out)
    with Progress(
        TextColumn("{task.description:<14}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} {task.fields[note]}"),
        TimeElapsedColumn(),
        console=err,
        transient=True,
        disable=args.json or not err.is_terminal,
        # redrawn at each step, not by a refresh thread: with no other thread running the
        # plots' child and the later stages' helpers can fork (cli.plan_plots, forked)
        auto_refresh=False,
    ) as bar:
        tasks: dict[str, Any] = {}

        def progress(stage: str, done: int, total: int, note: str) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total, note="")
            bar.update(tasks[stage], completed=done, total=total, note=note, refresh=True)

        result = run_pipeline(
            scenario,
            progress,
            workers=args.workers,
            planning=planning,
            on_paths=None if plots is None else partial(plots.on_paths, scenario),
            on_timing=None if plots is None else partial(plots.on_timing, scenario),
        )
    # fleet_plan.json is written by a forked helper while this process writes the rest
    # (the same function either way: the same bytes)
    writing = Forked(
        args.workers != 1, lambda: write_fleet_plan(out / "fleet_plan.json", result.plan)
    )
    written = [out / "fleet_plan.json"]
    try:
        if result.ok:
            written += write_outputs(out, result.plan, source=str(out / "fleet_plan.json"))
    except BaseException:
        writing.close()
        raise
    writing.result()
    if plots is not None:
        # paths.png, distances.png, speeds.png, accelerations.png (paper Figs 3, 5, 6, 7),
        # drawn by a helper process meanwhile (cli.plan_plots; an error ends it in run())
        written += plots.finish()
    summary = _summary(result)
    written.append(_report(out, result, summary))
    if args.json:
        json.dump({**summary, "files": [str(p) for p in written]}, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        # piped output is not wrapped at rich's default 80 columns: tables stay readable in logs
        console = Console(width=None if sys.stdout.isatty() else 120)
        _print_summary(console, result, summary)
        console.print(f"wrote {len(written)} files to {out}/")
    if not result.ok:
        err.print(f"[bold red]verification failed[/]: {len(result.plan.verification)} violation(s)")
        for line in result.plan.verification:
            err.print(f"  {line}")
        err.print("mission files were not written; fleet_plan.json records the violations")
        return 1
    return 0


def _report(out: Path, result: PlanRun, summary: dict[str, Any]) -> Path:
    """report.md: the summary table, then the deconfliction report (Tables 5 and 7 of the paper)."""
    from clotho_mission.formats.atomic import write_text_atomic
    from clotho_mission.report.timing_report import render_markdown

    lines = [f"# {summary['scenario']}", ""]
    lines.append(
        "| vehicle | length m | graph nodes | graph edges | planning s | mission items | max leg deviation m |"
    )
    lines.append("|---|---:|---:|---:|---:|---:|---:|")
    for v in summary["vehicles"]:
        lines.append(
            f"| {v['id']} | {v['length_m']:.1f} | {v['graph_nodes']} | {v['graph_edges']} | "
            f"{v['planning_time_s']:.2f} | {v['mission_items']} | {v['max_leg_deviation_m']:.2f} |"
        )
    lines.append("")
    if summary["violations"]:
        lines += ["## Verification FAILED", ""] + [f"- {v}" for v in summary["violations"]] + [""]
    else:
        lines += ["Verification: every check passed.", ""]
    lines += _whole_flight_lines(result)
    body = render_markdown(
        result.timing, result.verification.pairs, result.plan.deconfliction.safety_distance_m
    )
    target = out / "report.md"
    write_text_atomic(
        target,
        "\n".join(lines) + "\n" + body.replace("# Time deconfliction", "## Time deconfliction", 1),
    )
    return target


def _whole_flight_lines(result: PlanRun) -> list[str]:
    """report.md: the closest approach per pair of phases, planned and as commanded, and where
    the holds and end loiters went."""
    from clotho_mission.mission.items import CMD_NAV_LOITER_UNLIM

    if not result.whole_flight:
        return []
    lines = ["## Whole flight: closest approach per pair of phases", ""]
    lines.append(
        "| phases | " + " | ".join(f"{w.model} m | pair" for w in result.whole_flight) + " |"
    )
    lines.append("|---|" + "---:|---|" * len(result.whole_flight))
    for key in sorted({k for w in result.whole_flight for k in w.per_phase}):
        cells = []
        for w in result.whole_flight:
            a = w.per_phase.get(key)
            cells += ["-", ""] if a is None else [f"{a.min_m:.1f}", f"{a.a} / {a.b}"]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    lines.append("")
    rows = []
    for vid, m in result.missions.items():
        hold = m.items[m.stats.hold_seq] if m.stats.hold_seq is not None else None
        end = m.items[-1]
        loiter = end.command == CMD_NAV_LOITER_UNLIM
        runouts = len(m.items) - m.stats.end_seq - 2 if loiter else 0
        rows.append(
            f"| {vid} | {'-' if hold is None else f'{hold.z:g}'} | "
            f"{f'{end.z:g}' if loiter else '-'} | {runouts} |"
        )
    lines += [
        "| vehicle | hold altitude m | end loiter altitude m | run-out waypoints |",
        "|---|---:|---:|---:|",
        *rows,
        "",
    ]
    lines += [f"- placement: {n}" for n in result.placement_notes]
    return lines


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _summary(result: PlanRun) -> dict[str, Any]:
    vehicles = []
    for v in result.plan.vehicles:
        m = v.metrics
        vehicles.append(
            {
                "id": v.id,
                "length_m": v.path.length_m,
                "graph_nodes": m["graph_nodes"],
                "graph_edges": m["graph_edges"],
                "planning_time_s": m["planning_time_s"],
                "reference_arrival_s": m["reference_arrival_s"],
                "arrival_s": m["arrival_s"],
                "conflicts": len(m["conflicts"]),
                "mission_items": m["mission_items"],
                "max_leg_deviation_m": m["max_leg_deviation_m"],
            }
        )
    return {
        "scenario": result.plan.name,
        "ok": result.ok,
        "vehicles": vehicles,
        "min_separation_m": _finite(result.verification.min_separation_m),
        "start_tolerance_s": _finite(result.verification.start_tolerance_s),
        "required_start_tolerance_s": result.plan.deconfliction.start_tolerance_s,
        "safety_distance_m": result.plan.deconfliction.safety_distance_m,
        "strategy": result.timing.strategy,
        "arrival_spread_s": result.timing.arrival_spread_s,
        "stage_times_s": result.stage_times_s,
        "violations": list(result.plan.verification),
        "advice": _advice(result),
    }


def _advice(result: PlanRun) -> list[str]:
    """Takeoff and climb conflicts (the operator sequences launches), and placement notes."""
    out = list(result.placement_notes)
    planned = next((w for w in result.whole_flight if w.model == "planned"), None)
    if planned is not None:
        safety = planned.safety_distance_m
        out += [
            f"{a.message(safety)}: the takeoff and climb are flown when the operator launches; "
            "launch so that they do not meet (e.g. one at a time, each clear of the others' holds)"
            for a in planned.advice
        ]
    return out


def _print_summary(console: Console, result: PlanRun, summary: dict[str, Any]) -> None:
    table = Table(title=f"{summary['scenario']}: {len(summary['vehicles'])} aircraft")
    # short headers: the table must fit an 80-column terminal for ten aircraft
    for name in (
        "id",
        "length m",
        "nodes",
        "edges",
        "plan s",
        "ref arr s",
        "arr s",
        "confl",
        "items",
        "dev m",
    ):
        table.add_column(name, justify="left" if name == "id" else "right", no_wrap=True)
    for v in summary["vehicles"]:
        table.add_row(
            v["id"],
            f"{v['length_m']:.1f}",
            str(v["graph_nodes"]),
            str(v["graph_edges"]),
            f"{v['planning_time_s']:.2f}",
            f"{v['reference_arrival_s']:.1f}",
            f"{v['arrival_s']:.1f}",
            str(v["conflicts"]),
            str(v["mission_items"]),
            f"{v['max_leg_deviation_m']:.2f}",
        )
    console.print(table)
    sep = summary["min_separation_m"]
    times = ", ".join(f"{k} {t:.2f} s" for k, t in summary["stage_times_s"].items())
    console.print(
        f"minimum separation: {'n/a (one aircraft)' if sep is None else f'{sep:.2f} m'}"
        f" (safety distance {summary['safety_distance_m']:g} m); arrival spread "
        f"{summary['arrival_spread_s']:.1f} s; deconfliction: {summary['strategy']}"
    )
    console.print(f"stages: {times}")
    for line in summary.get("advice", []):
        console.print(f"[yellow]advice[/]: {line}", highlight=False)
    tol = summary["start_tolerance_s"]
    if tol is not None:
        console.print(
            f"start-time tolerance: the fleet keeps the safety distance for start-time errors up "
            f"to {tol:.2f} s between aircraft (required {summary['required_start_tolerance_s']:g} s)"
        )
        if tol < LOW_TOLERANCE_S:
            console.print(
                f"[yellow]warning[/]: aircraft that pass their start points more than {tol:.2f} s "
                "off the plan can come closer than the safety distance; in the field set "
                "deconfliction.start_tolerance_s to the timing error you expect (e.g. 3)"
            )
