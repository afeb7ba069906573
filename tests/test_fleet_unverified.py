"""A fleet plan whose verification failed never reaches a vehicle."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from clotho_mission.errors import VerificationError
from clotho_mission.fleet.config import load_fleet
from clotho_mission.fleet.missions import resolve_missions
from clotho_mission.formats.fleet_plan import write_fleet_plan
from clotho_mission.pipeline import run_pipeline
from clotho_mission.scenario.loader import load_scenario

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
VIOLATION = "uav2 and uav3 come 3.10 m apart (safety distance 20 m) at t = 97.00 s"


@pytest.fixture(scope="module")
def bad_plan():
    plan = run_pipeline(load_scenario(MISSIONS / "paper_case3.yaml")).plan
    return replace(plan, verification=(VIOLATION,))


def _fleet_file(tmp_path: Path) -> Path:
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text(
        "plan: fleet_plan.json\n"
        "vehicles:\n"
        '  uav1: {connection: "udpout:127.0.0.1:9", sysid: 1}\n'
        '  uav2: {connection: "udpout:127.0.0.1:9", sysid: 2}\n'
        '  uav3: {connection: "udpout:127.0.0.1:9", sysid: 3}\n'
    )
    return fleet


def test_resolving_missions_from_an_unverified_plan_is_refused(bad_plan, tmp_path):
    write_fleet_plan(tmp_path / "fleet_plan.json", bad_plan)
    config = load_fleet(_fleet_file(tmp_path))
    with pytest.raises(VerificationError, match="failed verification") as err:
        resolve_missions(config, bad_plan)
    assert VIOLATION in str(err.value)


def test_upload_of_an_unverified_plan_exits_1_before_opening_a_link(bad_plan, tmp_path):
    write_fleet_plan(tmp_path / "fleet_plan.json", bad_plan)
    done = subprocess.run(
        [sys.executable, "-m", "clotho_mission", "upload", "--fleet", str(_fleet_file(tmp_path))],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 1
    assert "failed verification" in done.stderr and "Traceback" not in done.stderr


def test_export_of_an_unverified_plan_is_refused_unless_asked(bad_plan, tmp_path):
    plan_file = tmp_path / "fleet_plan.json"
    write_fleet_plan(plan_file, bad_plan)
    out = tmp_path / "files"
    command = [sys.executable, "-m", "clotho_mission", "export", str(plan_file), "-o", str(out)]
    refused = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 1 and "failed verification" in refused.stderr
    assert not out.exists()
    forced = subprocess.run([*command, "--unverified"], capture_output=True, text=True, timeout=120)
    assert forced.returncode == 0, forced.stderr
    assert (out / "uav1.waypoints").is_file()
