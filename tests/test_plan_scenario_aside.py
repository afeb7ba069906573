"""``plan`` reads its scenario in a forked child while it imports the planner
(:mod:`clotho_mission.cli.scenario_aside`): the scenario must be the one read here, and a wrong
file must raise exactly the error it raises when read here."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import pytest

from clotho_mission.cli.scenario_aside import ScenarioAside
from clotho_mission.errors import ScenarioError
from clotho_mission.scenario.loader import load_scenario

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


@pytest.mark.parametrize("name", ["paper_case2_latlon.yaml", "paper_case4_10uav.yaml"])
def test_the_child_reads_the_scenario_read_here(name):
    aside = ScenarioAside(MISSIONS / name)
    if threading.active_count() == 1:
        assert aside.forked
    got = aside.result()
    assert got == load_scenario(MISSIONS / name)
    assert got.source == load_scenario(MISSIONS / name).source


def test_a_wrong_file_raises_the_error_it_raises_here(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nvehicles: []\nplanner: {grid_points: -3}\n")
    with pytest.raises(ScenarioError) as here:
        load_scenario(bad)
    aside = ScenarioAside(bad)
    with pytest.raises(ScenarioError) as there:
        aside.result()
    assert str(there.value) == str(here.value)
    assert there.value.problems == here.value.problems


def test_serial_reads_here():
    aside = ScenarioAside(MISSIONS / "paper_case2_latlon.yaml", parallel=False)
    assert not aside.forked
    assert aside.result() == load_scenario(MISSIONS / "paper_case2_latlon.yaml")


def test_plan_reaches_its_planning_processes_without_pydantic_yaml_or_rich():
    """What ``plan`` imports before it forks its planning processes: the command line and the
    planner; the scenario's validation (pydantic, YAML) happens in the child, rich later."""
    code = (
        "import sys, clotho_mission.cli.main, clotho_mission.cli.scenario_aside, "
        "clotho_mission.fleet_paths\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('pydantic', 'yaml', 'rich')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout
