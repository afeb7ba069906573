"""Deconfliction report rows, the distance matrix, the PNG plots and the bench suite's case runner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.report.timing_plots import (
    accelerations_png,
    distances_png,
    mutual_distances,
    speeds_png,
    write_timing_plots,
)
from clotho_mission.report.timing_report import (
    conflict_rows,
    distance_matrix,
    render_markdown,
    summary_rows,
)
from clotho_mission.scenario.model import AccelLimits, DeconflictionSettings, SpeedLimits
from clotho_mission.timing import TimingVehicle, deconflict, separation

SPEED = SpeedLimits(min_ms=5.0, max_ms=25.0, cruise_ms=18.0)
ACCEL = AccelLimits(min_ms2=-10.0, max_ms2=10.0)
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def crossing():
    paths = {
        "lead": Path((Segment.line(-1000.0, 0.0, 0.0, 2000.0),)),
        "wing": Path((Segment.line(0.0, -900.0, math.pi / 2, 1800.0),)),
    }
    fleet = deconflict(
        [TimingVehicle(k, p, 100.0, SPEED, ACCEL) for k, p in paths.items()],
        DeconflictionSettings(safety_distance_m=20.0, priority=("lead", "wing")),
    )
    flights = [(k, paths[k], fleet.vehicle(k).trajectory, 100.0) for k in paths]
    return paths, fleet, flights


def test_summary_rows_are_table5_like(crossing):
    _, fleet, _ = crossing
    rows = summary_rows(fleet)
    assert [r["id"] for r in rows] == ["lead", "wing"]
    lead, wing = rows
    # simultaneous arrival: the shorter path flies slower, both reference arrivals coincide
    assert lead["reference_arrival_s"] == pytest.approx(2000.0 / 18.0, abs=0.01)
    assert wing["reference_arrival_s"] == pytest.approx(lead["reference_arrival_s"], abs=0.01)
    assert wing["reference_speed_ms"] == pytest.approx(1800.0 / (2000.0 / 18.0), abs=1e-3)
    assert wing["conflicts"] == 1 and lead["conflicts"] == 0
    (c,) = conflict_rows(fleet)
    assert c["vehicle"] == "wing" and c["other"] == "lead" and c["choice"] in ("ahead", "behind")


def test_matrix_and_markdown_highlight_close_pairs(crossing):
    _, fleet, flights = crossing
    pairs = separation(flights, 20.0)
    m = distance_matrix(pairs, ["lead", "wing"])
    assert np.allclose(m, m.T) and m[0, 0] == 0.0
    assert m[0, 1] == pytest.approx(pairs[0].min_m)
    text = render_markdown(fleet, pairs, 20.0)
    assert "## Arrival times (cf. paper Table 5)" in text
    # distances below R_safe + 1 m are bold, like Table 7's (the inflated radius keeps ~22 m)
    assert f"**{pairs[0].min_m:.2f}**" not in text
    assert f"**{pairs[0].min_m:.2f}**" in render_markdown(fleet, pairs, pairs[0].min_m - 0.5)
    assert "given priority [lead, wing]: ok" in text


def test_plots_are_png_and_written_atomically(crossing, tmp_path):
    _, fleet, flights = crossing
    t, d = mutual_distances(flights)
    (series,) = d.values()
    assert np.nanmin(series) >= 20.0
    assert distances_png(flights, 20.0).startswith(PNG)
    assert speeds_png(fleet.trajectories).startswith(PNG)
    assert accelerations_png(fleet.trajectories).startswith(PNG)
    written = write_timing_plots(tmp_path / "out", flights, 20.0)
    assert sorted(p.name for p in written.values()) == [
        "accelerations.png",
        "distances.png",
        "speeds.png",
    ]
    assert all(p.read_bytes().startswith(PNG) for p in written.values())
    assert not list((tmp_path / "out").glob(".*.tmp"))


def test_bench_suite_is_registered():
    from clotho_mission.bench import load_suites

    assert "deconfliction" in load_suites()


def test_bench_case_runner_on_paper_case3():
    from clotho_mission.bench.deconfliction import plan_paths, run_case, scenario_case

    case = scenario_case("paper_case3.yaml")
    paths, plan_s = plan_paths(case)
    row = run_case(case, paths, plan_s)
    assert row["ok"] and row["verified"]
    assert row["min_sep_m"] >= 20.0
    assert set(row["arrivals_s"]) == {"uav1", "uav2", "uav3"}
