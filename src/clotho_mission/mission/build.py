"""One vehicle's MAVLink mission from its planned path and timed trajectory (pure).

Skeleton, in item order (shared/reference/formats.md §4, §5, §6: ArduPilot's and PX4's mission
conventions):

* ArduPilot only: item 0 = home (NAV_WAYPOINT, frame GLOBAL, altitude AMSL). PX4 has no home
  item: its first item is seq 0.
* ``mission.takeoff`` set: NAV_TAKEOFF (param1 = pitch in degrees, altitude above home; lat/lon =
  home, which ArduPlane ignores).
* DO_CHANGE_SPEED to the first stretch's speed. It comes *before* the hold, so the aircraft
  already loiters at the speed it must pass A with (a release jumps straight to A and would skip a
  DO item placed after the loiter).
* ``start: hold``: NAV_LOITER_UNLIM centred ``hold_distance_m`` upstream of the start point A on
  the start route extended backwards, radius ``loiter_radius_m``; released (set current to
  :attr:`MissionStats.start_seq`) the aircraft flies into A on about the start heading.
  ``start: immediate`` flies to A straight away.
* The route: NAV_WAYPOINTs from A (where the trajectory's t = 0 is) to the goal B, densified by
  :mod:`clotho_mission.mission.densify`, with the DO_CHANGE_SPEED of each speed stretch (mission.speeds)
  after the waypoint the plan passes its response lead before the stretch (ArduPlane; PX4's response
  was not measured: at the stretch) (:mod:`clotho_mission.mission.speed_lead`).
* The end: ``loiter`` NAV_LOITER_UNLIM at B; ``rtl`` NAV_RETURN_TO_LAUNCH; ``land`` DO_LAND_START,
  an approach waypoint on the approach heading ``APPROACH_GLIDE_RATIO`` x altitude before the
  touchdown point, and NAV_LAND there.

Frames: positional items MAV_FRAME_GLOBAL_RELATIVE_ALT (3) — what QGC writes, what ArduPilot
reports on download, and what Mission Planner reads as "relative" (it treats 6 as absolute); DO
items and RTL MAV_FRAME_MISSION (2), which PX4 requires and ArduPilot ignores.

DO_CHANGE_SPEED: param1 = 0 (airspeed; PX4's fixed-wing controller acts only on this type and
ArduPlane's type 1 sets a minimum groundspeed instead), param2 = the planned true airspeed as
the autopilot's airspeed, EAS or CAS (:mod:`clotho_mission.mission.airspeed`; > 0: PX4 resets to its default on param2 <= 0, ArduPlane ignores values outside AIRSPEED_MIN..MAX, so
speeds outside the aircraft's range are refused here), param3 = throttle: -1 "no change" for
ArduPilot, 0 for PX4 (it resets the throttle on param3 <= 0 either way; we never write -1 to PX4).

Acceptance radius (NAV_WAYPOINT param2), the rule: ``p2 = min(tol / delta, 5 tol, half the shorter
adjacent leg, 255)``, at least 1 m, an integer (ArduPlane stores it in one byte), where ``delta``
is the heading change at the waypoint (rad) and ``tol`` the deviation tolerance. Switching a
distance r before a vertex cuts the corner by about r * delta, so this keeps the cut within the
tolerance and well inside the leg; an explicit p2 > 0 replaces ArduPlane's
``turn_distance`` = min(WP_RADIUS, L1) * angle / 90 (ArduPlane ``AP_L1_Control::turn_distance``; shared/reference/formats.md §4.7), which would accept dense
curve waypoints tens of metres early; ArduPlane still completes a waypoint it misses by crossing
its finish line, so a small radius alone cannot make it circle (too short legs can: see
mission.sequencing). PX4 fixed-wing uses NAV_ACC_RAD (or its guidance's switch distance) instead.

Item budget: when the mission has more than ``mission.max_items`` items (home included for
ArduPilot, as the autopilot counts), the deviation tolerance — which bounds both the legs'
distance from the curve and the along-track lag of the speed stretches — grows by
:data:`TOLERANCE_GROWTH` per attempt up to :data:`MAX_TOLERANCE_FACTOR` x ``max_deviation``;
:attr:`MissionStats.deviation_tolerance_m` says what was used. Beyond that a
:class:`MissionError` names the vehicle, the count needed and the options.

Safety checks: a hold loiter (with its leg into A), an end loiter or landing legs that enter a
(grown) zone are refused; the RTL line home is only reported (the autopilot flies RTL its own way).
Where holds and end loiters go is decided by :mod:`clotho_mission.safety.placement` (pass
``hold_altitude_m``, ``mission.hold_distance``, ``end_loiter``); this module writes what it is given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.errors import MissionError
from clotho_mission.geometry.path import Path
from clotho_mission.mission.airspeed import commanded_airspeed_ms
from clotho_mission.mission.as_flown import sequencing_violations
from clotho_mission.mission.autopilot_speed import ARDUPLANE_NAV_PERIOD_S
from clotho_mission.mission.densify import (
    Densified,
    acceptance_radii,
    circle_clearance_m,
    curve_samples,
    densify,
    grown_zone_union,
    points_clearance_m,
    polyline_clearance_m,
)
from clotho_mission.mission.hold_speed import hold_speed_change
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_DO_LAND_START,
    CMD_NAV_LAND,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    SPEED_TYPE_AIRSPEED,
    Home,
    MissionItem,
    deg_to_e7,
)
from clotho_mission.mission.sequencing import densify_min_leg_m
from clotho_mission.mission.speed_lead import issue_points, speed_schedule
from clotho_mission.mission.speeds import (
    MIN_STRETCH_S,
    changes_only,
    checked_speeds,
    schedule,
    snap_boundaries,
    stretch_speeds,
)
from clotho_mission.mission.values import EndLoiter, GeoFrame, Mission, MissionStats
from clotho_mission.mission.wind_speeds import WindTrack
from clotho_mission.scenario.model import Aircraft, MissionSettings

FloatArray = NDArray[np.float64]

#: the item budget grows the deviation tolerance by this factor per attempt ...
TOLERANCE_GROWTH = 1.25
#: ... up to this multiple of mission.max_deviation
MAX_TOLERANCE_FACTOR = 4.0
#: land approach: the approach waypoint is this many altitudes before touchdown (1:10 glide)
APPROACH_GLIDE_RATIO = 10.0
#: commanded speeds are written to this resolution (m/s)
SPEED_RESOLUTION_MS = 0.01
SPEED_DECIMALS = 2


def _item(command: int, frame: int, **kw: Any) -> MissionItem:
    return MissionItem(seq=0, frame=frame, command=command, **kw)


def _speed_item(speed_ms: float, autopilot: str) -> MissionItem:
    return _item(
        CMD_DO_CHANGE_SPEED,
        FRAME_MISSION,
        param1=float(SPEED_TYPE_AIRSPEED),
        param2=float(speed_ms),
        param3=-1.0 if autopilot == "ardupilot" else 0.0,
    )


def build_mission(
    vehicle_id: str,
    path: Path,
    trajectory: Any,
    altitude_m: float,
    settings: MissionSettings,
    frame: GeoFrame,
    zones: Sequence[Any],
    aircraft: Aircraft,
    *,
    zone_margin_m: float = 0.0,
    home: Home | None = None,
    hold_altitude_m: float | None = None,
    end_loiter: EndLoiter | None = None,
    site_temperature_c: float | None = None,
    wind_en_ms: tuple[float, float] = (0.0, 0.0),
    hold_wind_ms: float | None = None,
) -> Mission:
    """The mission for one vehicle (see the module docstring for its shape and rules).

    ``trajectory`` is Trajectory-like (``t_s``, ``s_m``, ``v_ms``; t = 0 at A). ``zones`` are the
    scenario's ENU zones, grown by ``zone_margin_m`` like the planner grows them. ``home``
    defaults to the frame's origin. ``hold_altitude_m`` puts the hold loiter at another altitude
    than the route (the aircraft then climbs or descends to ``altitude_m`` on its leg into A), so
    neighbouring holds can be stacked; ``end_loiter`` places the end loiter (and a run-out waypoint
    before it) elsewhere than centred on B (:mod:`clotho_mission.safety.placement` decides where).
    DO_CHANGE_SPEED carries each autopilot's airspeed (:mod:`clotho_mission.mission.airspeed`) for
    the planned true airspeed at the route's altitude AMSL (home + ``altitude_m``), in ISA or at
    ``site_temperature_c`` (at the home's elevation). In a wind ``wind_en_ms`` (east, north m/s)
    ``trajectory`` is in ground time and each stretch commands the airspeed that flies it on time
    (:mod:`clotho_mission.mission.wind_speeds`); the hold flies a wind-safe airspeed in
    ``hold_wind_ms`` (default: ``wind_en_ms``'s speed; :mod:`clotho_mission.mission.hold_speed`). Raises :class:`MissionError` (WindError in wind)
    for a speed outside the range, waypoints the autopilot cannot sequence, or too many items."""
    autopilot = settings.autopilot
    if autopilot not in ("ardupilot", "px4"):
        raise MissionError(vehicle_id, f"unknown autopilot {autopilot!r} (ardupilot or px4)")
    if not altitude_m > 0:
        raise MissionError(vehicle_id, f"altitude {altitude_m} m above home must be positive")
    if home is None:
        origin = getattr(frame, "origin", None)
        if origin is not None:
            home = Home(origin.lat_deg, origin.lon_deg, origin.alt_m)
        else:
            lat0, lon0, alt0 = frame.to_geodetic(0.0, 0.0, 0.0)
            home = Home(float(lat0), float(lon0), float(alt0))
    s_end = float(np.asarray(trajectory.s_m, dtype=float)[-1])
    if s_end < path.length_m - 1.0:
        raise MissionError(
            vehicle_id,
            f"the trajectory ends at s = {s_end:.1f} m but the path is {path.length_m:.1f} m long; "
            "the mission needs the timing of the whole path",
        )
    union = grown_zone_union(zones, zone_margin_m)
    samples = curve_samples(path)
    planned_clearance = math.inf
    if union is not None:
        planned_clearance = points_clearance_m(samples.xy, union)

    tol = settings.max_deviation_m
    limit = settings.max_deviation_m * MAX_TOLERANCE_FACTOR
    v_top = float(np.max(np.asarray(trajectory.v_ms, dtype=float)))
    min_leg = densify_min_leg_m(v_top, ARDUPLANE_NAV_PERIOD_S)
    alt_amsl = home.alt_m + altitude_m
    air = WindTrack(path, wind_en_ms) if wind_en_ms != (0.0, 0.0) else None
    while True:
        # the tolerance bounds the along-track lag of the speed stretches too
        step = settings.speed_step_ms
        interior = schedule(trajectory, step, tol, MIN_STRETCH_S, air).s_m[1:-1]
        first = densify(path, tol, zones_union=union, samples=samples, min_leg_m=min_leg)
        boundaries = snap_boundaries(interior, first.s_m, path.length_m, trajectory, step, air)
        bounds_s = np.concatenate([[0.0], boundaries, [path.length_m]])
        raw = stretch_speeds(trajectory, bounds_s, air, aircraft, vehicle_id)
        speeds = checked_speeds(vehicle_id, raw, bounds_s, aircraft, SPEED_DECIMALS)
        bounds_s, speeds = changes_only(bounds_s, speeds, SPEED_RESOLUTION_MS / 2)
        # each change issued its response's lead before its boundary (mission.speed_lead)
        issue = issue_points(trajectory, bounds_s, speeds, autopilot, first.s_m, min_leg)
        dense = densify(path, tol, zones_union=union, required_s=issue, samples=samples,
                        min_leg_m=min_leg)  # fmt: skip
        commanded = np.round(
            commanded_airspeed_ms(
                speeds, autopilot, alt_amsl, site_temperature_c, temperature_alt_amsl_m=home.alt_m
            ),
            SPEED_DECIMALS,
        )
        hold_tas = None if settings.start != "hold" else hold_speed_change(
            vehicle_id, float(speeds[0]),
            math.hypot(*wind_en_ms) if hold_wind_ms is None else hold_wind_ms,
            aircraft.speed.max_ms,
        )  # fmt: skip
        hold_alt = altitude_m if hold_altitude_m is None else hold_altitude_m
        hold_eas = None if hold_tas is None else round(float(commanded_airspeed_ms(
            np.array([hold_tas]), autopilot, home.alt_m + hold_alt, site_temperature_c,
            temperature_alt_amsl_m=home.alt_m)[0]), SPEED_DECIMALS)  # fmt: skip
        mission = _assemble(
            vehicle_id,
            dense,
            np.concatenate([[0.0], issue, [path.length_m]]),
            commanded,
            altitude_m,
            settings,
            frame,
            home,
            path,
            union,
            tol,
            hold_alt,
            end_loiter,
            hold_eas,
        )
        mission_stats = mission.stats
        count = mission_stats.item_count
        if count <= settings.max_items:
            skipped = sequencing_violations(
                mission.items, frame, autopilot=autopilot, site_temperature_c=site_temperature_c,
                wind_en_ms=wind_en_ms,
            )  # fmt: skip
            if skipped:
                raise MissionError(vehicle_id, skipped[0].describe())
            stats = replace(
                mission_stats,
                planned_min_zone_clearance_m=planned_clearance,
                min_speed_ms=float(np.min(speeds)),
                max_speed_ms=float(np.max(speeds)),
            )
            return Mission(vehicle_id, autopilot, mission.items, home, stats,
                           tuple(float(s) for s in dense.s_m),
                           speed_schedule(trajectory, bounds_s, issue))  # fmt: skip
        if tol >= limit - 1e-9:
            raise MissionError(
                vehicle_id,
                f"the mission needs {count} items even at a deviation tolerance of {tol:.1f} m "
                f"({MAX_TOLERANCE_FACTOR:g} x mission.max_deviation), more than mission.max_items = "
                f"{settings.max_items}; options: raise mission.max_items if the autopilot holds more "
                "(ArduPlane: 308 on 15 KB F4/F7 boards, 655 on 16 KB boards and SITL, 1312 on Cube / "
                "Pixhawk 6; PX4: 500 by default), raise mission.max_deviation, raise "
                f"mission.speed_step ({mission_stats.speed_change_count} speed changes now), or "
                "simplify the route",
            )
        tol = min(tol * TOLERANCE_GROWTH, limit)


def _assemble(
    vehicle_id: str,
    dense: Densified,
    bounds_s: FloatArray,
    speeds: FloatArray,
    altitude_m: float,
    settings: MissionSettings,
    frame: GeoFrame,
    home: Home,
    path: Path,
    union: Any | None,
    tol: float,
    hold_altitude_m: float,
    end_loiter: EndLoiter | None = None,
    hold_speed_ms: float | None = None,
) -> Mission:
    autopilot = settings.autopilot
    east = np.asarray(dense.east_m, dtype=float)
    north = np.asarray(dense.north_m, dtype=float)
    radii = acceptance_radii(east, north, tol)

    extra_e: list[float] = []
    extra_n: list[float] = []
    start_e, start_n, start_h = path.start_pose
    goal_e, goal_n, _ = path.end_pose
    hold_clear = math.inf
    if settings.start == "hold":
        if settings.hold_distance_m <= settings.loiter_radius_m:
            raise MissionError(
                vehicle_id,
                f"mission.hold_distance ({settings.hold_distance_m:g} m) must exceed mission.loiter_radius "
                f"({settings.loiter_radius_m:g} m), or the hold circle reaches the start point A",
            )
        hold_e = start_e - settings.hold_distance_m * math.cos(start_h)
        hold_n = start_n - settings.hold_distance_m * math.sin(start_h)
        extra_e.append(hold_e)
        extra_n.append(hold_n)
        hold_clear = circle_clearance_m(
            union, hold_e, hold_n, settings.loiter_radius_m, (start_e, start_n)
        )
        if hold_clear < 0:
            raise MissionError(
                vehicle_id,
                f"the hold loiter ({settings.hold_distance_m:g} m before the start point, radius "
                f"{settings.loiter_radius_m:g} m) or its leg into A enters a no-fly zone by "
                f"{-hold_clear:.0f} m; reduce mission.hold_distance or mission.loiter_radius, move "
                "the start, or use mission.start: immediate",
            )
    land_pts: list[tuple[float, float]] = []
    if settings.end == "land":
        land = settings.land
        if land is None:
            raise MissionError(
                vehicle_id, "mission.end is land but mission.land (touchdown point) is not set"
            )
        d = APPROACH_GLIDE_RATIO * altitude_m
        approach = (
            land.east_m - d * math.cos(land.approach_heading_rad),
            land.north_m - d * math.sin(land.approach_heading_rad),
        )
        land_pts = [approach, (land.east_m, land.north_m)]
        for p in land_pts:
            extra_e.append(p[0])
            extra_n.append(p[1])
    place = end_loiter if settings.end == "loiter" else None
    end_pts = [] if place is None else [place.centre_en_m]
    if place is not None and place.runout_en_m is not None:
        end_pts.append(place.runout_en_m)
    end_first = len(extra_e) + len(east)
    for p in end_pts:
        extra_e.append(p[0])
        extra_n.append(p[1])
    # one vectorised conversion for every position, each at the height it is flown at (the
    # touchdown point at 0): a topocentric frame's vertical tilts with distance from the origin
    all_e = np.concatenate([east, np.array(extra_e)])
    all_n = np.concatenate([north, np.array(extra_n)])
    all_u = np.full(len(all_e), float(altitude_m))
    if land_pts:
        all_u[-1] = 0.0
    if place is not None:
        all_u[end_first:] = float(place.altitude_m)
    if settings.start == "hold":
        all_u[len(east)] = float(hold_altitude_m)
    lat, lon, _ = frame.to_geodetic(all_e, all_n, all_u)
    lat = np.asarray(lat, dtype=float).ravel()
    lon = np.asarray(lon, dtype=float).ravel()
    x = [deg_to_e7(v) for v in lat]
    y = [deg_to_e7(v) for v in lon]
    n_route = len(east)

    items: list[MissionItem] = []
    if autopilot == "ardupilot":
        items.append(home.as_item())
    if settings.takeoff is not None:
        items.append(
            _item(
                CMD_NAV_TAKEOFF,
                FRAME_GLOBAL_RELATIVE_ALT,
                param1=float(settings.takeoff.pitch_deg),
                x=deg_to_e7(home.lat_deg),
                y=deg_to_e7(home.lon_deg),
                z=float(settings.takeoff.altitude_m),
            )
        )
    first = float(speeds[0] if hold_speed_ms is None else hold_speed_ms)  # the hold's speed
    items.append(_speed_item(first, autopilot))
    hold_index = None
    extra = n_route
    if settings.start == "hold":
        hold_index = len(items)
        items.append(
            _item(
                CMD_NAV_LOITER_UNLIM,
                FRAME_GLOBAL_RELATIVE_ALT,
                param3=float(settings.loiter_radius_m),
                x=x[extra],
                y=y[extra],
                z=float(hold_altitude_m),
            )
        )
        extra += 1
        if hold_speed_ms is not None:  # the release runs it (mission.hold_speed.release_target)
            items.append(_speed_item(float(speeds[0]), autopilot))
    # which route waypoint starts each later stretch
    change_at = {}
    for b, v in zip(bounds_s[1:-1], speeds[1:]):
        k = int(np.argmin(np.abs(dense.s_m - b)))
        change_at[k] = float(v)
    start_index = len(items)
    for k in range(n_route):
        items.append(
            _item(
                CMD_NAV_WAYPOINT,
                FRAME_GLOBAL_RELATIVE_ALT,
                param2=float(radii[k]),
                x=x[k],
                y=y[k],
                z=float(altitude_m),
            )
        )
        if k in change_at and k < n_route - 1:
            items.append(_speed_item(change_at[k], autopilot))
    end_index = len(items) - 1
    end_clear = math.inf
    if settings.end == "loiter":
        centre = (x[n_route - 1], y[n_route - 1], goal_e, goal_n, float(settings.loiter_radius_m))
        loiter_alt, runout = float(altitude_m), None
        if place is not None:
            centre = (x[end_first], y[end_first], *place.centre_en_m, place.signed_radius_m)
            loiter_alt = float(place.altitude_m)
            if place.runout_en_m is not None:
                runout = place.runout_en_m
                items.append(
                    _item(CMD_NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT, param2=float(radii[-1]),
                          x=x[end_first + 1], y=y[end_first + 1], z=loiter_alt)
                )
        items.append(
            _item(CMD_NAV_LOITER_UNLIM, FRAME_GLOBAL_RELATIVE_ALT, param3=centre[4],
                  x=centre[0], y=centre[1], z=loiter_alt)
        )
        end_clear = circle_clearance_m(union, centre[2], centre[3], abs(centre[4]), None)
        if runout is not None:
            end_clear = min(end_clear, polyline_clearance_m(union, [(goal_e, goal_n), runout]))
        if end_clear < 0:
            raise MissionError(
                vehicle_id,
                f"the end loiter at the goal (radius {settings.loiter_radius_m:g} m) enters a no-fly "
                f"zone by {-end_clear:.0f} m; reduce mission.loiter_radius or use mission.end: rtl "
                "or land",
            )
    elif settings.end == "rtl":
        items.append(_item(CMD_NAV_RETURN_TO_LAUNCH, FRAME_MISSION))
        end_clear = polyline_clearance_m(union, [(goal_e, goal_n), (0.0, 0.0)])
    elif settings.end == "land":
        a, t = extra, extra + 1
        items.append(_item(CMD_DO_LAND_START, FRAME_MISSION, x=x[a], y=y[a]))
        items.append(
            _item(
                CMD_NAV_WAYPOINT,
                FRAME_GLOBAL_RELATIVE_ALT,
                param2=float(max(1.0, min(5.0 * tol, 255.0))),
                x=x[a],
                y=y[a],
                z=float(altitude_m),
            )
        )
        items.append(_item(CMD_NAV_LAND, FRAME_GLOBAL_RELATIVE_ALT, x=x[t], y=y[t], z=0.0))
        end_clear = polyline_clearance_m(union, [(goal_e, goal_n), *land_pts])
        if end_clear < 0:
            raise MissionError(
                vehicle_id,
                f"the landing legs (goal -> approach point {APPROACH_GLIDE_RATIO:g} x altitude before "
                f"touchdown -> touchdown) enter a no-fly zone by {-end_clear:.0f} m; move "
                "mission.land or change its approach heading",
            )
    else:
        raise MissionError(
            vehicle_id, f"unknown mission.end {settings.end!r} (loiter, rtl or land)"
        )

    numbered = tuple(item.with_seq(i) for i, item in enumerate(items))
    stats = MissionStats(
        item_count=len(numbered),
        waypoint_count=n_route,
        speed_change_count=sum(1 for i in numbered if i.command == CMD_DO_CHANGE_SPEED),
        deviation_tolerance_m=float(tol),
        max_leg_deviation_m=dense.max_deviation_m,
        min_zone_clearance_m=dense.min_clearance_m,
        planned_min_zone_clearance_m=math.inf,
        hold_clearance_m=hold_clear,
        end_clearance_m=end_clear,
        min_speed_ms=float(np.min(speeds)),
        max_speed_ms=float(np.max(speeds)),
        start_seq=start_index,
        hold_seq=hold_index,
        end_seq=end_index,
    )
    return Mission(vehicle_id, autopilot, numbered, home, stats)
