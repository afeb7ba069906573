"""The plan command as a user runs it: files written, bad input refused cleanly."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink import mavwp

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "COLUMNS": "120"}
    return subprocess.run(
        [sys.executable, "-m", "clotho_mission", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=300,
    )


def test_plan_writes_every_file_and_the_waypoints_load_in_pymavlink(tmp_path):
    out = tmp_path / "out"
    done = _cli("plan", "missions/paper_case3.yaml", "-o", str(out), "--no-plots", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["ok"] and summary["min_separation_m"] >= 20.0
    plan = json.loads((out / "fleet_plan.json").read_text())
    for v in plan["vehicles"]:
        for suffix in (".plan", ".waypoints"):
            assert (out / f"{v['id']}{suffix}").is_file()
        loader = mavwp.MAVWPLoader()
        loader.load(str(out / f"{v['id']}.waypoints"))
        items = v["mission"]["items"]
        assert loader.count() == len(items)
        for k, item in enumerate(items):
            wp = loader.wp(k)
            assert wp.command == item["command"]
            if k > 0 and item["frame"] == 3:
                assert (
                    abs(wp.x - item["params"][4]) <= 1e-7 and abs(wp.y - item["params"][5]) <= 1e-7
                )
    geo = json.loads((out / "fleet.geojson").read_text())
    assert geo["type"] == "FeatureCollection"
    assert not list(out.glob(".*.tmp")), "temporary files left behind"


def test_bad_scenario_exits_2_with_a_message_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.yaml"
    text = (ROOT / "missions" / "paper_case2.yaml").read_text()
    bad.write_text(text.replace("start_heading: 45", 'start_heading: "north"'))
    out = tmp_path / "out"
    done = _cli("plan", str(bad), "-o", str(out))
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert f"{bad}: vehicles[0].start_heading:" in done.stderr
    assert not out.exists()


def test_missing_scenario_file_is_a_clean_error(tmp_path):
    done = _cli("plan", str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "out"))
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and "nope.yaml" in done.stderr


@pytest.mark.parametrize(
    "command", ["plan", "verify", "export", "upload", "start", "signing", "bench"]
)
def test_every_command_has_help(command):
    done = _cli(command, "--help")
    assert done.returncode == 0, done.stderr
    assert "usage: clotho-mission" in done.stdout
