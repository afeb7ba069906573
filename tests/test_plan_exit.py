"""``plan`` as a program ends at once after its work (cli.main skips the interpreter's teardown):
its status, its whole output and every file must still be there."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import yaml

from clotho_mission.cli.main import main
from clotho_mission.synthetic.zone_field import ZoneField, zone_field_document

FIELD = ZoneField(aircraft=3, zones=2, grid_points=8, directions=4)


def _program(*args):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # output buffered
    return subprocess.run(
        [sys.executable, "-m", "clotho_mission", *args],
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )


def test_the_default_plan_ends_with_its_output_and_files_complete(tmp_path):
    scenario = tmp_path / "field.yaml"
    scenario.write_text(yaml.safe_dump(zone_field_document(5, FIELD), sort_keys=False))
    done = _program("plan", str(scenario), "-o", str(tmp_path / "out"), "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout)  # all of it reached the pipe
    names = {p.rsplit("/", 1)[-1] for p in summary["files"]}
    assert {"fleet_plan.json", "report.md", "paths.png", "accelerations.png"} <= names
    assert names == {p.name for p in (tmp_path / "out").iterdir()}
    for name in names:
        assert (tmp_path / "out" / name).stat().st_size > 0, name
    json.loads((tmp_path / "out" / "fleet_plan.json").read_text())


def test_a_failing_plan_ends_with_its_status_and_message(tmp_path):
    done = _program("plan", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "out"))
    assert done.returncode == 2
    assert "error:" in done.stderr


def test_a_caller_of_main_gets_the_status_back(tmp_path):
    assert main(["plan", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "out")]) == 2
