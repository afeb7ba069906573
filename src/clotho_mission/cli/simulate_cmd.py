"""``clotho-mission simulate PLAN``: fly a fleet plan with simulated vehicles on loopback, end to end.

The whole job with no aircraft: flying simulated ArduPlanes (:mod:`clotho_mission.mavlink.sim_flight`,
kinematic, speaking MAVLink on loopback UDP in a child process, ``--speedup`` x faster than the
wall clock) start airborne on their holds; then exactly what an operator runs against real
vehicles: the verified upload (parameters and home read and judged first), the timed release
(``start``), and with ``--keep-time`` the closed-loop time-keeping (``start --keep-time``, the
same keeper as the daemon's), the ground side keeping time at ``--time-scale`` = the speed-up.
The simulated wind is the scenario's unless ``--wind-speed`` / ``--wind-from`` give another one
(a wind the plan does not know). At the end the flown table, measured on the simulated truth:
each aircraft's passage of A against T0, its arrival at B against the plan, and the closest pair
over the whole flight (holds, run-ins, route, end loiters). Exit status 0 when every vehicle
verified, was released and arrived.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clotho_mission.errors import InputError

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table
else:  # rich is imported when a command first builds one (cli.lazy_rich)
    from clotho_mission.cli.lazy_rich import Console, Table

#: vehicle seconds flown on after the last planned arrival before the flight is ended
EXTRA_S = 30.0
#: vehicle seconds the vehicles circle their holds before the release is asked for: they are put
#: on their circles level and unsettled, and a schedule taken from one still settling is wrong for
#: minutes. After 5 s, in the 10-aircraft corridor in 10 m/s from 0 (x2, 2026-12-18), one release
#: was scheduled 5-7 s off (every later reading said so, each beyond the 3 s a correction may
#: move) and passed A 21 s late; after 120 s the ten passed A within 0.23 s (ArduPlane SITL's
#: holds have circled for minutes when `start` runs: takeoff, climb, the others' holds)
SETTLE_S = 120.0
#: about two loiter turns of case 3's holds: the vehicle time the timed release predicts ahead
HORIZON_HINT_S = 230.0


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="fly a fleet plan with simulated vehicles: upload, timed release, time-keeping",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("plan", metavar="PLAN", help="fleet_plan.json, or the folder holding it")
    parser.add_argument(
        "--keep-time", action="store_true", help="keep every vehicle on its schedule (as start)"
    )
    parser.add_argument(
        "--wind-speed", type=float, metavar="M/S", help="simulated wind (default: the scenario's)"
    )
    parser.add_argument(
        "--wind-from", type=float, default=270.0, metavar="DEG",
        help="compass direction the simulated wind blows from (default 270)",
    )  # fmt: skip
    parser.add_argument(
        "--speedup", type=float, default=10.0, metavar="X",
        help="vehicle seconds per wall second (default 10, as SITL runs)",
    )  # fmt: skip
    parser.add_argument(
        "--accept-wind", action="store_true",
        help="keeping time: release even where the measured wind is predicted to break the "
        "plan's separation (as start)",
    )  # fmt: skip
    parser.add_argument(
        "--keep-log", type=Path, metavar="FILE",
        help="keeping time: the keeper's record of the flight, one JSON line per vehicle per "
        "round (as start)",
    )  # fmt: skip
    parser.add_argument(
        "--track", type=Path, metavar="FILE",
        help="write the simulated truth as JSON: each vehicle's [t_s, east_m, north_m, up_m, "
        "item] once a second in the plan's ENU frame, t_s from T0 (as sitl_tests' reports)",
    )  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from clotho_mission.fleet.clock import SystemClock
    from clotho_mission.fleet.missions import resolve_missions
    from clotho_mission.fleet.release import release_fleet
    from clotho_mission.fleet.wind_guard import wind_guard
    from clotho_mission.flight.release_model import PursuitModel
    from clotho_mission.formats.fleet_plan import read_fleet_plan
    from clotho_mission.mavlink.sim_flight import FlyingFleetProcess

    if not 0 < args.speedup <= 50:
        raise InputError.single(
            "--speedup", "", f"expected a number in (0, 50], got {args.speedup}"
        )
    if args.wind_speed is not None and not 0 <= args.wind_speed <= 40:
        raise InputError.single(
            "--wind-speed", "", f"expected m/s in [0, 40], got {args.wind_speed}"
        )
    path = Path(args.plan)
    plan = read_fleet_plan(path / "fleet_plan.json" if path.is_dir() else path)
    short = [v.id for v in plan.vehicles if v.trajectory is None or v.mission is None]
    if short:
        raise InputError.single(
            str(path), "vehicles", f"expected every vehicle's trajectory and mission: {short}"
        )
    config = simulated_config(plan, path)
    missions = resolve_missions(config, plan)
    wind = simulated_wind(plan, args.wind_speed, args.wind_from)
    say = Console(stderr=True)
    specs = vehicle_specs(config, missions)
    say.print(
        f"simulating {len(specs)} ArduPlane(s) on loopback at x{args.speedup:g}; wind "
        + (", ".join(f"{b.speed_ms:g} m/s from {b.from_deg:g} deg" for b in wind.bands) or "none")
    )
    with FlyingFleetProcess(specs, plan.frame, wind, speedup=args.speedup) as fleet:
        config = dataclasses.replace(
            config,
            vehicles=tuple(
                dataclasses.replace(v, connection=f.connection)
                for v, f in zip(config.vehicles, fleet.vehicles, strict=True)
            ),
        )
        from clotho_mission.cli.start_cmd import (
            keep_time,
            print_results,
            print_schedule,
            release_rows,
        )
        from clotho_mission.cli.upload_cmd import print_results as print_uploads
        from clotho_mission.cli.upload_cmd import upload_with_progress

        uploads = upload_with_progress(config, missions, show=not args.json)
        if not args.json:
            print_uploads(uploads, as_json=False)
        if not all(r.verified for r in uploads):
            return 1
        from_s = fleet.now_s()
        fleet.wait_for(from_s + SETTLE_S)
        guard = None if not args.keep_time or args.accept_wind else wind_guard(plan)
        released = release_fleet(
            config, missions, time_scale=args.speedup, model=PursuitModel(),
            on_schedule=None if args.json else print_schedule, check_winds=guard,
        )  # fmt: skip
        if not args.json:
            print_results(released, as_json=False)
        if not all(r.acknowledged and r.predicted_a_utc_s for r in released):
            if any("no common passage time" in (r.error or "") for r in released):
                say.print(
                    f"the timed release predicts two loiter turns ahead, {HORIZON_HINT_S:g} s "
                    f"of vehicle time (~{HORIZON_HINT_S / args.speedup:.0f} s of wall time at "
                    f"x{args.speedup:g}), and must finish predicting within it: on a busy "
                    "machine, lower --speedup"
                )
            return 1
        t0_utc = float(released[0].predicted_a_utc_s or 0.0)
        t0_s = fleet.vehicle_time_of(t0_utc)
        end_s = t0_s + max(_arrival_s(v) for v in plan.vehicles) + EXTRA_S
        kept: list[Any] = []
        if args.keep_time:
            keep_args = argparse.Namespace(
                json=args.json, simultaneous=False, time_scale=args.speedup,
                keep_log=args.keep_log,
            )  # fmt: skip
            kept = keep_time(
                config, plan, released, SystemClock(), keep_args,
                should_stop=lambda: fleet.now_s() >= end_s,
            )  # fmt: skip
        fleet.wait_for(end_s)
        track = fleet.track()
    figures = flown(plan, track, t0_s, from_s)
    if args.track is not None:
        from clotho_mission.formats.atomic import write_text_atomic

        write_text_atomic(args.track, json.dumps(track_json(plan, track, t0_s)))
    if args.json:
        out = {
            "speedup": args.speedup,
            "wind": [dataclasses.asdict(b) for b in wind.bands],
            "release": release_rows(released),
            "keep_time": [dataclasses.asdict(r) for r in kept],
            "flown": _figures_dict(figures),
        }
        print(json.dumps(out, indent=2))
    else:
        print_flown(figures, plan, args.keep_time)
    arrived = all(math.isfinite(a) for a in figures.arrival_s)
    return 0 if arrived else 1


def simulated_config(plan: Any, source: Path) -> Any:
    """A fleet of the plan's vehicles, system ids 1..n in plan order (connections set later)."""
    from clotho_mission.fleet.config import FleetConfig, LinkSettings, VehicleConfig

    link = LinkSettings()
    vehicles = tuple(
        VehicleConfig(v.id, "udpout:127.0.0.1:0", k + 1, 1, v.mission.autopilot, None, link)
        for k, v in enumerate(plan.vehicles)
    )
    return FleetConfig(source.resolve(), None, None, vehicles, link, None)


def simulated_wind(plan: Any, speed_ms: float | None, from_deg: float) -> Any:
    """The wind the simulated vehicles fly in: the given one, else the scenario's."""
    from clotho_mission.scenario.model import WindBand
    from clotho_mission.sim.wind import Wind

    if speed_ms is not None:
        return Wind((WindBand(float(speed_ms), float(from_deg) % 360.0),))
    wind = plan.scenario_echo.get("wind")
    bands = wind if isinstance(wind, list) else ([wind] if isinstance(wind, dict) else [])
    return Wind(
        tuple(
            WindBand(float(b["speed"]), float(b["from_deg"]), b.get("below_m"))
            for b in bands
            if float(b.get("speed", 0.0)) > 0
        )
    )


def vehicle_specs(config: Any, missions: Any) -> list[Any]:
    """Each vehicle at its mission's planned home, spread round its hold (golden angle)."""
    from clotho_mission.mavlink.sim_autopilot import SimVehicleSpec

    specs = []
    for k, v in enumerate(config.vehicles):
        home = missions[v.id].planned_home
        if home is None:
            raise InputError.single("PLAN", f"vehicles[{k}]", "expected a mission with a home")
        specs.append(SimVehicleSpec(int(v.sysid), home, (137.5 * k) % 360.0))
    return specs


def flown(plan: Any, track: Any, t0_s: float, from_s: float) -> Any:
    from clotho_mission.sim.flown import Pose, flown_figures

    return flown_figures(
        track,
        [v.id for v in plan.vehicles],
        [Pose(*v.path.start_pose) for v in plan.vehicles],
        [Pose(*v.path.end_pose) for v in plan.vehicles],
        [_arrival_s(v) for v in plan.vehicles],
        t0_s,
        from_s,
    )


def track_json(plan: Any, track: Any, t0_s: float, every_s: float = 1.0) -> dict[str, Any]:
    """The simulated truth, one sample per ``every_s`` of vehicle time (plan order = sysids)."""
    import numpy as np

    t = np.asarray(track.t_s) - t0_s
    keep = np.flatnonzero(np.diff(np.floor(t / every_s), prepend=-np.inf) > 0)
    vehicles = {}
    for k, v in enumerate(plan.vehicles):
        rows = np.column_stack([t[keep], track.east_m[keep, k], track.north_m[keep, k],
                                track.up_m[keep, k]]).round(2)  # fmt: skip
        vehicles[v.id] = [[*map(float, r), int(track.item[i, k])] for r, i in zip(rows, keep)]
    return {"format": "clotho-mission/simulated-track", "t0_vehicle_s": t0_s, "vehicles": vehicles}


def _arrival_s(vehicle: Any) -> float:
    return float(vehicle.trajectory.arrival_s)


def _figures_dict(f: Any) -> dict[str, Any]:
    return {
        "ids": list(f.ids),
        "a_error_s": list(f.a_error_s),
        "arrival_error_s": list(f.arrival_error_s),
        "a_spread_s": f.a_spread_s,
        "arrival_spread_s": f.arrival_spread_s,
        "closest": {"a": f.closest[0], "b": f.closest[1], "m": f.closest[2], "t_s": f.closest[3]},
    }


def print_flown(f: Any, plan: Any, kept: bool) -> None:
    table = Table(title="flown (simulated truth)" + (", keeping time" if kept else ""))
    for column in (
        "vehicle",
        "over A vs T0 (s)",
        "arrival (s)",
        "planned (s)",
        "arrival error (s)",
    ):
        table.add_column(column, justify="right")

    def num(x: float, fmt: str) -> str:
        return format(x, fmt) if math.isfinite(x) else "never"

    t0 = f.a_pass_s[0] - f.a_error_s[0] if math.isfinite(f.a_pass_s[0]) else math.nan
    for k, vid in enumerate(f.ids):
        planned = _arrival_s(plan.vehicles[k])
        table.add_row(
            vid, num(f.a_error_s[k], "+.2f"), num(f.arrival_s[k] - t0, ".1f"),
            f"{planned:.1f}", num(f.arrival_error_s[k], "+.2f"),
        )  # fmt: skip
    console = Console(width=max(100, Console().width))
    console.print()
    console.print(table)
    r_safe = plan.scenario_echo.get("deconfliction", {}).get("safety_distance")
    a, b, d, _t = f.closest
    console.print(
        f"A passages spread {f.a_spread_s:.2f} s; arrivals spread {f.arrival_spread_s:.2f} s; "
        f"closest pair over the whole flight {d:.1f} m ({a}, {b})"
        + (f", R_safe {r_safe:g} m" if r_safe is not None else "")
    )
