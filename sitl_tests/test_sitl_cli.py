"""The command line a user runs, against ArduPlane SITL: `upload --fleet` and `start --at`.

``clotho-mission upload`` plans the fleet file's scenario and uploads and verifies every mission;
``clotho-mission start --simultaneous --at T`` releases every vehicle from its hold at T (nothing
is armed: the aircraft sit on the ground, and ArduPlane still takes the new current item; the
default timed release needs aircraft circling their holds, which test_sitl_fleet_flight.py flies). The vehicles' own
MISSION_CURRENT, read on another port, must show the release item, and not before T.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from clotho_mission.fleet.release import release_item
from clotho_mission.pipeline import plan_scenario
from clotho_mission.scenario.loader import load_scenario
from sitl_harness import (
    MSG_MISSION_CURRENT,
    HomeLocation,
    mission_current,
    sitl_fleet,
    write_fleet_file,
)

SCENARIO = Path(__file__).parent / "data" / "sitl_crossing.yaml"
CLI_TIMEOUT_S = 180.0


def _cli(*args: str) -> tuple[int, dict[str, object], float]:
    start = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "clotho_mission", *args, "--json"],
        capture_output=True,
        text=True,
        timeout=CLI_TIMEOUT_S,
        stdin=subprocess.DEVNULL,
    )
    seconds = time.monotonic() - start
    assert "Traceback" not in done.stderr, done.stderr
    try:
        data = json.loads(done.stdout)
    except json.JSONDecodeError as exc:
        raise AssertionError(f"not JSON: {done.stdout!r} / {done.stderr!r}") from exc
    return done.returncode, data, seconds


def _iso_utc(unix_s: float) -> str:
    moment = datetime.fromtimestamp(unix_s, tz=timezone.utc)
    return moment.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def test_cli_upload_then_timed_start_on_sitl(arduplane: Path, tmp_path: Path) -> None:
    scenario = load_scenario(SCENARIO)
    plan = plan_scenario(scenario)  # the CLI plans the same scenario again (deterministic)
    ids = [v.id for v in plan.vehicles]
    origin = scenario.origin
    homes = [HomeLocation(origin.lat_deg, origin.lon_deg, origin.alt_m, 90.0)] * len(ids)
    with sitl_fleet(arduplane, homes, tmp_path) as fleet:
        fleet_file = write_fleet_file(tmp_path / "fleet.yaml", ids, fleet, SCENARIO)

        status, uploaded, upload_s = _cli("upload", "--fleet", str(fleet_file))
        rows = {row["id"]: row for row in uploaded["vehicles"]}  # type: ignore[attr-defined]
        assert status == 0, uploaded
        for vp in plan.vehicles:
            assert vp.mission is not None
            assert rows[vp.id]["verified"] is True, rows[vp.id]
            assert rows[vp.id]["items"] == len(vp.mission.items)

        targets = {}
        for vp, instance in zip(plan.vehicles, fleet, strict=True):
            assert vp.mission is not None and instance.control is not None
            targets[instance.sysid] = release_item(vp.mission.items, vp.id)
            instance.set_message_interval(MSG_MISSION_CURRENT, 4.0)
            before = mission_current(instance.control, instance.sysid, 5.0)
            assert before is not None and before != targets[instance.sysid]

        at = time.time() + max(8.0, 2.0 * upload_s)  # room for the CLI to plan and connect
        proc = subprocess.Popen(
            [sys.executable, "-m", "clotho_mission", "start", "--fleet", str(fleet_file)]
            + ["--simultaneous", "--at", _iso_utc(at), "--json"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
        )
        seen: dict[int, float] = {}
        try:
            deadline = time.monotonic() + CLI_TIMEOUT_S
            while len(seen) < len(fleet) and time.monotonic() < deadline:
                for instance in fleet:
                    assert instance.control is not None
                    seq = mission_current(instance.control, instance.sysid, 0.02)
                    if seq == targets[instance.sysid] and instance.sysid not in seen:
                        seen[instance.sysid] = time.time()
            out, err = proc.communicate(timeout=CLI_TIMEOUT_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert proc.returncode == 0, (out, err)
        released = {row["id"]: row for row in json.loads(out)["vehicles"]}
    assert all(row["acknowledged"] for row in released.values()), released
    assert sorted(seen) == sorted(targets), f"release item never became current: {seen}"
    early = {sysid: at - t for sysid, t in seen.items() if t < at - 0.05}
    assert not early, f"released before --at by {early} s"
    lag = {sysid: round(t - at, 3) for sysid, t in seen.items()}
    assert max(lag.values()) < 5.0, lag
    print(
        f"\nSITL CLI: upload {upload_s:.1f} s (plan + upload + verify); release lag after --at {lag}"
    )
