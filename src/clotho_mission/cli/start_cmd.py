"""``clotho-mission start --fleet fleet.yaml [--at UTC] [--simultaneous]``: release the fleet.

Arms nothing. Every vehicle's mission is read back and checked against the plan; then each
vehicle's current item is set to its first route item A (the first NAV_WAYPOINT after the
NAV_LOITER_UNLIM hold) with MAV_CMD_DO_SET_MISSION_CURRENT, acknowledged per vehicle.

Default, timed: the plan's t = 0 is every aircraft's passage of its start point A, so each
vehicle is released at its own instant, computed from its position on its hold circle (read from
GLOBAL_POSITION_INT) and a model of how ArduPlane flies from there into A, so that the whole fleet
passes A at one instant T0. Each aircraft's NAVL1_PERIOD, NAVL1_DAMPING and ROLL_LIMIT_DEG
(PX4: NPFG_PERIOD, NPFG_DAMPING, FW_R_LIM) are read from it for that model; --l1-period,
--l1-damping and --roll-limit-deg override them for every aircraft. ``--at`` then means T0, the moment the fleet passes its start points
(default: the earliest the fleet can make). The schedule (vehicle, release at, predicted A at) is
printed before the first release. A vehicle that reports no position is not released, and says so.

``--simultaneous``: every vehicle released at one moment (now, or ``--at``); aircraft then pass A
up to a loiter turn apart (what the deconfliction does not cover).

``--keep-time``: after the release, stay connected and keep every released vehicle on its
schedule (DO_CHANGE_SPEED from its telemetry, the same keeper as the daemon's), with a live table
of each vehicle's schedule error, until every vehicle passes B or Ctrl-C (the vehicles then keep
their last commanded airspeed). Needs the fleet's plan (``plan:`` or ``scenario:``). Every
vehicle's commandable airspeed range is read from it (ArduPlane AIRSPEED_MIN/MAX, PX4
FW_AIRSPD_MIN/MAX) and the keeper stays inside it and the plan's. The fleet follows one shared
schedule clock: where one vehicle cannot keep its schedule inside its range, all slow (or hasten)
together, so their relative timing holds; the final table gives each vehicle's passage of B
against the plan, the clock's lowest rate and the arrival deviation.

Exit status 0 only when every vehicle acknowledged (and, keeping time, passed B within
``--arrival-tolerance`` seconds of its planned arrival).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clotho_mission.cli.upload_cmd import add_fleet_arguments, load_missions, plan_fleet
from clotho_mission.errors import InputError
from clotho_mission.fleet.clock import Clock, SystemClock

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table
else:  # rich is imported when a command first builds one (cli.lazy_rich)
    from clotho_mission.cli.lazy_rich import Console, Table

# The fleet stage (pymavlink links, the release and keeping loops) is imported when the command
# runs, so that other commands, which load this module to list it, do not pay for it.
if TYPE_CHECKING:
    from clotho_mission.fleet.config import FleetConfig
    from clotho_mission.fleet.keeping import KeepingRow
    from clotho_mission.fleet.release import PlannedRelease, ReleaseResult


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
        help="timed: the instant the fleet passes its start points A; with --simultaneous: the "
        "release moment. ISO 8601 in UTC (e.g. 2026-12-14T22:30:00Z); default: as soon as possible",
    )
    parser.add_argument(
        "--simultaneous",
        action="store_true",
        help="release every vehicle at one moment instead of timing each one's passage of A",
    )
    parser.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="X",
        help="vehicle seconds per wall second: a simulator's speed-up (default 1, real aircraft)",
    )
    parser.add_argument(
        "--partial",
        action="store_true",
        help="release the vehicles that are ready even if some are not",
    )
    # The timed release predicts ArduPlane's L1 flight from the hold to A: it must know each
    # aircraft's navigation tuning, read from the vehicle (PARAM_REQUEST_READ); the flags override.
    parser.add_argument(
        "--l1-period",
        type=float,
        metavar="S",
        help="override every aircraft's NAVL1_PERIOD (default: read from each vehicle)",
    )
    parser.add_argument(
        "--l1-damping",
        type=float,
        metavar="Z",
        help="override every aircraft's NAVL1_DAMPING (default: read from each vehicle)",
    )
    parser.add_argument(
        "--roll-limit-deg",
        type=float,
        metavar="DEG",
        help="override every aircraft's ROLL_LIMIT_DEG (default: read from each vehicle)",
    )
    parser.add_argument(
        "--keep-time",
        action="store_true",
        help="after the release, keep every vehicle on its schedule (airspeed commands) until B",
    )
    parser.add_argument(
        "--accept-wind",
        action="store_true",
        help="keeping time: release even where the wind the vehicles measure is predicted to "
        "break the plan's separation on the shared clock (default: refuse, by pair)",
    )
    parser.add_argument(
        "--keep-log",
        type=Path,
        metavar="FILE",
        help="keeping time: append one JSON line per vehicle per round to FILE (the telemetry "
        "the keeper acted on, its schedule time, the clock's rate, its progress and error, the "
        "airspeed sent), for the flight's record",
    )
    parser.add_argument(
        "--arrival-tolerance",
        type=float,
        default=1.0,
        metavar="S",
        help="keeping time: the largest passage-of-B error against the plan (s) that exits 0 "
        "(default 1)",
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
    from clotho_mission.fleet.config import load_fleet
    from clotho_mission.fleet.missions import resolve_missions
    from clotho_mission.fleet.release import release_fleet
    from clotho_mission.fleet.truth import Tuning
    from clotho_mission.fleet.wind_guard import wind_guard
    from clotho_mission.flight.release_model import PursuitModel

    config = load_fleet(args.fleet)
    at = parse_utc(args.at) if args.at else None
    if args.time_scale <= 0:
        raise InputError.single(
            "--time-scale", "", f"expected a positive number, got {args.time_scale}"
        )
    plan = kept_plan(config) if getattr(args, "keep_time", False) else None
    # keeping time, the missions come from the plan kept (a scenario is planned once)
    missions = (
        load_missions(config) if plan is None else resolve_missions(config, fleet_plan=lambda: plan)
    )
    results = release_fleet(
        config,
        missions,
        at_utc_s=at,
        clock=clock,
        allow_partial=args.partial,
        simultaneous=args.simultaneous,
        time_scale=args.time_scale,
        model=PursuitModel(),
        tuning=Tuning(overrides=tuning_overrides(args)),
        on_schedule=None if args.json else print_schedule,
        winds={} if args.simultaneous else expected_winds(config, plan),
        check_winds=None if plan is None or getattr(args, "accept_wind", False)
        else wind_guard(plan),
    )  # fmt: skip
    if plan is None or not args.json:
        print_results(results, as_json=args.json)
    released = bool(results) and all(r.acknowledged for r in results)
    if plan is None:
        return 0 if released else 1
    tolerance = float(getattr(args, "arrival_tolerance", 1.0))
    if not tolerance > 0:
        raise InputError.single(
            "--arrival-tolerance", "", f"expected a positive number, got {tolerance}"
        )
    rows = keep_time(config, plan, results, clock or SystemClock(), args)
    late = [r.id for r in rows if not on_time(r, tolerance)]
    ok = released and bool(rows) and not late
    if args.json:
        kept = [dataclasses.asdict(r) for r in rows]
        summary = dict(
            arrival_tolerance_s=tolerance, on_time=ok, late=late,
            min_rate=min((r.min_rate for r in rows), default=1.0),
            max_rate=max((r.max_rate for r in rows), default=1.0),
            arrival_deviation_s=rows[0].arrival_deviation_s if rows else None,
        )  # fmt: skip
        out = {"vehicles": release_rows(results), "keep_time": kept, "summary": summary}
        print(json.dumps(out, indent=2))
    else:
        print_arrivals(rows, tolerance)
    return 0 if ok else 1


def on_time(row: KeepingRow, tolerance_s: float) -> bool:
    """Passed B within ``tolerance_s`` of its planned arrival (NaN: never timed, not on time)."""
    return row.state == "passed B" and abs(row.arrival_error_s) <= tolerance_s


def print_arrivals(rows: list[KeepingRow], tolerance_s: float) -> None:
    """The final table: each vehicle's passage of B against the plan, the fleet clock's figures,
    and the verdict against the tolerance."""
    table = Table(title=f"arrivals at B against the plan (tolerance {tolerance_s:g} s)")
    for column in ("vehicle", "state", "arrival error (s)", "commands", "on time"):
        table.add_column(column)
    for r in rows:
        error = "" if r.arrival_error_s != r.arrival_error_s else f"{r.arrival_error_s:+.2f}"
        verdict = "[green]yes[/green]" if on_time(r, tolerance_s) else "[red]NO[/red]"
        table.add_row(r.id, r.state, error, str(r.commands), verdict)
    console = Console(width=max(120, Console().width))
    console.print(table)
    if rows:
        console.print(
            f"shared schedule clock: rate {min(r.min_rate for r in rows):.3f}.."
            f"{max(r.max_rate for r in rows):.3f}, "
            f"last rate {rows[0].rate:.3f}, fleet lag {rows[0].lag_s:+.1f} s, "
            f"predicted arrival deviation {rows[0].arrival_deviation_s:+.1f} s"
        )
    late = [r.id for r in rows if not on_time(r, tolerance_s)]
    if late:
        console.print(f"[red]not on time (beyond {tolerance_s:g} s): {', '.join(late)}[/red]")


def expected_winds(config: FleetConfig, plan: Any) -> dict[str, tuple[float, float]]:
    """The scenario's wind at each vehicle's altitude (the timed release predicts its hold and
    run-in in it, unless the vehicle reports its own WIND): from the plan kept, else the fleet
    file's plan or scenario (read, not planned); none without them, or when they cannot be read
    (the missions' own loading reports that)."""
    from clotho_mission.errors import ClothoError
    from clotho_mission.fleet.release_wind import winds_from_echo

    plan_file, scenario_file = getattr(config, "plan", None), getattr(config, "scenario", None)
    if plan is None and plan_file is not None:
        from clotho_mission.formats.fleet_plan import read_fleet_plan

        try:
            plan = read_fleet_plan(plan_file)
        except ClothoError:
            return {}
    if plan is not None:
        altitudes = {v.id: v.altitude_m for v in plan.vehicles}
        return winds_from_echo(plan.scenario_echo, altitudes)
    if scenario_file is None:
        return {}
    from clotho_mission.scenario.loader import load_scenario

    try:
        scenario = load_scenario(scenario_file)
    except ClothoError:
        return {}
    if scenario.wind.is_still:
        return {}
    return {v.id: scenario.wind.vector_at(v.altitude_m) for v in scenario.vehicles}


def kept_plan(config: FleetConfig) -> Any:
    """The fleet plan every vehicle keeps time on (refused before any release without one)."""
    plan = plan_fleet(config)
    ids = {v.id for v in plan.vehicles} if plan is not None else set()
    missing = [v.id for v in config.vehicles if v.id not in ids]
    if plan is None or missing:
        raise InputError.single(
            "--keep-time",
            "",
            "expected the fleet file to give the fleet's plan (`plan:` or `scenario:`) with "
            f"every vehicle in it; missing: {', '.join(missing) or 'the plan'}",
        )
    return plan


def keep_time(
    config: FleetConfig,
    plan: Any,
    results: list[ReleaseResult],
    clock: Clock,
    args: Any,
    should_stop: Any = None,
) -> list[KeepingRow]:
    """Keep the released vehicles' time (see the module doc); the final rows. ``should_stop``
    (a callable) ends it early (``simulate`` at the end of its flight)."""
    extra: dict[str, Any] = {} if should_stop is None else {"should_stop": should_stop}
    log_path = getattr(args, "keep_log", None)
    if log_path is not None:
        from clotho_mission.formats.jsonl import JsonLines, utc_iso

        log = JsonLines(Path(log_path))

        def record(entry: Any) -> None:
            log.append({"t_utc": utc_iso(entry.t_utc_s), **dataclasses.asdict(entry)})

        extra["on_record"] = record
    from rich.live import Live

    from clotho_mission.fleet.keeping import MavlinkFleetPort, keep_fleet_time
    from clotho_mission.fleet.links import LinkPool

    by_id = {v.id: v for v in config.vehicles}
    t0 = {}
    for r in results:
        moment = r.release_at_utc_s if args.simultaneous else r.predicted_a_utc_s
        moment = moment if moment is not None else r.sent_at_utc_s
        if r.acknowledged and moment is not None:
            t0[r.id] = moment
    if not t0:
        return []
    rows: list[KeepingRow] = []
    with LinkPool(config, None, clock) as pool:
        links = {}
        for r in results:
            if r.id in t0:
                v = by_id[r.id]
                links[r.id] = (pool.get(v.connection), int(r.sysid or v.sysid or 1), v.compid)
        timeout = max(by_id[i].link.timeout_s for i in t0)
        port = MavlinkFleetPort(links, clock, timeout)
        ranges = {
            i: airspeed_range(links[i], plan.vehicle(i).mission.autopilot, by_id[i], clock)
            for i in links
        }
        if args.json:  # no live table: the rows are printed at the end

            def keep(now: list[KeepingRow]) -> None:
                rows[:] = now

            try:
                rows = keep_fleet_time(
                    plan, t0, port, clock, time_scale=args.time_scale, on_rows=keep,
                    airspeed_ranges=ranges, **extra,
                )  # fmt: skip
            except KeyboardInterrupt:
                pass
            return rows
        console = Console(width=max(120, Console().width))
        with Live(keeping_table([]), console=console, refresh_per_second=2) as live:

            def show(now: list[KeepingRow]) -> None:
                rows[:] = now
                live.update(keeping_table(now))

            try:
                rows = keep_fleet_time(
                    plan, t0, port, clock, time_scale=args.time_scale, on_rows=show,
                    airspeed_ranges=ranges, **extra,
                )  # fmt: skip
            except KeyboardInterrupt:
                console.print("stopped (Ctrl-C): each vehicle keeps its last commanded airspeed")
    return rows


def airspeed_range(
    link: tuple[Any, int, int], autopilot: str, vehicle: Any, clock: Clock
) -> tuple[float | None, float | None]:
    """The vehicle's commandable airspeed range (its own convention) as it reports it; None
    where it did not answer (the plan's range alone then bounds the keeper)."""
    from clotho_mission.errors import ClothoError
    from clotho_mission.mavlink.params import read_params
    from clotho_mission.mission.vehicle_checks import enough, parameter_names, resolve

    rules = autopilot if autopilot in ("ardupilot", "px4") else "ardupilot"
    keys = ("airspeed_min", "airspeed_max")
    conn, sysid, compid = link
    try:
        raw = read_params(
            conn, sysid, compid, parameter_names(rules, keys), timeout_s=vehicle.link.timeout_s,
            retries=vehicle.link.retries, bytewise=rules == "px4", enough=enough(rules, keys),
            clock=clock.monotonic,
        )  # fmt: skip
    except ClothoError:
        raw = {}
    found = resolve(rules, raw, keys)
    low, high = found.get("airspeed_min"), found.get("airspeed_max")
    return (None if low is None else low.value, None if high is None else high.value)


def keeping_table(rows: list[KeepingRow]) -> Table:
    table = Table(title="keeping time (schedule error: + = behind)")
    for column in ("vehicle", "t (s)", "along path (m)", "error (m)", "error (s)", "airspeed",
                   "clock rate"):  # fmt: skip
        table.add_column(column, justify="right")
    table.add_column("state")
    table.add_column("commands", justify="right")

    def num(x: float, fmt: str) -> str:
        return "" if x != x else format(x, fmt)  # NaN: nothing yet

    for r in rows:
        table.add_row(
            r.id, num(r.t_s, ".1f"), num(r.s_m, ".0f"), num(r.error_m, "+.1f"),
            num(r.error_s, "+.2f"), "" if r.airspeed_ms is None else f"{r.airspeed_ms:.2f}",
            f"{r.rate:.3f}", r.state, str(r.commands),
        )  # fmt: skip
    return table


def tuning_overrides(args: argparse.Namespace) -> dict[str, float]:
    """The tuning flags given (by setting key), each checked to be positive."""
    given = {
        "l1_period": args.l1_period,
        "l1_damping": args.l1_damping,
        "roll_limit": args.roll_limit_deg,
    }
    for key, value in given.items():
        if value is not None and not value > 0:
            flag = {"l1_period": "--l1-period", "l1_damping": "--l1-damping"}.get(
                key, "--roll-limit-deg"
            )
            raise InputError.single(flag, "", f"expected a positive number, got {value}")
    return {k: float(v) for k, v in given.items() if v is not None}


def _utc(seconds: float | None) -> str:
    if seconds is None:
        return ""
    return datetime.fromtimestamp(seconds, tz=timezone.utc).isoformat(timespec="milliseconds")


def print_schedule(rows: list[PlannedRelease]) -> None:
    """The timed release schedule, before the first release."""
    table = Table(title="release schedule (every vehicle over its start point A at one instant)")
    for column in (
        "vehicle", "release at (UTC)", "predicted A at (UTC)", "release -> A (s)",
        "A per s of release",
    ):  # fmt: skip
        table.add_column(column)
    for r in rows:
        table.add_row(
            r.id, _utc(r.release_at_utc_s), _utc(r.predicted_a_utc_s), f"{r.time_to_a_s:.1f}",
            f"{r.sensitivity:.1f}",
        )  # fmt: skip
    Console(width=max(140, Console().width)).print(table)


def release_rows(results: list[ReleaseResult]) -> list[dict[str, Any]]:
    return [
        dict(
            r.to_dict(),
            sent_at_utc=_utc(r.sent_at_utc_s),
            release_at_utc=_utc(r.release_at_utc_s),
            predicted_a_utc=_utc(r.predicted_a_utc_s),
        )
        for r in results
    ]


def print_results(results: list[ReleaseResult], *, as_json: bool) -> None:
    if as_json:
        print(json.dumps({"vehicles": release_rows(results)}, indent=2))
        return
    table = Table(title="start (release from hold)")
    for column in ("vehicle", "item", "sent at (UTC)", "predicted A at (UTC)", "acknowledged"):
        table.add_column(column)
    table.add_column("error")
    for r in results:
        table.add_row(
            r.id,
            "" if r.seq is None else str(r.seq),
            _utc(r.sent_at_utc_s),
            _utc(r.predicted_a_utc_s),
            "[green]yes[/green]" if r.acknowledged else "[red]NO[/red]",
            r.error or "",
        )
    Console(width=max(120, Console().width)).print(table)
