"""The ``plan`` plots' child process: what it cannot draw is reported and drawn here, never lost,
and what it draws is what this process draws."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import pytest

from clotho_mission.cli import plan_plots
from clotho_mission.cli.plan_plots import NAMES, PlanPlots
from clotho_mission.pipeline import run_pipeline
from clotho_mission.synthetic.zone_field import ZoneField, zone_field_scenario

FIELD = ZoneField(aircraft=3, zones=2, grid_points=8, directions=4)

needs_fork = pytest.mark.skipif(
    not hasattr(os, "fork") or threading.active_count() > 1, reason="no thread-free fork here"
)


@pytest.fixture(scope="module")
def planned():
    scenario = zone_field_scenario(5, FIELD)
    return scenario, run_pipeline(scenario, workers=1)


def _draw(out, planned, parallel=True):
    scenario, result = planned
    plots = PlanPlots(out, parallel=parallel)
    plots.on_paths(scenario, result.paths)
    plots.on_timing(scenario, result.timing)
    return plots


def _serial_bytes(tmp_path, planned):
    return {p.name: p.read_bytes() for p in _draw(tmp_path / "here", planned, False).finish()}


@needs_fork
def test_the_child_draws_every_plot_as_this_process_does(tmp_path, planned):
    plots = _draw(tmp_path / "child", planned)
    assert plots.handed_over == set(NAMES)
    drawn = {p.name: p.read_bytes() for p in plots.finish()}
    assert drawn == _serial_bytes(tmp_path, planned)
    assert list(drawn) == [f"{n}.png" for n in NAMES]


@needs_fork
def test_a_plot_that_fails_in_the_child_is_reported_and_raised_here(
    tmp_path, planned, monkeypatch, capsys
):
    real = plan_plots._render

    def failing(name, args):
        if name == "speeds":
            raise ValueError("speeds cannot be drawn")
        return real(name, args)

    monkeypatch.setattr(plan_plots, "_render", failing)
    plots = _draw(tmp_path / "child", planned)
    assert plots.handed_over == set(NAMES)
    with pytest.raises(ValueError, match="speeds cannot be drawn"):
        plots.finish()
    assert (
        "could not draw speeds.png (ValueError: speeds cannot be drawn)" in capsys.readouterr().err
    )


@needs_fork
def test_a_child_that_dies_is_reported_and_its_plots_drawn_here(
    tmp_path, planned, monkeypatch, capsys
):
    real = plan_plots._render
    parent = os.getpid()

    def dying(name, args):
        if name == "distances" and os.getpid() != parent:
            os._exit(7)
        return real(name, args)

    monkeypatch.setattr(plan_plots, "_render", dying)
    plots = _draw(tmp_path / "child", planned)
    drawn = {p.name: p.read_bytes() for p in plots.finish()}
    assert "the helper process ended with status" in capsys.readouterr().err
    assert drawn == _serial_bytes(tmp_path, planned)


@needs_fork
def test_a_child_stopped_by_an_error_elsewhere_leaves_no_process(tmp_path, planned):
    plots = _draw(tmp_path / "child", planned)
    pid = plots._child.pid
    plots.close()  # the pipeline raised: nothing is written
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, 0)  # already reaped
    assert not (tmp_path / "child").exists()


def test_the_child_draws_with_nothing_of_the_planner():
    """The child is forked before the planner is imported, and what it draws with needs only
    numpy and matplotlib: scipy, shapely, OR-Tools or the planner's modules there would be
    imported again on the command's critical path."""
    code = (
        "import sys, clotho_mission.cli.plan_plots as p\n"
        "p._import_drawing()\n"
        "heavy = ('scipy', 'shapely', 'ortools', 'pyproj', 'pymavlink', 'pydantic')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy"
        " or (m.startswith('clotho_mission.') and m.split('.')[1] not in ('cli', 'report',"
        " 'formats'))))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout
