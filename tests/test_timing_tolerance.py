"""The start-time error a deconflicted plan survives, and planning for a required one."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from clotho_mission.geometry.path import Path as FlightPath
from clotho_mission.geometry.segments import Segment
from clotho_mission.pipeline import run_pipeline
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.timing.tolerance import start_time_tolerance
from clotho_mission.timing.trajectory import constant_speed

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def test_perpendicular_crossing_tolerance_matches_the_closed_form():
    # a flies east through the origin at t = 50 s, b flies north through it at t = 53 s, both
    # at 20 m/s: the closest approach for a lag d is 20 |d| / sqrt(2), so R = 20 m needs
    # |d| >= sqrt(2) s and the 3 s lag survives start errors up to 3 - sqrt(2) s.
    v, lag = 20.0, 3.0
    a = FlightPath((Segment.line(-1000.0, 0.0, 0.0, 2000.0),))
    b = FlightPath((Segment.line(0.0, -1000.0 - v * lag, math.pi / 2, 2000.0),))
    flights = [
        ("a", a, constant_speed(a.length_m, v), 100.0),
        ("b", b, constant_speed(b.length_m, v), 100.0),
    ]
    (pair,) = start_time_tolerance(flights, 20.0, step_s=0.02)
    expected = lag - math.sqrt(2.0)
    # one search step, plus the conservative sampling slack (0.5 * 40 m/s * 0.02 s = 0.4 m,
    # 0.03 s at the 14 m/s the distance changes per second of lag)
    assert pair.tolerance_s == pytest.approx(expected, abs=0.06)
    assert pair.tolerance_s <= expected
    assert pair.critical_offset_s is not None and pair.critical_offset_s < 0  # b too early


def test_pairs_whose_paths_never_meet_tolerate_anything():
    a = FlightPath((Segment.line(0.0, 0.0, 0.0, 1000.0),))
    b = FlightPath((Segment.line(0.0, 500.0, 0.0, 1000.0),))
    flights = [
        ("a", a, constant_speed(1000.0, 20.0), 100.0),
        ("b", b, constant_speed(1000.0, 20.0), 100.0),
    ]
    (pair,) = start_time_tolerance(flights, 20.0)
    assert math.isinf(pair.tolerance_s)


@pytest.fixture(scope="module")
def case3():
    return load_scenario(MISSIONS / "paper_case3.yaml")


def _with_tolerance(scenario, seconds):
    return dataclasses.replace(
        scenario,
        deconfliction=dataclasses.replace(scenario.deconfliction, start_tolerance_s=seconds),
    )


def test_a_required_start_tolerance_is_planned_for_and_verified(case3):
    run = run_pipeline(_with_tolerance(case3, 2.0))
    assert run.ok, run.plan.verification
    assert run.verification.start_tolerance_s >= 2.0 - 0.05
    assert run.verification.min_separation_m >= 20.0


def test_a_plan_for_exact_timing_fails_a_required_tolerance(case3):
    exact = run_pipeline(_with_tolerance(case3, 0.0))
    assert exact.ok and exact.verification.start_tolerance_s < 1.0
    # verify the same trajectories against a 2 s requirement: the tolerance check must fail
    from clotho_mission.timing import VerifyVehicle, verify_fleet

    report = verify_fleet(
        [
            VerifyVehicle(v.id, v.path, v.trajectory, v.altitude_m, v.aircraft)
            for v in exact.plan.vehicles
        ],
        case3.zones,
        20.0,
        start_tolerance_s=2.0,
    )
    kinds = [v.kind for v in report.violations]
    assert kinds == ["tolerance"]
    assert "uav2 and uav3" in report.violations[0].message
