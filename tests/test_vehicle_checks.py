"""The vehicle-truth rules (pure): what ArduPlane / PX4 would fly differently from the plan.

Each case is built from the autopilot's own rule (cited in mission/vehicle_checks.py), with
numbers worked out by hand here, not by calling the module's helpers.
"""

from __future__ import annotations

import math
import struct

from clotho_mission.mavlink.params import decode_param_value
from clotho_mission.mission.items import Home, MissionItem, deg_to_e7
from clotho_mission.mission.vehicle_checks import check_vehicle

LAT, LON = 41.1155, 14.1781
HOME = Home(LAT, LON, 50.0)
M_PER_DEG_LAT = 6_371_000.0 * math.pi / 180
ARDUPLANE = {  # ArduPlane SITL's plane.parm values
    "AIRSPEED_MIN": 10.0,
    "AIRSPEED_MAX": 30.0,
    "AIRSPEED_CRUISE": 22.0,
    "WP_RADIUS": 50.0,
    "WP_LOITER_RAD": 80.0,
    "NAVL1_PERIOD": 15.0,
    "NAVL1_DAMPING": 0.75,
    "ROLL_LIMIT_DEG": 65.0,
    "ARSPD_TYPE": 100.0,
    "ARSPD_USE": 1.0,
}


def at(east_m: float, north_m: float, seq: int, command: int = 16, **kw: float) -> MissionItem:
    lat = LAT + north_m / M_PER_DEG_LAT
    lon = LON + east_m / (M_PER_DEG_LAT * math.cos(math.radians(LAT)))
    return MissionItem(seq, 3, command, x=deg_to_e7(lat), y=deg_to_e7(lon), z=100.0, **kw)


def mission(*route: MissionItem, speed: float | None = None) -> tuple[MissionItem, ...]:
    """home (item 0), an optional DO_CHANGE_SPEED, then the route, renumbered."""
    items = [HOME.as_item()]
    if speed is not None:
        items.append(MissionItem(0, 2, 178, param1=0.0, param2=speed, param3=-1.0))
    items += route
    return tuple(it.with_seq(i) for i, it in enumerate(items))


def refusals(items, params=ARDUPLANE, home=HOME, autopilot="ardupilot", max_dev=3.0):
    found = check_vehicle("uav7", autopilot, items, HOME, params, home, max_deviation_m=max_dev)
    return [f for f in found if f.refuse]


STRAIGHT = (at(0, 0, 0, param2=2.0), at(0, 500, 0, param2=2.0), at(0, 1000, 0, param2=2.0))


def test_a_speed_above_airspeed_max_is_refused_naming_vehicle_parameter_value_and_plan():
    [r] = refusals(mission(*STRAIGHT, speed=25.0), {**ARDUPLANE, "AIRSPEED_MAX": 22.0})
    assert r.vehicle == "uav7" and r.parameter == "AIRSPEED_MAX"
    assert r.message.startswith("uav7: AIRSPEED_MAX = 22 but the plan's DO_CHANGE_SPEED (item 1)")
    assert "commands 25 m/s, above the vehicle's range" in r.message


def test_speeds_inside_the_range_pass_and_below_min_is_refused():
    assert refusals(mission(*STRAIGHT, speed=30.0)) == []  # the bound itself is flown
    [r] = refusals(mission(*STRAIGHT, speed=9.5))
    assert r.parameter == "AIRSPEED_MIN" and "below" in r.message


def test_older_parameter_names_are_used_when_the_new_ones_are_absent():
    old = {k: v for k, v in ARDUPLANE.items() if not k.startswith("AIRSPEED_M")}
    [r] = refusals(mission(*STRAIGHT, speed=25.0), {**old, "ARSPD_FBW_MIN": 9, "ARSPD_FBW_MAX": 24})
    assert r.parameter == "ARSPD_FBW_MAX" and "ARSPD_FBW_MAX = 24" in r.message


def test_a_setting_the_vehicle_did_not_report_refuses_when_a_rule_needs_it():
    missing = {k: v for k, v in ARDUPLANE.items() if k != "AIRSPEED_MAX"}
    [r] = refusals(mission(*STRAIGHT, speed=20.0), missing)
    assert "did not report AIRSPEED_MAX / ARSPD_FBW_MAX" in r.message
    assert refusals(mission(*STRAIGHT), missing) == []  # no DO_CHANGE_SPEED: not needed


def test_wp_radius_replaces_an_acceptance_radius_below_one_metre_and_the_cut_is_refused():
    # a 90 degree corner: ArduPlane accepts min(WP_RADIUS, L1) * 90/90 = 50 m early
    # (L1 = 0.75 * 15 * 22 / pi = 78.8 m), cutting about 50 * pi/2 = 78.5 m
    corner = (at(0, 0, 0, param2=2.0), at(0, 500, 0, param2=0.5), at(500, 500, 0, param2=2.0))
    [r] = refusals(mission(*corner))
    assert r.parameter == "WP_RADIUS"
    assert (
        "WP_RADIUS = 50 makes it accept waypoint 2 (plan's acceptance radius param2 0.5)"
        in r.message
    )
    assert "50.0 m early" in r.message and "90 deg turn by about 78.5 m" in r.message
    # param2 >= 1 is the plan's own radius, and param3 > 0 flies past: neither is replaced
    own = (corner[0], at(0, 500, 0, param2=1.0), corner[2])
    passby = (corner[0], at(0, 500, 0, param3=5.0), corner[2])
    assert refusals(mission(*own)) == [] and refusals(mission(*passby)) == []


def test_the_l1_distance_bounds_the_turn_distance():
    # a 10 degree turn at 22 m/s with WP_RADIUS 200: L1 = 0.75 * 15 * 22 / pi = 78.8 m, so
    # 78.8 * 10/90 = 8.75 m early, cutting 8.75 * 0.1745 = 1.53 m (< 3); without the L1 bound
    # it would be 200 * 10/90 * 0.1745 = 3.9 m
    e = 500 * math.sin(math.radians(10))
    bend = (
        at(0, 0, 0, param2=2.0),
        at(0, 500, 0),
        at(e, 500 + 500 * math.cos(math.radians(10)), 0),
    )
    assert refusals(mission(*bend), {**ARDUPLANE, "WP_RADIUS": 200.0}) == []
    no_l1 = {k: v for k, v in ARDUPLANE.items() if not k.startswith("NAVL1")}
    [r] = refusals(mission(*bend), {**no_l1, "WP_RADIUS": 200.0})
    assert "cutting its 10 deg turn by about 3.9 m" in r.message


def test_wp_loiter_rad_replaces_a_loiter_radius_of_one_metre_or_less():
    hold = at(0, 2000, 0, command=17, param3=1.9)  # uint16(1.9) = 1: replaced
    [r] = refusals(mission(*STRAIGHT, hold))
    assert r.parameter == "WP_LOITER_RAD"
    assert "WP_LOITER_RAD = 80 replaces the loiter radius of item 4 (NAV_LOITER_UNLIM" in r.message
    assert "plan's param3 1.9 m): it would circle at 80 m" in r.message
    assert refusals(mission(*STRAIGHT, at(0, 2000, 0, command=17, param3=-320.0))) == []


def test_nav_loiter_time_always_flies_wp_loiter_rad():
    timed = at(0, 2000, 0, command=19, param1=60.0, param3=120.0)
    [r] = refusals(mission(*STRAIGHT, timed))
    assert "(NAV_LOITER_TIME, plan's param3 120 m): it would circle at 80 m" in r.message
    assert refusals(mission(*STRAIGHT, timed), {**ARDUPLANE, "WP_LOITER_RAD": -120.0}) == []


def test_px4_takes_nav_acc_rad_whatever_param2_says():
    # PX4 fixed wing: max(NAV_ACC_RAD, ...) at every waypoint: 10 m at a 30 degree turn cuts
    # 10 * 0.524 = 5.2 m > 3 m, even with param2 = 2
    e = 500 * math.sin(math.radians(30))
    bend = (
        at(0, 0, 0, param2=2.0),
        at(0, 500, 0, param2=2.0),
        at(e, 500 + 500 * math.cos(math.radians(30)), 0),
    )
    px4 = {
        "FW_AIRSPD_MIN": 10.0,
        "FW_AIRSPD_MAX": 28.0,
        "NAV_ACC_RAD": 10.0,
        "NAV_LOITER_RAD": 80.0,
    }
    items = tuple(it.with_seq(i) for i, it in enumerate(bend))  # PX4 missions have no home item
    [r] = refusals(items, px4, autopilot="px4")
    assert r.parameter == "NAV_ACC_RAD" and "cutting its 30 deg turn by about 5.2 m" in r.message
    assert refusals(items, {**px4, "NAV_ACC_RAD": 5.0}, autopilot="px4") == []


def test_a_home_away_from_the_plans_is_refused_naming_both():
    north_20m = Home(LAT + 20 / M_PER_DEG_LAT, LON, 50.0)
    [r] = refusals(mission(*STRAIGHT), home=north_20m)
    assert r.parameter == "HOME_POSITION"
    assert f"HOME_POSITION is {north_20m.lat_deg:.7f}, {LON:.7f}, 50.0 m AMSL" in r.message
    assert f"the plan's home {LAT:.7f}, {LON:.7f}, 50.0 m AMSL: 20.0 m away" in r.message
    assert refusals(mission(*STRAIGHT), home=Home(LAT + 10 / M_PER_DEG_LAT, LON, 53.0)) == []
    [high] = refusals(mission(*STRAIGHT), home=Home(LAT, LON, 56.0))
    assert "+6.0 m" in high.message
    [none] = refusals(mission(*STRAIGHT), home=None)
    assert "reports no HOME_POSITION" in none.message


def test_reports_say_whether_an_airspeed_sensor_is_used_and_the_tuning():
    found = check_vehicle(
        "uav7",
        "ardupilot",
        mission(*STRAIGHT),
        HOME,
        {**ARDUPLANE, "ARSPD_TYPE": 0.0},
        HOME,
        max_deviation_m=3.0,
    )
    notes = [f.message for f in found if not f.refuse]
    assert (
        "uav7: airspeed sensor NOT used: TECS flies a synthetic airspeed (ARSPD_TYPE = 0, ARSPD_USE = 1)"
        in notes
    )
    assert "uav7: NAVL1_PERIOD = 15, NAVL1_DAMPING = 0.75, ROLL_LIMIT_DEG = 65" in notes


def test_integer_parameters_decode_by_the_vehicles_convention():
    # PX4 / MAVSDK put the int32 bits in the float; ArduPilot converts the integer to float
    bits = struct.unpack("<f", struct.pack("<i", 50))[0]
    assert decode_param_value(bits, 6, bytewise=True) == 50.0
    assert decode_param_value(50.0, 4, bytewise=False) == 50.0  # INT16 cast by ArduPilot
    assert decode_param_value(0.75, 9, bytewise=True) == 0.75  # REAL32 is a float either way
    assert (
        decode_param_value(struct.unpack("<f", struct.pack("<h2x", -1))[0], 4, bytewise=True)
        == -1.0
    )


def rtl_mission(route_alt: float = 100.0) -> tuple[MissionItem, ...]:
    """STRAIGHT at ``route_alt``, then NAV_RETURN_TO_LAUNCH (frame 2, as mission/build writes it)."""
    route = [MissionItem(0, 3, 16, x=it.x, y=it.y, z=route_alt, param2=2.0) for it in STRAIGHT]
    return mission(*route, MissionItem(0, 2, 20))


def rtl_refusals(items, params, autopilot="ardupilot"):
    found = check_vehicle(
        "uav7", autopilot, items, HOME, params, HOME, max_deviation_m=3.0,
        planned_rtl_altitude_m=100.0, rtl_band_m=5.0,
    )  # fmt: skip
    return [f for f in found if f.refuse]


def test_an_rtl_altitude_other_than_the_plans_is_refused_by_name():
    # ArduPlane flies RTL at RTL_ALTITUDE above home (Plane::get_RTL_altitude_cm): 150 is 50 m
    # above the 100 m the plan's separation check cleared the way home at
    [r] = rtl_refusals(rtl_mission(), {**ARDUPLANE, "RTL_ALTITUDE": 150.0})
    assert r.vehicle == "uav7" and r.parameter == "RTL_ALTITUDE"
    assert r.message.startswith("uav7: RTL_ALTITUDE = 150 but the plan's RTL (item 4)")
    assert "cleared at 100 m above home: it would fly home at 150 m" in r.message
    # inside the +-5 m band: flown as assumed
    assert rtl_refusals(rtl_mission(), {**ARDUPLANE, "RTL_ALTITUDE": 104.0}) == []
    # older firmware: ALT_HOLD_RTL in centimetres, 10000 cm = 100 m
    assert rtl_refusals(rtl_mission(), {**ARDUPLANE, "ALT_HOLD_RTL": 10000.0}) == []
    [old] = rtl_refusals(rtl_mission(), {**ARDUPLANE, "ALT_HOLD_RTL": 6000.0})
    assert old.parameter == "ALT_HOLD_RTL" and "fly home at 60 m" in old.message


def test_a_negative_rtl_altitude_keeps_the_route_altitude():
    # -1: "Maintains current altitude" (ArduPlane/Parameters.cpp), the route's last, 160 m here
    [r] = rtl_refusals(rtl_mission(160.0), {**ARDUPLANE, "RTL_ALTITUDE": -1.0})
    assert "it would fly home at 160 m" in r.message
    assert rtl_refusals(rtl_mission(100.0), {**ARDUPLANE, "RTL_ALTITUDE": -1.0}) == []


def test_px4_returns_no_lower_than_rtl_return_alt():
    px4 = {"FW_AIRSPD_MIN": 10.0, "FW_AIRSPD_MAX": 30.0, "NAV_ACC_RAD": 1.0, "NAV_LOITER_RAD": 80.0}
    # climbs to the return altitude from a lower route; stays at a higher one
    assert rtl_refusals(rtl_mission(100.0), {**px4, "RTL_RETURN_ALT": 60.0}, "px4") == []
    [high] = rtl_refusals(rtl_mission(100.0), {**px4, "RTL_RETURN_ALT": 130.0}, "px4")
    assert high.parameter == "RTL_RETURN_ALT" and "fly home at 130 m" in high.message


def test_an_rtl_mission_refuses_a_vehicle_that_does_not_report_its_rtl_altitude():
    [r] = rtl_refusals(rtl_mission(), ARDUPLANE)  # ARDUPLANE above has no RTL_ALTITUDE
    assert (
        "did not report RTL_ALTITUDE / ALT_HOLD_RTL" in r.message
        and "its RTL (item 4)" in r.message
    )
    # a mission that ends in a loiter needs no RTL altitude; nor does a caller that gives no plan's
    assert refusals(mission(*STRAIGHT)) == []
    found = check_vehicle(
        "uav7", "ardupilot", rtl_mission(), HOME, ARDUPLANE, HOME, max_deviation_m=3.0
    )
    assert [f for f in found if f.refuse] == []
