"""Upload measurements against simulated vehicles (MAVSDK MissionRawServer) on loopback.

``python -m clotho_mission.mavlink.measure parallel`` : N vehicles x M items, upload + verify in
parallel (one link and thread per vehicle); ``python -m clotho_mission.mavlink.measure loss`` : the
loss table (verified / clear failure / false success, time, retries) through the lossy proxy.
Both print JSON. bench/upload.py can call :func:`parallel_upload` and :func:`loss_table`.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from clotho_mission.errors import ClothoError, UploadError
from clotho_mission.mission.items import MissionItem

from .link import open_link
from .mission_client import MissionClient
from .readback import as_transmitted
from .sim import LossyProxy, SimulatedFleet


def synthetic_mission(n: int, seed: int = 0) -> tuple[MissionItem, ...]:
    """n items shaped like ours: home, takeoff, waypoints, a speed change every 20, a loiter."""
    lat, lon = 411155000, 141781000
    items = [MissionItem(0, 0, 16, x=lat, y=lon, z=50.0)]
    items.append(MissionItem(1, 6, 22, param1=12.0, param4=math.nan, x=lat, y=lon, z=40.0))
    for seq in range(2, n - 1):
        if seq % 20 == 0:
            items.append(MissionItem(seq, 2, 178, param2=14.5 + (seq % 7) * 0.5, param3=-1.0))
        else:
            a = 0.013 * seq + seed
            items.append(
                MissionItem(
                    seq, 6, 16, param2=25.0, param4=math.nan,
                    x=lat + int(9000 * math.sin(a)) + 37 * seq,
                    y=lon + int(12000 * math.cos(a)) + 101 * seed,
                    z=100.0 + 0.25 * (seq % 9),
                )
            )  # fmt: skip
    items.append(MissionItem(n - 1, 6, 17, param3=80.0, param4=math.nan, x=lat, y=lon, z=100.0))
    return tuple(items[:n])


def _same(a: Sequence[MissionItem], b: Sequence[MissionItem]) -> bool:
    def key(i: MissionItem) -> tuple[object, ...]:
        t = as_transmitted(i)
        return (t.seq, t.frame, t.command, t.x, t.y, t.autocontinue) + tuple(
            repr(v) for v in (t.param1, t.param2, t.param3, t.param4, t.z)
        )

    return [key(i) for i in a] == [key(i) for i in b]


@dataclass(frozen=True)
class VehicleRun:
    sysid: int
    ok: bool
    seconds: float  # upload + read-back + compare
    upload_s: float
    retries: int
    error: str = ""


def parallel_upload(vehicles: int = 10, items: int = 300) -> dict[str, object]:
    """Upload + verify ``items`` to each of ``vehicles`` simulated vehicles at once."""
    with SimulatedFleet.start(vehicles) as fleet:
        missions = {v.sysid: synthetic_mission(items, seed=v.sysid) for v in fleet.vehicles}
        links = {v.sysid: open_link(v.connection) for v in fleet.vehicles}
        runs: list[VehicleRun] = []
        lock = threading.Lock()

        def one(v: object) -> None:
            sysid = v.sysid  # type: ignore[attr-defined]
            client = MissionClient(links[sysid], sysid, 1, vehicle_name=f"uav{sysid}")
            t0 = time.perf_counter()
            try:
                rep = client.upload_verified(missions[sysid])
                t_up = rep.seconds
                run = VehicleRun(sysid, True, time.perf_counter() - t0, t_up, rep.retries)
            except ClothoError as exc:
                run = VehicleRun(sysid, False, time.perf_counter() - t0, 0.0, 0, str(exc))
            with lock:
                runs.append(run)

        t0 = time.perf_counter()
        threads = [threading.Thread(target=one, args=(v,)) for v in fleet.vehicles]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        total = time.perf_counter() - t0
        stored_ok = all(_same(v.stored_mission(), missions[v.sysid]) for v in fleet.vehicles)
        for link in links.values():
            link.close()
    rates = [items / r.seconds for r in runs if r.ok]
    return {
        "vehicles": vehicles,
        "items": items,
        "total_s": round(total, 3),
        "verified": sum(r.ok for r in runs),
        "stored_equals_sent": stored_ok,
        "items_per_s_per_link_min": round(min(rates), 1) if rates else 0.0,
        "items_per_s_per_link_median": round(statistics.median(rates), 1) if rates else 0.0,
        "runs": [asdict(r) for r in sorted(runs, key=lambda r: r.sysid)],
    }


def loss_table(
    losses: Sequence[float] = (0.0, 0.1, 0.3),
    runs: int = 20,
    items: int = 40,
    duplicate: float = 0.05,
    reorder: float = 0.05,
) -> list[dict[str, object]]:
    """Per loss rate: verified / clear failures / false successes over ``runs`` uploads."""
    table = []
    for loss in losses:
        verified = failed = false_success = 0
        times: list[float] = []
        retries: list[int] = []
        reasons: dict[str, int] = {}
        for run in range(runs):
            mission = synthetic_mission(items, seed=run)
            # a fresh vehicle per run: a failed transfer must not slow down the next one
            with SimulatedFleet.start(1) as fleet:
                v = fleet.vehicles[0]
                with (
                    LossyProxy(
                        [v.port], loss=loss, duplicate=duplicate, reorder=reorder, seed=1000 + run
                    ) as proxy,
                    open_link(proxy.connection) as link,
                ):
                    client = MissionClient(
                        link, v.sysid, 1, vehicle_name="uav1", item_timeout_s=0.1
                    )
                    t0 = time.perf_counter()
                    try:
                        rep = client.upload_verified(mission)
                        ok = True
                    except UploadError as exc:
                        ok = False
                        key = f"{exc.operation}:{exc.result}"
                        reasons[key] = reasons.get(key, 0) + 1
                    times.append(time.perf_counter() - t0)
                stored = v.stored_mission()
            if ok:
                retries.append(rep.retries)
                if _same(stored, mission):
                    verified += 1
                else:
                    false_success += 1
            else:
                failed += 1
        table.append(
            {
                "loss": loss,
                "runs": runs,
                "items": items,
                "verified": verified,
                "clear_failure": failed,
                "false_success": false_success,
                "failure_reasons": reasons,
                "median_s": round(statistics.median(times), 2),
                "max_s": round(max(times), 2),
                "median_retries": statistics.median(retries) if retries else None,
            }
        )
    return table


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="mission upload measurements on loopback")
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("parallel")
    p.add_argument("--vehicles", type=int, default=10)
    p.add_argument("--items", type=int, default=300)
    q = sub.add_parser("loss")
    q.add_argument("--runs", type=int, default=20)
    q.add_argument("--items", type=int, default=40)
    q.add_argument("--losses", default="0,0.1,0.3")
    args = parser.parse_args(argv)
    if args.what == "parallel":
        out: object = parallel_upload(args.vehicles, args.items)
    else:
        out = loss_table([float(x) for x in args.losses.split(",")], args.runs, args.items)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
