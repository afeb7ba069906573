"""Upload benchmark: upload + read-back + compare, 1 and 10 vehicles, against simulated vehicles.

Each vehicle is a MAVSDK MissionRawServer (:mod:`clotho_mission.mavlink.sim`) on its own loopback
UDP port, so every vehicle has its own link, as with one radio per aircraft. Reported per run:
total wall seconds for the fleet (from the call to the last verified vehicle, including the wait
for first heartbeats), and per vehicle the transfer seconds (upload + download + compare) and
items/s over its link. Where MAVProxy is installed (``pip install MAVProxy``; not a dependency of
ours) its ``wp load`` of the same .waypoints file to the same kind of vehicle runs beside it;
MAVProxy reports upload only (no read-back), so it is compared with our upload part.

Run: ``python -m clotho_mission.bench.upload [--items 300] [--vehicles 1,10] [--json]``.
Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import argparse
import json
import re
import select
import shutil
import statistics
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from clotho_mission.bench import BenchOptions, BenchTable, register
from clotho_mission.fleet.config import parse_fleet
from clotho_mission.fleet.runner import upload_fleet
from clotho_mission.mavlink.sim import SimulatedFleet
from clotho_mission.mission.items import Home, MissionItem

NAME = "upload"
_MAVPROXY_DONE = re.compile(r"Loaded (\d+) waypoints in ([0-9.]+)s")


def bench_mission(
    count: int, lat_deg: float = 41.1155, lon_deg: float = 14.1781
) -> tuple[MissionItem, ...]:
    """A representative mission of ``count`` items: home, takeoff, hold, dense waypoints with a
    speed change every 20 items (the shape our missions have: acceptance radius >= 1 m)."""
    lat, lon = int(lat_deg * 1e7), int(lon_deg * 1e7)
    items = [
        MissionItem(0, 0, 16, x=lat, y=lon, z=50.0),
        MissionItem(1, 3, 22, param1=10.0, z=60.0),
        MissionItem(2, 3, 17, param3=80.0, x=lat + 2000, y=lon, z=100.0),
    ]
    for seq in range(3, count):
        if seq % 20 == 0:
            items.append(MissionItem(seq, 2, 178, param1=0.0, param2=18.0 + seq % 5, param3=-1.0))
        else:
            items.append(
                MissionItem(seq, 3, 16, param2=1.0, x=lat + 90 * seq, y=lon + 70 * seq, z=100.0)
            )
    return tuple(items)


def run_ours(vehicles: int, items: int, workdir: Path) -> dict[str, Any]:
    """One fleet upload+verify of ``vehicles`` x ``items`` against fresh simulated vehicles."""
    mission = bench_mission(items)
    home = Home.from_item(mission[0])  # the simulated vehicles sit at the mission's home
    homes = {s: [home.lat_deg, home.lon_deg, home.alt_m] for s in range(1, vehicles + 1)}
    with SimulatedFleet.start(vehicles, homes=homes) as sim:
        (workdir / "plan.json").write_text("{}")
        raw = {
            "plan": "plan.json",
            "vehicles": {
                f"uav{v.sysid}": {"connection": v.connection, "sysid": v.sysid}
                for v in sim.vehicles
            },
        }
        config = parse_fleet(raw, workdir / "fleet.yaml")
        started = time.monotonic()
        results = upload_fleet(config, {v.id: mission for v in config.vehicles})
        total = time.monotonic() - started
    transfer = [r.transfer_seconds for r in results]
    rates = [items / t for t in transfer if t > 0]
    return {
        "vehicles": vehicles,
        "items": items,
        "verified": sum(r.verified for r in results),
        "total_s": round(total, 3),
        "transfer_s_max": round(max(transfer), 3),
        "transfer_s_median": round(statistics.median(transfer), 3),
        "items_per_s_per_link_min": round(min(rates), 1) if rates else 0.0,
        "items_per_s_per_link_median": round(statistics.median(rates), 1) if rates else 0.0,
        "retries": sum(r.retries for r in results),
    }


def run_mavproxy(items: int, workdir: Path, timeout_s: float = 60.0) -> dict[str, Any]:
    """MAVProxy's ``wp load`` of the same mission as a .waypoints file, one simulated vehicle."""
    exe = shutil.which("mavproxy.py")
    if exe is None:
        return {
            "tool": "MAVProxy wp load",
            "skipped": "MAVProxy not installed (pip install MAVProxy)",
        }
    from clotho_mission.formats.waypoints import write_waypoints

    path = workdir / f"bench_{items}.waypoints"
    write_waypoints(path, bench_mission(items))
    with SimulatedFleet.start(1) as sim:
        vehicle = sim.vehicles[0]
        started = time.monotonic()
        proc = subprocess.Popen(
            [
                exe,
                f"--master={vehicle.connection}",
                f"--target-system={vehicle.sysid}",
                "--target-component=1",
                "--non-interactive",
                f"--state-basedir={workdir}",
                f"--cmd=wp load {path}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        reported: float | None = None
        try:
            assert proc.stdout is not None
            deadline = started + timeout_s
            while time.monotonic() < deadline and reported is None:
                ready, _, _ = select.select([proc.stdout], [], [], 0.5)
                if not ready:
                    continue
                line = proc.stdout.readline()
                if not line:
                    break
                match = _MAVPROXY_DONE.search(line)
                if match:
                    reported = float(match.group(2))
            wall = time.monotonic() - started
        finally:
            proc.kill()
            proc.wait(timeout=10)
        stored = len(vehicle.stored_mission())
    if reported is None:
        return {
            "tool": "MAVProxy wp load",
            "items": items,
            "failed": f"no completion within {timeout_s:g} s",
        }
    return {
        "tool": "MAVProxy wp load",
        "items": items,
        "upload_s": reported,
        "items_per_s": round(items / reported, 1) if reported > 0 else None,
        "wall_s_including_start": round(wall, 2),
        "stored_items": stored,
    }


def run(
    *, vehicle_counts: Sequence[int] = (1, 10), items: int = 300, mavproxy: bool = True
) -> dict[str, Any]:
    """The whole upload benchmark as a JSON-able dict (the bench suite's entry point)."""
    with tempfile.TemporaryDirectory(prefix="clotho-bench-upload-") as tmp:
        work = Path(tmp)
        ours = [run_ours(n, items, work) for n in vehicle_counts]
        peers = [run_mavproxy(items, work)] if mavproxy else []
    return {"name": NAME, "ours": ours, "peers": peers}


@register("upload", "upload + verify time and items/s per link, 1 and 10 simulated vehicles")
def bench_suite(options: BenchOptions) -> list[BenchTable]:
    """The bench suite entry: best of ``options.repeat`` runs per fleet size, MAVProxy beside."""
    items = 100 if options.quick else 300
    counts = (1, 3) if options.quick else (1, 10)
    rows = []
    with tempfile.TemporaryDirectory(prefix="clotho-bench-upload-") as tmp:
        work = Path(tmp)
        for n in counts:
            runs = []
            for k in range(max(1, options.repeat)):
                options.report(f"upload: {n} vehicle(s) x {items} items, run {k + 1}")
                runs.append(run_ours(n, items, work))
            rows.append(min(runs, key=lambda r: r["total_s"]))
        options.report("upload: MAVProxy wp load")
        peer = run_mavproxy(items, work)
    notes = [
        "simulated vehicles: MAVSDK MissionRawServer, one loopback UDP port (link) each",
        "total_s: from the call to the last verified vehicle, including the first-heartbeat wait",
        "transfer: upload + read-back + compare per vehicle; items/s per link = items / transfer",
    ]
    if "skipped" in peer or "failed" in peer:
        notes.append(f"MAVProxy wp load: {peer.get('skipped') or peer.get('failed')}")
    else:
        notes.append(
            f"MAVProxy wp load (upload only, no read-back) of the same {items} items as .waypoints: "
            f"{peer['upload_s']} s, {peer['items_per_s']} items/s"
        )
    table = BenchTable(
        "Upload + verify (simulated vehicles on loopback)",
        columns=(
            "vehicles",
            "items",
            "verified",
            "total_s",
            "transfer_s_max",
            "items_per_s_per_link_min",
            "items_per_s_per_link_median",
            "retries",
        ),
        rows=rows,
        notes=notes,
        labels={
            "items_per_s_per_link_min": "items/s/link min",
            "items_per_s_per_link_median": "items/s/link median",
        },
    )
    peer_table = BenchTable(
        "MAVProxy wp load, same mission, one simulated vehicle",
        columns=tuple(
            k
            for k in ("tool", "items", "upload_s", "items_per_s", "skipped", "failed")
            if k in peer
        ),
        rows=[peer],
    )
    return [table, peer_table]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--items", type=int, default=300)
    parser.add_argument("--vehicles", default="1,10", help="comma-separated fleet sizes")
    parser.add_argument("--no-mavproxy", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    counts = [int(n) for n in args.vehicles.split(",") if n]
    report = run(vehicle_counts=counts, items=args.items, mavproxy=not args.no_mavproxy)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=f"upload + verify, {args.items} items per vehicle, simulated vehicles on loopback"
    )
    for column in (
        "vehicles",
        "verified",
        "total s",
        "transfer s (max)",
        "items/s per link (min / median)",
        "retries",
    ):
        table.add_column(column, justify="right")
    for row in report["ours"]:
        table.add_row(
            str(row["vehicles"]),
            str(row["verified"]),
            f"{row['total_s']:.2f}",
            f"{row['transfer_s_max']:.2f}",
            f"{row['items_per_s_per_link_min']:.0f} / {row['items_per_s_per_link_median']:.0f}",
            str(row["retries"]),
        )
    console = Console()
    console.print(table)
    for peer in report["peers"]:
        console.print(peer)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
