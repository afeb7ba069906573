"""``clotho-mission upload --fleet fleet.yaml``: every vehicle gets its own mission, verified.

Missions come from the fleet file's scenario (planned now), its fleet_plan.json, or each vehicle's
own .plan / .waypoints file. All vehicles upload in parallel with one progress bar each; a final
table says per vehicle what happened. Exit status 0 only when every vehicle verified.
Before anything is sent, each vehicle's parameters and HOME_POSITION are read, and a vehicle
that would not fly its mission as planned (a speed outside its airspeed range, a loiter radius or
acceptance radius its parameters replace, a home that is not the plan's) is refused by name,
with the parameter, its value and the plan's; the other vehicles go on
(:mod:`clotho_mission.mission.vehicle_checks`).
``--dry-run`` shows what would be sent without opening a link; ``--simulate`` runs the whole chain
against simulated vehicles (MAVSDK MissionRawServer) on loopback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Iterator
from dataclasses import replace
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table
else:  # rich is imported when a command first builds one (cli.lazy_rich)
    from clotho_mission.cli.lazy_rich import (
        BarColumn,
        Console,
        MofNCompleteColumn,
        Progress,
        Table,
        TextColumn,
        TimeElapsedColumn,
    )


# The fleet stage pulls in pymavlink's links and the mission builder: imported when a command
# runs, so that `clotho-mission plan` (which loads every command module) does not pay for them.
if TYPE_CHECKING:
    from clotho_mission.fleet.config import FleetConfig
    from clotho_mission.fleet.missions import VehicleMission
    from clotho_mission.fleet.runner import VehicleProgress, VehicleResult
    from clotho_mission.mission.items import MissionItem


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "upload",
        help="upload every vehicle's mission in parallel and verify it by reading it back",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_fleet_arguments(parser)
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="show what would be sent (item counts, first and last items); open no link",
    )
    parser.add_argument(
        "--simulate",
        action="store_true",
        help="start simulated vehicles on loopback and upload to them instead of the fleet's links",
    )
    parser.set_defaults(func=run)


def add_fleet_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fleet", required=True, metavar="FLEET.yaml", help="the fleet file")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")


def run(args: argparse.Namespace) -> int:
    from clotho_mission.fleet.config import load_fleet

    config = load_fleet(args.fleet)
    missions = load_missions(config)
    if args.dry_run:
        return _dry_run(config, missions, as_json=args.json)
    with simulated_fleet(config, enabled=args.simulate, missions=missions) as fleet:
        results = upload_with_progress(fleet, missions, show=not args.json)
    print_results(results, as_json=args.json)
    return 0 if results and all(r.verified for r in results) else 1


def load_missions(config: FleetConfig) -> dict[str, VehicleMission]:
    """Each vehicle's mission; a scenario is planned only if some vehicle needs it."""
    from clotho_mission.fleet.missions import resolve_missions

    return resolve_missions(config, fleet_plan=lambda: plan_fleet(config))


def plan_fleet(config: FleetConfig) -> Any:
    """The fleet plan of the fleet file: read from ``plan:`` or planned from ``scenario:``."""
    if config.plan is not None:
        from clotho_mission.formats.fleet_plan import read_fleet_plan

        return read_fleet_plan(config.plan)
    if config.scenario is None:
        return None
    # The pipeline sits above the fleet stage: import it here, when a scenario must be planned.
    from clotho_mission.pipeline import plan_scenario
    from clotho_mission.scenario.loader import load_scenario

    Console(stderr=True).print(f"planning {config.scenario} ...")
    return plan_scenario(load_scenario(config.scenario))


@contextlib.contextmanager
def simulated_fleet(
    config: FleetConfig, *, enabled: bool, missions: dict[str, VehicleMission] | None = None
) -> Iterator[FleetConfig]:
    """The fleet itself, or (``enabled``) a copy pointed at simulated vehicles on loopback.

    Each vehicle gets its own simulated vehicle (MAVSDK MissionRawServer, hosted in child
    processes by :mod:`clotho_mission.mavlink.sim`) with the fleet file's system id, or the lowest
    free one, on its own loopback UDP port, at its mission's planned home and with ArduPlane
    SITL's parameters (:mod:`clotho_mission.mavlink.sim_truth`). Simulated vehicles do not sign,
    so signing is off.
    """
    if not enabled:
        yield config
        return
    from clotho_mission.mavlink.sim import SimulatedFleet

    used = {v.sysid for v in config.vehicles if v.sysid is not None}
    free = (n for n in range(1, 255) if n not in used)
    sysids = [v.sysid if v.sysid is not None else next(free) for v in config.vehicles]
    Console(stderr=True).print(
        f"simulating {len(sysids)} vehicle(s) (MAVSDK MissionRawServer) on loopback"
    )
    homes: dict[int, list[float] | None] = {}
    for v, s in zip(config.vehicles, sysids, strict=True):
        home = missions[v.id].planned_home if missions and v.id in missions else None
        homes[s] = None if home is None else [home.lat_deg, home.lon_deg, home.alt_m]
    with SimulatedFleet.start(sysids=sysids, homes=homes) as simulated:
        by_sysid = {v.sysid: v for v in simulated.vehicles}
        vehicles = tuple(
            replace(v, connection=by_sysid[s].connection, sysid=s, compid=by_sysid[s].compid)
            for v, s in zip(config.vehicles, sysids, strict=True)
        )
        yield replace(config, vehicles=vehicles, signing=None)


def upload_with_progress(
    config: FleetConfig, missions: dict[str, VehicleMission], *, show: bool = True
) -> list[VehicleResult]:
    """upload_fleet with one rich progress bar per vehicle on stderr."""
    from clotho_mission.fleet.runner import upload_fleet

    console = Console(stderr=True)
    if not show:
        return upload_fleet(config, missions)
    columns = (
        TextColumn("{task.fields[vehicle]:<10}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[phase]:<12}"),
        TimeElapsedColumn(),
        TextColumn("{task.fields[note]}"),
    )
    with Progress(*columns, console=console, transient=False) as bars:
        tasks = {
            v.id: bars.add_task(
                v.id, total=len(missions[v.id].items), vehicle=v.id, phase="waiting", note=""
            )
            for v in config.vehicles
            if v.id in missions
        }

        def on_progress(event: VehicleProgress) -> None:
            note = event.message if event.phase in ("failed", "retrying") else ""
            bars.update(
                tasks[event.vehicle],
                completed=event.done,
                phase=event.phase,
                note=note[:60],
            )

        return upload_fleet(config, missions, progress=on_progress)


def print_results(results: list[VehicleResult], *, as_json: bool) -> None:
    if as_json:
        print(json.dumps({"vehicles": [r.to_dict() for r in results]}, indent=2))
    else:
        table = Table(title="upload")
        for column in ("vehicle", "items", "seconds", "retries", "verified", "error"):
            table.add_column(
                column, justify="right" if column in ("items", "seconds", "retries") else "left"
            )
        for r in results:
            table.add_row(
                r.id,
                str(r.items),
                f"{r.seconds:.2f}",
                str(r.retries),
                "[green]yes[/green]" if r.verified else "[red]NO[/red]",
                r.error or "",
            )
        Console(width=max(120, Console().width)).print(table)
    errors = Console(stderr=True)
    for r in results:
        for note in r.notes:
            errors.print(f"note: {note}", highlight=False)
        if r.warning:
            errors.print(f"[bold red]WARNING: {r.warning}[/bold red]")
    failed = [r.id for r in results if not r.verified]
    if failed:
        errors.print(f"[red]not verified: {', '.join(failed)}[/red]")


def describe_item(item: MissionItem) -> str:
    """One line for a mission item: seq, command, position/params."""
    text = f"#{item.seq} {item.command_name.removeprefix('MAV_CMD_')}"
    if item.x or item.y:
        text += f" {item.lat_deg:.7f},{item.lon_deg:.7f} alt {item.z:g}"
    params = [p for p in item.params if p == p and p != 0]  # non-zero, non-NaN
    if params:
        text += " (" + ", ".join(f"{p:g}" for p in item.params) + ")"
    return text


def _dry_run(config: FleetConfig, missions: dict[str, VehicleMission], *, as_json: bool) -> int:
    rows: list[dict[str, Any]] = []
    for vehicle in config.vehicles:
        mission = missions[vehicle.id]
        rows.append(
            {
                "id": vehicle.id,
                "connection": vehicle.connection,
                "sysid": vehicle.sysid,
                "compid": vehicle.compid,
                "autopilot": mission.autopilot,
                "items": len(mission.items),
                "source": mission.source,
                "first": describe_item(mission.items[0]),
                "last": describe_item(mission.items[-1]),
            }
        )
    if as_json:
        print(json.dumps({"dry_run": True, "vehicles": rows}, indent=2))
        return 0
    table = Table(title="upload --dry-run: nothing is sent")
    for column in ("vehicle", "connection", "sysid", "autopilot", "items", "first", "last"):
        table.add_column(column)
    for row in rows:
        table.add_row(
            row["id"],
            row["connection"],
            "discover" if row["sysid"] is None else str(row["sysid"]),
            row["autopilot"],
            str(row["items"]),
            row["first"],
            row["last"],
        )
    Console(width=max(140, Console().width)).print(table)
    if config.signing is not None:
        print(f"signing: outgoing messages signed with {config.signing.key_file}", file=sys.stdout)
    return 0
