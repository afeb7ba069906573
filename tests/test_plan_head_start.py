"""``plan``'s head start: the planning processes start before the rest of the pipeline is imported,
and the plots are drawn by a helper process while the pipeline goes on. Neither may change a result:
the same paths, schedules and missions, the same PNG bytes."""

from __future__ import annotations

import subprocess
import sys
import threading
from functools import partial

from clotho_mission.cli.plan_plots import NAMES, PlanPlots
from clotho_mission.fleet_paths import start_fleet_paths
from clotho_mission.formats.fleet_plan import fleet_plan_to_dict
from clotho_mission.pipeline import run_pipeline
from clotho_mission.synthetic.zone_field import ZoneField, zone_field_scenario

#: a small zone field (as test_planning_parallel), so that the whole pipeline runs in seconds
FIELD = ZoneField(aircraft=4, zones=3, grid_points=8, directions=4)


def _timeless(value):
    """A fleet plan's dict without the figures that are wall times."""
    if isinstance(value, dict):
        return {
            k: _timeless(v)
            for k, v in value.items()
            if k not in ("planning_time_s", "solve_time_s")
        }
    if isinstance(value, list):
        return [_timeless(v) for v in value]
    return value


def test_the_pipeline_gives_the_same_plan_from_a_pool_started_first():
    scenario = zone_field_scenario(11, FIELD)
    serial = run_pipeline(scenario, workers=1).plan
    early = run_pipeline(scenario, planning=start_fleet_paths(scenario, 2)).plan
    assert len(serial.vehicles) == len(early.vehicles) == FIELD.aircraft
    for a, b in zip(serial.vehicles, early.vehicles, strict=True):
        assert a.path == b.path  # every segment, bit for bit
        assert a.mission == b.mission
    # every figure of fleet_plan.json (the schedules' samples too), bar the wall times
    assert _timeless(fleet_plan_to_dict(serial)) == _timeless(fleet_plan_to_dict(early))


def test_plots_drawn_by_the_helper_are_the_plots_drawn_here(tmp_path):
    scenario = zone_field_scenario(11, FIELD)
    helper = PlanPlots(tmp_path / "helper")
    threads_meanwhile = []

    def on_timing(timing):
        threads_meanwhile.append(threading.active_count())
        helper.on_timing(scenario, timing)

    threads_before = threading.active_count()
    result = run_pipeline(
        scenario, workers=1, on_paths=partial(helper.on_paths, scenario), on_timing=on_timing
    )
    if threads_before == 1:  # the helper is forked only while no other thread runs
        assert helper.handed_over == set(NAMES), "not handed over while the pipeline ran"
        # the drawing child holds no thread here: the later stages' helpers can still fork
        assert threads_meanwhile == [1]
    drawn = helper.finish()
    here = PlanPlots(tmp_path / "here", parallel=False)
    here.on_paths(scenario, result.paths)
    here.on_timing(scenario, result.timing)
    assert not here.handed_over
    expected = here.finish()
    assert [p.name for p in drawn] == [p.name for p in expected] == [f"{n}.png" for n in NAMES]
    for a, b in zip(drawn, expected, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
        assert a.read_bytes().startswith(b"\x89PNG")


def test_the_planning_stage_imports_none_of_the_later_stages():
    """What the planning processes are forked with: the scenario and the planner, not OR-Tools,
    k-d trees, pyproj, MAVLink or matplotlib (those are imported while the aircraft plan)."""
    code = (
        "import sys, clotho_mission.cli.main, clotho_mission.scenario.loader, "
        "clotho_mission.fleet_paths\n"
        "late = ('ortools', 'scipy.spatial', 'pyproj', 'pymavlink', 'matplotlib', "
        "'clotho_mission.timing', 'clotho_mission.mission', 'clotho_mission.safety', "
        "'clotho_mission.pipeline')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in late or m in late))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout
