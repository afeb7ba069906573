"""The whole loop (issue 9): paper case 3, planned in-process, flown in the simulated vehicle from
the start points A at t = 0, in still air and in winds of 6 and 10 m/s from four directions,
with the time-keeping controller and with the fleet's shared clock.

Goal: arrival within 1 s of the plan wherever the airspeed range allows it; every pair at least
R_safe apart (closest 3-D distance from A to the last arrival); for a wind beyond what the range
can absorb, the shared clock keeps every pair >= R_safe while the arrival moves.

"Allowed" is decided from the wind triangle alone, not from the controller: along every planned
path sample the true airspeed that gives the planned ground velocity, |v t - w|, must lie in
[max(v_min, |w| + 1 m/s), v_max] (below the wind speed an aircraft cannot hold every track).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.mission.airspeed import eas_to_tas
from clotho_mission.pipeline import plan_scenario
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.fleet_flight import FlightSpec, KeepTime, fly
from clotho_mission.sim.wind import Wind

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
#: ArduPlane SITL's plane.parm tuning; the airspeed range is the plan's (5-25 m/s)
SITL_LIKE = dict(l1_period_s=15.0, roll_limit_deg=65.0, wp_radius_m=50.0, loiter_radius_m=80.0)
FLOOR_MARGIN_MS = 1.0


@pytest.fixture(scope="module")
def case3():
    plan = plan_scenario(load_scenario(MISSIONS / "paper_case3.yaml"))
    specs = [
        FlightSpec.of(v) for v in plan.vehicles
    ]
    lo, hi = specs[0].tas_min_ms, specs[0].tas_max_ms
    airframe = Airframe(airspeed_min_ms=lo, airspeed_max_ms=hi, **SITL_LIKE)
    home_amsl = plan.origin.alt_m
    # the missions' DO_CHANGE_SPEED values are EAS (ArduPlane's convention), ISA at the site
    return plan, specs, airframe, lambda eas, up: eas_to_tas(eas, home_amsl + up)


def range_allows(specs, speed, from_deg) -> bool:
    """Every planned (position, ground speed) has an airspeed in range (wind triangle)."""
    a = math.radians(from_deg)
    we, wn = -speed * math.sin(a), -speed * math.cos(a)
    for s in specs:
        t = s.trajectory.times(0.5)
        p = s.path.sample(s.trajectory.s_at(t))
        v = s.trajectory.v_at(t)
        tas = np.hypot(v * np.cos(p.heading_rad) - we, v * np.sin(p.heading_rad) - wn)
        floor = max(s.tas_min_ms, speed + FLOOR_MARGIN_MS) if speed > 0 else s.tas_min_ms
        if np.min(tas) < floor or np.max(tas) > s.tas_max_ms:
            return False
    return True


#: the winds whose triangle the range allows (checked in the test); the rest are BEYOND
WITHIN = [(0.0, 0.0)] + [(6.0, d) for d in (0.0, 90.0, 180.0, 270.0)] + [(10.0, 180.0)]
WITHIN_CASES = [
    pytest.param(w, id=f"{w[0]:g}ms_from{w[1]:g}")
    for w in WITHIN
]  # fmt: skip


def wind_id(w):
    return f"{w[0]:g}ms_from{w[1]:g}"


@pytest.mark.parametrize("wind", WITHIN_CASES, ids=wind_id)
def test_time_keeping_arrives_within_1s_where_the_airspeed_range_allows(case3, wind):
    plan, specs, airframe, to_tas = case3
    assert range_allows(specs, *wind)
    flown = fly(specs, plan.frame, airframe, Wind.constant(*wind), KeepTime(), eas_to_tas=to_tas)
    assert np.all(np.isfinite(flown.arrival_s))
    assert np.max(np.abs(flown.arrival_error_s)) <= 1.0
    assert flown.closest_pair[2] >= plan.deconfliction.safety_distance_m
    assert np.all(flown.crosstrack_rms_m < 5.0)


def test_the_shared_clock_stays_at_rate_one_when_nobody_needs_it(case3):
    plan, specs, airframe, to_tas = case3
    flown = fly(
        specs,
        plan.frame,
        airframe,
        Wind.constant(6.0, 180.0),
        KeepTime(shared_clock=True),
        eas_to_tas=to_tas,
    )
    assert np.max(np.abs(flown.arrival_error_s)) <= 1.0
    assert np.min(flown.rate) > 0.99


BEYOND = [
    pytest.param((10.0, 0.0), id="10ms_from0"),
    pytest.param((10.0, 90.0), id="10ms_from90"),
    pytest.param((10.0, 270.0), id="10ms_from270"),
]


@pytest.mark.parametrize("wind", BEYOND)
def test_the_shared_clock_keeps_separation_when_the_wind_is_beyond_the_range(case3, wind):
    plan, specs, airframe, to_tas = case3
    assert not range_allows(specs, *wind)
    flown = fly(
        specs,
        plan.frame,
        airframe,
        Wind.constant(*wind),
        KeepTime(shared_clock=True),
        eas_to_tas=to_tas,
    )
    assert np.all(np.isfinite(flown.arrival_s))
    assert flown.closest_pair[2] >= plan.deconfliction.safety_distance_m
    clock = KeepTime().clock
    assert np.all((flown.rate >= clock.rate_min - 1e-9) & (flown.rate <= clock.rate_max + 1e-9))


def test_a_headwind_the_range_cannot_absorb_slows_the_whole_fleet_together(case3):
    plan, specs, airframe, to_tas = case3
    flown = fly(
        specs,
        plan.frame,
        airframe,
        Wind.constant(10.0, 45.0),
        KeepTime(shared_clock=True),
        eas_to_tas=to_tas,
    )
    assert np.min(flown.rate) < 0.9  # the clock slowed
    late = flown.arrival_error_s
    assert np.all(late > 5.0)  # the arrival moved ...
    assert np.ptp(late) <= 1.0  # ... for all together
    assert flown.lag_s == pytest.approx(float(np.mean(late)), abs=1.0)  # and the clock says so
    assert flown.closest_pair[2] >= plan.deconfliction.safety_distance_m


def test_without_time_keeping_a_wind_ruins_the_schedule(case3):
    """The problem issue 9 measured in SITL (6 m/s: A->B 20-24 % off), reproduced in the sim."""
    plan, specs, airframe, to_tas = case3
    flown = fly(specs, plan.frame, airframe, Wind.constant(6.0, 45.0), None, eas_to_tas=to_tas)
    # 6 m/s of headwind on a ~17.6 m/s plan: ~L/(v-w) - L/v, over 60 s late
    assert np.all(flown.arrival_error_s > 40.0)
    assert np.all(flown.commands_sent == 0)
