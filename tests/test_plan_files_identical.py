"""``plan``'s helpers (the scenario read in a child, the verification, half the missions and the
"planned" whole-flight check done by forked helpers, fleet_plan.json written by one) must not
change a byte: the files of a run are those of the serial run (``--workers 1``: nothing forked),
bar the wall-time figures."""

from __future__ import annotations

import json
import subprocess
import sys
import threading

import pytest
import yaml

from clotho_mission.forked import Forked
from clotho_mission.synthetic.zone_field import ZoneField, zone_field_document

#: a small zone field (as test_plan_head_start), so that each run takes seconds
FIELD = ZoneField(aircraft=4, zones=3, grid_points=8, directions=4)
WALL_TIMES = {"planning_time_s", "solve_time_s"}


def _timeless(value):
    if isinstance(value, dict):
        return {k: _timeless(v) for k, v in value.items() if k not in WALL_TIMES}
    if isinstance(value, list):
        return [_timeless(v) for v in value]
    return value


def _plan(scenario, out, *extra):
    command = [sys.executable, "-m", "clotho_mission", "plan", str(scenario), "-o", str(out)]
    done = subprocess.run(
        [*command, "--json", "--no-plots", *extra], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


def test_the_files_are_those_of_the_serial_run(tmp_path):
    scenario = tmp_path / "field.yaml"
    scenario.write_text(yaml.safe_dump(zone_field_document(11, FIELD), sort_keys=False))
    helped = _plan(scenario, tmp_path / "helped")
    serial = _plan(scenario, tmp_path / "serial", "--workers", "1")
    assert list(helped) == list(serial)
    assert {n.rsplit(".", 1)[-1] for n in helped} >= {"json", "plan", "waypoints", "geojson"}
    for name in helped:
        if name == "fleet_plan.json":
            a, b = json.loads(helped[name]), json.loads(serial[name])
            assert _timeless(a) == _timeless(b)
        elif name == "report.md":  # its tables have wall times; the whole-flight one has none
            a, b = (_whole_flight_section(x[name].decode()) for x in (helped, serial))
            assert a and a == b
        else:
            assert helped[name] == serial[name], name


def _whole_flight_section(report):
    start = report.find("## Whole flight")
    return report[start : report.find("## Time deconfliction")] if start >= 0 else ""


def _fails():
    raise ValueError("from the work itself")


def test_a_forked_computation_gives_the_result_computed_here():
    data = list(range(100_000))
    work = Forked(True, lambda: [x * x for x in data])
    if threading.active_count() == 1:
        assert work.forked
    assert work.result() == [x * x for x in data]


def test_a_failure_in_the_child_is_raised_here_as_itself():
    work = Forked(True, _fails)
    with pytest.raises(ValueError, match="from the work itself"):
        work.result()


def test_not_parallel_computes_here():
    work = Forked(False, lambda: 42)
    assert not work.forked
    assert work.result() == 42


def test_a_forked_computation_never_collected_leaves_no_child():
    import os

    work = Forked(True, lambda: b"x" * 1_000_000)  # more than a pipe holds: the child blocks
    if not work.forked:
        pytest.skip("no fork here (another thread runs)")
    pid = work._pid
    del work  # an error elsewhere dropped it
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, 0)  # already reaped
