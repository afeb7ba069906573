"""Vehicle truth against ArduPlane SITL: `upload --fleet` refuses what the aircraft would not fly.

Three instances of the crossing scenario: the first gets AIRSPEED_MAX set (PARAM_SET) below its
plan's fastest DO_CHANGE_SPEED, so ArduPlane would ignore that speed command (Plane::do_change_speed);
the third is launched 100 m north of the plan's home. `clotho-mission upload` must refuse both by
name (parameter, value, plan's value; nothing sent) and upload and verify the second.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

from clotho_mission.mavlink.params import read_home, read_params
from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED, SPEED_TYPE_AIRSPEED
from clotho_mission.pipeline import plan_scenario
from clotho_mission.scenario.loader import load_scenario
from sitl_harness import HomeLocation, sitl_fleet, write_fleet_file

SCENARIO = Path(__file__).parent / "data" / "sitl_crossing.yaml"
NORTH_100M_DEG = 100.0 / 111_195.0


def test_upload_refuses_a_too_fast_plan_and_a_foreign_home_on_sitl(
    arduplane: Path, tmp_path: Path
) -> None:
    scenario = load_scenario(SCENARIO)
    plan = plan_scenario(scenario)
    ids = [v.id for v in plan.vehicles]
    o = scenario.origin
    homes = [HomeLocation(o.lat_deg, o.lon_deg, o.alt_m, 90.0) for _ in ids]
    homes[2] = HomeLocation(o.lat_deg + NORTH_100M_DEG, o.lon_deg, o.alt_m, 90.0)
    first = plan.vehicles[0].mission
    assert first is not None
    speeds = [
        it.param2
        for it in first.items
        if it.command == CMD_DO_CHANGE_SPEED and it.param1 == SPEED_TYPE_AIRSPEED and it.param2 > 0
    ]
    limit = float(math.floor(max(speeds)) - 1)  # below the fastest command, above AIRSPEED_MIN
    with sitl_fleet(arduplane, homes, tmp_path) as fleet:
        slow = fleet[0]
        assert slow.control is not None
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            slow.control.send_param_set(slow.sysid, 1, "AIRSPEED_MAX", limit)
            got = read_params(slow.control, slow.sysid, 1, ["AIRSPEED_MAX"], timeout_s=1.0)
            if got.get("AIRSPEED_MAX") == limit:
                break
        else:
            raise AssertionError(f"AIRSPEED_MAX did not become {limit}")
        for instance in fleet:  # home is set once the simulated GPS has a fix
            assert instance.control is not None
            home = None
            deadline = time.monotonic() + 60.0
            while home is None and time.monotonic() < deadline:
                home = read_home(instance.control, instance.sysid, 1, timeout_s=1.0, retries=0)
            assert home is not None, f"instance {instance.index} never reported a home"
        fleet_file = write_fleet_file(tmp_path / "fleet.yaml", ids, fleet, SCENARIO)
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "clotho_mission",
                "upload",
                "--fleet",
                str(fleet_file),
                "--json",
            ],
            capture_output=True,
            text=True,
            timeout=300,
            stdin=subprocess.DEVNULL,
        )
    assert "Traceback" not in done.stderr, done.stderr
    rows = {row["id"]: row for row in json.loads(done.stdout)["vehicles"]}
    assert done.returncode == 1, rows
    refused, fine, moved = (rows[i] for i in ids)
    assert not refused["verified"] and not refused["incomplete_on_board"], refused
    assert f"AIRSPEED_MAX = {limit:g} but the plan's DO_CHANGE_SPEED" in refused["error"], refused
    assert "above the vehicle's range" in refused["error"]
    assert fine["verified"], fine
    assert not moved["verified"] and "HOME_POSITION is" in moved["error"], moved
    assert "100." in moved["error"] and "m away" in moved["error"]
    print(f"\nSITL vehicle truth: {ids[0]}: {refused['error']}\n{ids[2]}: {moved['error']}")
