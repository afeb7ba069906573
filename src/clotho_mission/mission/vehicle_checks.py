"""Would this vehicle fly this mission as planned? Rules over its parameters and home (pure).

Input: the mission items, the plan's home, the parameters read from the vehicle (by name, as the
autopilot reported them) and its HOME_POSITION. Output: :class:`Finding` values; those with
``refuse`` set stop the upload, each naming the vehicle, the parameter, its value and the plan's.
The rules, with where the autopilot does it (ArduPilot master of 2025-09, Plane 4.7-dev; PX4 main):

ArduPlane
* DO_CHANGE_SPEED airspeed (param1 0) outside AIRSPEED_MIN..AIRSPEED_MAX is ignored, silently:
  ``Plane::do_change_speed`` (ArduPlane/commands_logic.cpp) sets the new target only when
  ``airspeed_min <= speed <= airspeed_max`` (param2 -2 restores the default). Refused.
* NAV_WAYPOINT: AP_Mission stores ``acp = uint16(param2)`` (capped 255) and ``passby =
  uint16(param3)`` (``mavlink_int_to_mission_cmd``); ``Plane::verify_nav_wp`` accepts at ``acp``
  when it is > 0, else (no pass-by) at ``turn_distance(WP_RADIUS, next_turn_angle)`` =
  min(WP_RADIUS * EAS2TAS^2, L1) * min(|angle|, 90) / 90 (AP_L1_Control::turn_distance, with
  L1 = NAVL1_DAMPING * NAVL1_PERIOD * V / pi; the angle from ``setup_turn_angle``, 90 when the
  next item has no position). So WP_RADIUS overrides exactly a waypoint whose param2 < 1 and
  param3 < 1; switching r before a vertex that turns by delta cuts the corner by about r * delta
  (mission/build.py), refused when that exceeds mission.max_deviation.
* Loiters: ``Plane::update_loiter(radius)`` (ArduPlane/navigation.cpp) flies |WP_LOITER_RAD|
  (80 m when that is <= 1) when ``radius <= 1``. The radius is uint16(|param3|) for
  NAV_LOITER_UNLIM (verify_loiter_unlim) and NAV_LOITER_TURNS, uint16(|param2|) for
  NAV_LOITER_TO_ALT, and always 0 for NAV_LOITER_TIME (``verify_loiter_time``: "mission radius is
  always aparm.loiter_radius"). Those overrides are refused unless WP_LOITER_RAD is the planned
  radius. (The L1 controller also scales every loiter radius by EAS2TAS^2: ``loiter_radius``.)
* RTL (a mission ending in NAV_RETURN_TO_LAUNCH) flies at ``Plane::get_RTL_altitude_cm``
  (ArduPlane/altitude.cpp): RTL_ALTITUDE (m above home, Plane 4.5+; ALT_HOLD_RTL in cm before), or
  if negative the altitude RTL begins at (the route's last). The whole-flight check cleared the way
  home at the plan's RTL altitude: beyond its altitude band, or not reported, refused.
* Reported, not refused: whether an airspeed sensor is used (ARSPD_TYPE 0 = none, ARSPD_USE 0 =
  not used; without one TECS flies a synthetic airspeed estimate), NAVL1_PERIOD, NAVL1_DAMPING,
  ROLL_LIMIT_DEG (what ``start`` feeds its release model), and the RTL altitude of a mission
  ending in RTL beside its route altitude.
  Older names are read too: ARSPD_FBW_MIN/MAX (Plane <= 4.4), LIM_ROLL_CD (cdeg).

PX4 (fixed wing)
* DO_CHANGE_SPEED airspeed is constrained to FW_AIRSPD_MIN..FW_AIRSPD_MAX: the fixed-wing
  position controller hands both to TECS (``set_equivalent_airspeed_min/max``), which clamps its
  airspeed setpoint to them, so a planned speed outside the range is not flown. Refused.
* NAV_WAYPOINT param2 is not used by a fixed wing: ``MissionBlock::is_mission_item_reached_or_
  completed`` (navigator/mission_block.cpp) takes the item's radius only for rotary wings, and
  ``Navigator::get_acceptance_radius`` = max(NAV_ACC_RAD, the controller's switch distance). So
  NAV_ACC_RAD cuts every turn by about NAV_ACC_RAD * delta: refused above mission.max_deviation
  (the controller's own distance can only make it larger).
* Loiter radius NAV_LOITER_RAD replaces |param3| <= 0.001 (``mission_item_to_position_setpoint``).
* RTL flies at max(RTL_RETURN_ALT, the route's last altitude) (navigator/rtl_direct.cpp: it climbs
  to the return altitude, never descends to it); refused like ArduPlane's. FW_R_LIM, NPFG_PERIOD /
  NPFG_DAMPING (FW_L1_* before 1.14) reported.

Home: mission altitudes are relative to home, so a vehicle whose HOME_POSITION is more than
:data:`HOME_VERTICAL_TOLERANCE_M` above or below the plan's home flies every leg, hold and loiter
that much off its altitude layer; one more than :data:`HOME_HORIZONTAL_TOLERANCE_M` away is not
on the launch point the plan assumes (its takeoff and RTL run elsewhere). Both refused.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_TIME,
    CMD_NAV_LOITER_TO_ALT,
    CMD_NAV_LOITER_TURNS,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_WAYPOINT,
    SPEED_TYPE_AIRSPEED,
    Home,
    MissionItem,
)

#: GPS home error is 2-5 m; 15 m means the aircraft is not on the planned launch point, and stays
#: below R_safe (20 m by default), so a tolerated offset cannot by itself eat the separation
HOME_HORIZONTAL_TOLERANCE_M = 15.0
#: every relative altitude moves with home; 5 m is a sixth of the 30 m altitude layers (R_safe +
#: 10 m) and about GPS/barometer altitude noise
HOME_VERTICAL_TOLERANCE_M = 5.0
#: ArduPlane's LOITER_RADIUS_DEFAULT (ArduPlane/config.h), flown when |WP_LOITER_RAD| <= 1
ARDUPLANE_LOITER_RADIUS_DEFAULT_M = 80.0
#: PX4's NAV_EPSILON_POSITION: a loiter radius at or below it means "use NAV_LOITER_RAD"
PX4_EPSILON_M = 0.001
_EARTH_RADIUS_M = 6_371_000.0
_NAV_WITH_POSITION = frozenset(
    {CMD_NAV_WAYPOINT, CMD_NAV_LOITER_UNLIM, CMD_NAV_LOITER_TURNS, CMD_NAV_LOITER_TIME}
    | {CMD_NAV_LOITER_TO_ALT}
)


@dataclass(frozen=True)
class ParamSpec:
    """One vehicle setting under its current and older names: (name, factor to SI units)."""

    key: str
    names: tuple[tuple[str, float], ...]
    unit: str = ""


_ARDUPILOT = (
    ParamSpec("airspeed_min", (("AIRSPEED_MIN", 1.0), ("ARSPD_FBW_MIN", 1.0)), "m/s"),
    ParamSpec("airspeed_max", (("AIRSPEED_MAX", 1.0), ("ARSPD_FBW_MAX", 1.0)), "m/s"),
    ParamSpec("airspeed_cruise", (("AIRSPEED_CRUISE", 1.0), ("TRIM_ARSPD_CM", 0.01)), "m/s"),
    ParamSpec("airspeed_type", (("ARSPD_TYPE", 1.0),)),
    ParamSpec("airspeed_use", (("ARSPD_USE", 1.0),)),
    ParamSpec("wp_radius", (("WP_RADIUS", 1.0),), "m"),
    ParamSpec("loiter_radius", (("WP_LOITER_RAD", 1.0),), "m"),
    ParamSpec("l1_period", (("NAVL1_PERIOD", 1.0),), "s"),
    ParamSpec("l1_damping", (("NAVL1_DAMPING", 1.0),)),
    ParamSpec("roll_limit", (("ROLL_LIMIT_DEG", 1.0), ("LIM_ROLL_CD", 0.01)), "deg"),
    ParamSpec("rtl_altitude", (("RTL_ALTITUDE", 1.0), ("ALT_HOLD_RTL", 0.01)), "m"),
)
_PX4 = (
    ParamSpec("airspeed_min", (("FW_AIRSPD_MIN", 1.0),), "m/s"),
    ParamSpec("airspeed_max", (("FW_AIRSPD_MAX", 1.0),), "m/s"),
    ParamSpec("wp_radius", (("NAV_ACC_RAD", 1.0),), "m"),
    ParamSpec("loiter_radius", (("NAV_LOITER_RAD", 1.0),), "m"),
    ParamSpec("l1_period", (("NPFG_PERIOD", 1.0), ("FW_L1_PERIOD", 1.0)), "s"),
    ParamSpec("l1_damping", (("NPFG_DAMPING", 1.0), ("FW_L1_DAMPING", 1.0))),
    ParamSpec("roll_limit", (("FW_R_LIM", 1.0),), "deg"),
    ParamSpec("rtl_altitude", (("RTL_RETURN_ALT", 1.0),), "m"),
)
PARAMETERS: dict[str, tuple[ParamSpec, ...]] = {"ardupilot": _ARDUPILOT, "px4": _PX4}
#: the settings a release model needs (``start``)
TUNING_KEYS = ("l1_period", "l1_damping", "roll_limit")
#: settings whose absence does not delay a read (ArduPilot hides ARSPD_USE when ARSPD_TYPE is 0)
OPTIONAL_KEYS = frozenset({"airspeed_use", "airspeed_cruise", "rtl_altitude"})


def specs_for(autopilot: str) -> tuple[ParamSpec, ...]:
    """The settings read from a vehicle whose mission is for ``autopilot`` (generic: ArduPilot)."""
    return PARAMETERS.get(autopilot, _ARDUPILOT)


def parameter_names(autopilot: str, keys: Sequence[str] | None = None) -> list[str]:
    """Every name (current and older) to ask the vehicle for."""
    return [n for s in specs_for(autopilot) if keys is None or s.key in keys for n, _ in s.names]


@dataclass(frozen=True)
class Setting:
    """One setting as read: the name it was found under, its raw value and the value in SI."""

    key: str
    name: str
    raw: float
    value: float
    unit: str = ""

    def __str__(self) -> str:
        return f"{self.name} = {self.raw:g}" + (
            f" ({self.value:g} {self.unit})" if self.raw != self.value else ""
        )


def resolve(
    autopilot: str, raw: Mapping[str, float], keys: Sequence[str] | None = None
) -> dict[str, Setting]:
    """The settings found in ``raw`` (name -> value), each under its first name present."""
    found: dict[str, Setting] = {}
    for spec in specs_for(autopilot):
        if keys is not None and spec.key not in keys:
            continue
        for name, factor in spec.names:
            if name in raw:
                found[spec.key] = Setting(spec.key, name, raw[name], raw[name] * factor, spec.unit)
                break
    return found


def enough(
    autopilot: str, keys: Sequence[str] | None = None, also: Sequence[str] = ()
) -> Callable[[Mapping[str, float]], bool]:
    """A stop test for a parameter read: every required setting (and of ``also``, optional ones
    this mission needs) found under one of its names."""
    required = [
        s
        for s in specs_for(autopilot)
        if (keys is None or s.key in keys) and (s.key not in OPTIONAL_KEYS or s.key in also)
    ]

    def test(values: Mapping[str, float]) -> bool:
        return all(any(n in values for n, _ in s.names) for s in required)

    return test


@dataclass(frozen=True)
class Finding:
    """One thing found: ``refuse`` stops the upload; otherwise it is reported."""

    vehicle: str
    parameter: str
    message: str
    refuse: bool = True

    def __str__(self) -> str:
        return self.message


def _distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    p1, p2 = math.radians(lat1), math.radians(lat2)
    a = (
        math.sin((p2 - p1) / 2) ** 2
        + math.cos(p1) * math.cos(p2) * math.sin(math.radians(lon2 - lon1) / 2) ** 2
    )
    return 2 * _EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))


def _bearing(a: MissionItem, b: MissionItem) -> float | None:
    """Bearing a -> b (rad, flat earth), None when they coincide."""
    dn = (b.lat_deg - a.lat_deg) * math.pi / 180 * _EARTH_RADIUS_M
    de = (
        (b.lon_deg - a.lon_deg)
        * math.pi
        / 180
        * _EARTH_RADIUS_M
        * math.cos(math.radians(a.lat_deg))
    )
    return None if math.hypot(dn, de) < 0.01 else math.atan2(de, dn)


def _turn_angle_rad(prev: MissionItem | None, wp: MissionItem, nxt: MissionItem | None) -> float:
    """ArduPlane's next_turn_angle at ``wp`` (90 deg when the next item has no position)."""
    if prev is None or nxt is None or (nxt.x == 0 and nxt.y == 0):
        return math.pi / 2
    a, b = _bearing(prev, wp), _bearing(wp, nxt)
    if a is None or b is None:
        return math.pi / 2
    return abs(math.remainder(b - a, 2 * math.pi))


def check_home(vehicle: str, plan_home: Home | None, home: Home | None) -> list[Finding]:
    """The vehicle's home against the plan's (see the module docstring)."""
    if plan_home is None:
        return [
            Finding(
                vehicle,
                "HOME_POSITION",
                f"{vehicle}: no planned home to compare its home with",
                False,
            )
        ]
    if home is None:
        return [
            Finding(
                vehicle,
                "HOME_POSITION",
                f"{vehicle}: reports no HOME_POSITION (home not set yet: no GPS fix?), so its relative altitudes cannot be checked against the plan's home {plan_home.lat_deg:.7f}, {plan_home.lon_deg:.7f}, {plan_home.alt_m:.1f} m AMSL",
            )
        ]
    horizontal = _distance_m(plan_home.lat_deg, plan_home.lon_deg, home.lat_deg, home.lon_deg)
    vertical = home.alt_m - plan_home.alt_m
    text = (
        f"HOME_POSITION is {home.lat_deg:.7f}, {home.lon_deg:.7f}, {home.alt_m:.1f} m AMSL, the plan's "
        f"home {plan_home.lat_deg:.7f}, {plan_home.lon_deg:.7f}, {plan_home.alt_m:.1f} m AMSL"
    )
    if horizontal > HOME_HORIZONTAL_TOLERANCE_M or abs(vertical) > HOME_VERTICAL_TOLERANCE_M:
        return [
            Finding(
                vehicle,
                "HOME_POSITION",
                f"{vehicle}: {text}: {horizontal:.1f} m away and {vertical:+.1f} m "
                f"(tolerance {HOME_HORIZONTAL_TOLERANCE_M:g} m, {HOME_VERTICAL_TOLERANCE_M:g} m: mission "
                "altitudes are relative to home); re-plan with its home or move the vehicle",
            )
        ]
    return []


def _missing(vehicle: str, autopilot: str, key: str, why: str) -> Finding:
    names = " / ".join(n for s in specs_for(autopilot) if s.key == key for n, _ in s.names)
    return Finding(
        vehicle,
        names,
        f"{vehicle}: did not report {names} (PARAM_REQUEST_READ unanswered), needed for {why}",
    )


def check_speeds(
    vehicle: str, autopilot: str, items: Sequence[MissionItem], s: Mapping[str, Setting]
) -> list[Finding]:
    """DO_CHANGE_SPEED airspeeds against the vehicle's airspeed range."""
    speeds = [
        it
        for it in items
        if it.command == CMD_DO_CHANGE_SPEED and it.param1 == SPEED_TYPE_AIRSPEED and it.param2 > 0
    ]
    if not speeds:
        return []
    found = []
    for key in ("airspeed_min", "airspeed_max"):
        if key not in s:
            found.append(_missing(vehicle, autopilot, key, "its DO_CHANGE_SPEED items"))
    if found:
        return found
    lo, hi = s["airspeed_min"], s["airspeed_max"]
    what = "ignores it (Plane::do_change_speed)" if autopilot != "px4" else "clamps it"
    for it in speeds:
        bound = lo if it.param2 < lo.value else hi if it.param2 > hi.value else None
        if bound is not None:
            side = "below" if bound is lo else "above"
            found.append(
                Finding(
                    vehicle,
                    bound.name,
                    f"{vehicle}: {bound} but the plan's DO_CHANGE_SPEED (item {it.seq}) "
                    f"commands {it.param2:g} m/s, {side} the vehicle's range: the autopilot {what}",
                )
            )
    return found


def _commanded_speeds(items: Sequence[MissionItem], cruise: float | None) -> list[float | None]:
    speed, out = cruise, []
    for it in items:
        if it.command == CMD_DO_CHANGE_SPEED and it.param1 == SPEED_TYPE_AIRSPEED and it.param2 > 0:
            speed = float(it.param2)
        out.append(speed)
    return out


def check_acceptance(
    vehicle: str,
    autopilot: str,
    items: Sequence[MissionItem],
    s: Mapping[str, Setting],
    max_deviation_m: float,
) -> list[Finding]:
    """Waypoints whose acceptance radius comes from the vehicle and cuts the curve too much."""
    nav = [
        i
        for i, it in enumerate(items)
        if it.command in _NAV_WITH_POSITION or it.command == CMD_NAV_RETURN_TO_LAUNCH
    ]
    if autopilot == "ardupilot" and nav and items[nav[0]].seq == 0:
        nav = nav[1:]  # item 0 is home, not flown
    speeds = _commanded_speeds(
        items, s["airspeed_cruise"].value if "airspeed_cruise" in s else None
    )
    found: list[Finding] = []
    for j, i in enumerate(nav):
        wp = items[i]
        if wp.command != CMD_NAV_WAYPOINT:
            continue
        if autopilot != "px4" and (int(max(0.0, wp.param2)) >= 1 or int(max(0.0, wp.param3)) >= 1):
            continue  # ArduPlane uses the plan's own radius (or flies past by param3)
        prev = items[nav[j - 1]] if j > 0 else None
        nxt = items[nav[j + 1]] if j + 1 < len(nav) else None
        if prev is None or nxt is None:
            continue  # the first or last waypoint: no planned corner to cut
        delta = _turn_angle_rad(prev, wp, nxt)
        if "wp_radius" not in s:
            return [
                _missing(
                    vehicle, autopilot, "wp_radius", f"waypoint {wp.seq} (param2 {wp.param2:g})"
                )
            ]
        radius = abs(s["wp_radius"].value)
        if autopilot != "px4":
            speed = speeds[i]
            if "l1_period" in s and "l1_damping" in s and speed:
                l1 = s["l1_damping"].value * s["l1_period"].value * speed / math.pi
                radius = min(radius, l1)
            radius *= min(math.degrees(delta), 90.0) / 90.0
        cut = radius * delta
        if cut > max_deviation_m:
            found.append(
                Finding(
                    vehicle,
                    s["wp_radius"].name,
                    f"{vehicle}: {s['wp_radius']} makes it accept waypoint "
                    f"{wp.seq} (plan's acceptance radius param2 {wp.param2:g}) {radius:.1f} m early, cutting its "
                    f"{math.degrees(delta):.0f} deg turn by about {cut:.1f} m, more than mission.max_deviation "
                    f"{max_deviation_m:g} m",
                )
            )
    return found


def _loiter_radius_used(autopilot: str, it: MissionItem) -> float | None:
    """The loiter radius the plan gives, or None when the autopilot replaces it by its own."""
    planned = abs(it.param2 if it.command == CMD_NAV_LOITER_TO_ALT else it.param3)
    if autopilot == "px4":
        return None if planned <= PX4_EPSILON_M else planned
    if it.command == CMD_NAV_LOITER_TIME or int(planned) <= 1:
        return None
    return planned


def check_loiters(
    vehicle: str, autopilot: str, items: Sequence[MissionItem], s: Mapping[str, Setting]
) -> list[Finding]:
    """Loiters whose radius the vehicle replaces with its own parameter."""
    loiters = [
        it
        for it in items
        if it.command
        in (CMD_NAV_LOITER_UNLIM, CMD_NAV_LOITER_TURNS, CMD_NAV_LOITER_TIME, CMD_NAV_LOITER_TO_ALT)
    ]
    found: list[Finding] = []
    for it in loiters:
        if _loiter_radius_used(autopilot, it) is not None:
            continue
        planned = abs(it.param2 if it.command == CMD_NAV_LOITER_TO_ALT else it.param3)
        if "loiter_radius" not in s:
            return [_missing(vehicle, autopilot, "loiter_radius", f"the loiter at item {it.seq}")]
        own = abs(s["loiter_radius"].value)
        flown = own if autopilot == "px4" or own > 1 else ARDUPLANE_LOITER_RADIUS_DEFAULT_M
        if abs(flown - planned) < 0.5:
            continue
        field = "param2" if it.command == CMD_NAV_LOITER_TO_ALT else "param3"
        found.append(
            Finding(
                vehicle,
                s["loiter_radius"].name,
                f"{vehicle}: {s['loiter_radius']} replaces the loiter "
                f"radius of item {it.seq} ({it.command_name.removeprefix('MAV_CMD_')}, plan's {field} {planned:g} m): it "
                f"would circle at {flown:g} m",
            )
        )
    return found


def check_rtl(
    vehicle: str,
    autopilot: str,
    items: Sequence[MissionItem],
    s: Mapping[str, Setting],
    planned_m: float | None,
    band_m: float,
) -> list[Finding]:
    """The altitude the vehicle would fly RTL at against the plan's (``planned_m`` above home)."""
    rtl = [it for it in items if it.command == CMD_NAV_RETURN_TO_LAUNCH]
    if planned_m is None or not rtl:
        return []
    if "rtl_altitude" not in s:
        return [_missing(vehicle, autopilot, "rtl_altitude", f"its RTL (item {rtl[0].seq})")]
    st = s["rtl_altitude"]
    route = [it.z for it in items if it.command == CMD_NAV_WAYPOINT and 0 < it.seq < rtl[0].seq]
    last = route[-1] if route else st.value
    flown = max(st.value, last) if autopilot == "px4" else last if st.value < 0 else st.value
    if abs(flown - planned_m) <= band_m:
        return []
    message = (f"{vehicle}: {st} but the plan's RTL (item {rtl[0].seq}) was cleared at "
               f"{planned_m:g} m above home: it would fly home at {flown:g} m, outside the "
               f"+-{band_m:g} m band the separation check assumed; set {st.name} to the plan's")  # fmt: skip
    return [Finding(vehicle, st.name, message)]


def report_settings(
    vehicle: str, autopilot: str, items: Sequence[MissionItem], s: Mapping[str, Setting]
) -> list[Finding]:
    """What is reported without refusing: airspeed sensor, L1 tuning and roll limit, RTL altitude."""
    notes = []
    if autopilot != "px4" and "airspeed_type" in s:
        used = s["airspeed_type"].value != 0 and (
            "airspeed_use" not in s or s["airspeed_use"].value != 0
        )
        detail = ", ".join(str(s[k]) for k in ("airspeed_type", "airspeed_use") if k in s)
        notes.append(
            f"airspeed sensor {'used' if used else 'NOT used: TECS flies a synthetic airspeed'} ({detail})"
        )
    tuning = [str(s[k]) for k in TUNING_KEYS if k in s]
    if tuning:
        notes.append(", ".join(tuning))
    if "rtl_altitude" in s and any(it.command == CMD_NAV_RETURN_TO_LAUNCH for it in items):
        route = [it.z for it in items if it.command == CMD_NAV_WAYPOINT and it.seq > 0]
        notes.append(
            f"RTL at {s['rtl_altitude']} above home"
            + (f" (route at {route[-1]:g} m)" if route else "")
        )
    return [Finding(vehicle, "", f"{vehicle}: {n}", False) for n in notes]


def check_vehicle(
    vehicle: str,
    autopilot: str,
    items: Sequence[MissionItem],
    plan_home: Home | None,
    params: Mapping[str, float],
    home: Home | None,
    *,
    max_deviation_m: float,
    planned_rtl_altitude_m: float | None = None,
    rtl_band_m: float = 5.0,
) -> list[Finding]:
    """Every rule of the module docstring: refusals first, then what is only reported.
    ``planned_rtl_altitude_m`` (above home) is the RTL altitude the plan's separation check
    assumed; None skips the RTL rule."""
    rules = autopilot if autopilot in PARAMETERS else "ardupilot"
    s = resolve(rules, params)
    found = check_home(vehicle, plan_home, home)
    found += check_speeds(vehicle, rules, items, s)
    found += check_acceptance(vehicle, rules, items, s, max_deviation_m)
    found += check_loiters(vehicle, rules, items, s)
    found += check_rtl(vehicle, rules, items, s, planned_rtl_altitude_m, rtl_band_m)
    found += report_settings(vehicle, rules, items, s)
    return sorted(found, key=lambda f: not f.refuse)
