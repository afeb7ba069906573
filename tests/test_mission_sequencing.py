"""Missions the autopilot can sequence: one waypoint per navigation update (ArduPlane: 10 Hz,
ArduPlane/Plane.cpp ``SCHED_TASK(navigate, 10, ...)``), completed inside the acceptance radius or
past the finish line. The stated minimum spacing is d_min(v) = 3 v T + r; the numbers below are
typed from that statement, not imported from the code under test."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.as_flown import sequencing_violations
from clotho_mission.mission.autopilot_speed import ARDUPLANE, flyable_accel_bounds
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    Home,
    MissionItem,
    deg_to_e7,
)
from clotho_mission.scenario.model import Origin

ROOT = Path(__file__).resolve().parents[1]
FRAME = EnuFrame(Origin(41.1155, 14.1781, 0.0))
#: ArduPlane's navigation period (s): 10 Hz
T_NAV = 0.1


def _wp(e: float, radius: float = 1.0) -> MissionItem:
    lat, lon, _ = FRAME.point_to_geodetic(e, 0.0, 100.0)
    return MissionItem(
        0,
        FRAME_GLOBAL_RELATIVE_ALT,
        CMD_NAV_WAYPOINT,
        param2=radius,
        x=deg_to_e7(lat),
        y=deg_to_e7(lon),
        z=100.0,
    )


def _speed(eas: float) -> MissionItem:
    return MissionItem(0, FRAME_MISSION, CMD_DO_CHANGE_SPEED, param2=eas, param3=-1.0)


def _mission(legs_m: list[float], eas: float = 20.0, radius: float = 1.0) -> list[MissionItem]:
    """Home, a speed, A at 0, a 200 m leg, then ``legs_m`` each followed by a DO_CHANGE_SPEED
    (the SITL speed ramp), then a 300 m leg."""
    items = [Home(41.1155, 14.1781, 0.0).as_item(), _speed(eas), _wp(0.0), _wp(200.0)]
    e = 200.0
    for k, leg in enumerate(legs_m):
        e += leg
        items += [_wp(e, radius), _speed(eas + 0.01 * (k + 1))]
    items.append(_wp(e + 300.0))
    return [i.with_seq(k) for k, i in enumerate(items)]


def test_the_sitl_speed_ramp_as_micro_legs_is_caught_before_upload():
    # 25 waypoints 1.5-2 m apart with a 1 m acceptance radius at about 20 m/s (ArduPlane looped)
    legs = [1.5 + 0.5 * (k % 2) for k in range(25)]
    skipped = sequencing_violations(_mission(legs), FRAME)
    assert len(skipped) >= 20
    assert all(v.leg_m < 2.05 for v in skipped)
    # the autopilot falls further behind its mission with every micro-leg
    assert skipped[-1].early_s > skipped[0].early_s
    assert "skipped" in skipped[0].describe()


@pytest.mark.parametrize("eas", [12.0, 20.0, 25.0])
def test_legs_at_the_stated_spacing_are_sequenced_and_shorter_ones_are_not(eas):
    v = eas / math.sqrt((1 - 2.25577e-5 * 100.0) ** 4.2559)  # true airspeed at 100 m AMSL
    r = 2.0
    at_spacing = 3 * v * T_NAV + r  # d_min(v)
    assert sequencing_violations(_mission([at_spacing] * 10, eas, r), FRAME) == []
    # with equal radii the radius cancels: below 2 v T a waypoint can already be reached when
    # the autopilot first checks it (the previous one noticed up to one period late)
    too_short = 2 * v * T_NAV - 0.3
    assert sequencing_violations(_mission([too_short] * 10, eas, r), FRAME)


def test_a_larger_radius_after_a_small_one_needs_a_longer_leg():
    # a waypoint whose radius is larger than the previous one's is entered earlier: 5 m legs at
    # 20 m/s pass with equal 1 m radii, but not into a 4 m radius after 1 m ones (5 < 4 + 4 - 1)
    items = _mission([5.0] * 6)
    assert sequencing_violations(items, FRAME) == []
    k = next(i for i, it in enumerate(items) if it.command == CMD_NAV_WAYPOINT and i > 4)
    items[k] = replace(items[k], param2=4.0)
    assert [v.seq for v in sequencing_violations(items, FRAME)] == [items[k].seq]


def test_tecs_rate_limits_from_the_source():
    # ArduPlane 4.7 AP_TECS::_update_speed_demand with plane.parm: up 0.5 * TECS_CLMB_MAX (5 m/s)
    # * g / v; down 0.9 * TECS_SINK_MIN (2 m/s) * g / AIRSPEED_CRUISE (22) below cruise, rising
    # linearly to 0.9 * TECS_SINK_MAX (5 m/s) * g / AIRSPEED_MAX (30) at the top
    g = 9.80665
    assert ARDUPLANE.accel_max_ms2(18.0) == pytest.approx(0.5 * 5.0 * g / 18.0)
    assert ARDUPLANE.decel_max_ms2(18.0) == pytest.approx(0.9 * 2.0 * g / 22.0)
    at_25 = 0.9 * 2.0 * g / 22.0 + (25 - 22) / (30 - 22) * (0.9 * 5.0 * g / 30 - 0.9 * 2.0 * g / 22)
    lo, hi = flyable_accel_bounds(ARDUPLANE, 25.0)
    assert (lo, hi) == pytest.approx((-at_25, 0.5 * 5.0 * g / 25.0), abs=1e-9)
    # the ramp is flown 0.5 s after its waypoint speeding up and 2.7 s slowing down (fitted to the
    # closed loop that predicts SITL, mission/tecs_loop.py; tests/test_tecs_loop.py checks them)
    assert (ARDUPLANE.delay_for_s(True), ARDUPLANE.delay_for_s(False)) == (0.5, 2.7)


def test_bundled_accel_bounds_are_within_what_tecs_flies():
    for name in ("paper_case1", "paper_case2", "paper_case3", "paper_case4_10uav"):
        doc = yaml.safe_load((ROOT / "missions" / f"{name}.yaml").read_text())
        accel = doc["aircraft"]["accel"]
        speed_max = doc["aircraft"]["speed"]["max"]
        lo, hi = flyable_accel_bounds(ARDUPLANE, speed_max)
        assert lo <= accel["min"] < 0 < accel["max"] <= hi, name


def test_densify_spacing_drops_close_stations_but_keeps_required_ones():
    from clotho_mission.mission.densify import enforce_spacing

    stations = np.array([0.0, 3.0, 10.0, 12.0, 30.0, 31.0, 50.0])
    kept = enforce_spacing(stations, np.array([31.0]), 8.0)
    assert kept.tolist() == [0.0, 10.0, 31.0, 50.0]
    assert np.all(np.diff(kept) >= 8.0)
