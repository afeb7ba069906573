"""The checks that need more than one section or the geometry: what the schema cannot state.

- vehicle ids unique across ``vehicles`` (also of vehicles with other mistakes);
- ``deconfliction.priority`` names only known vehicles;
- start, goal and landing points outside every no-fly zone grown by ``planner.margin``;
- loiter circles no tighter than the aircraft can turn;
- no wind an aircraft flies through as fast as its top airspeed (it could not fly upwind).

Whether a goal can be reached, and whether the speed range can meet the schedule, is decided
by planning and timing themselves (a :class:`~clotho_mission.errors.PlanningError` or
:class:`~clotho_mission.errors.DeconflictionError` naming the vehicle), not guessed here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.scenario import schema
from clotho_mission.scenario.fields import VEHICLE_ID_PATTERN
from clotho_mission.scenario.messages import Loc, show, suggest
from clotho_mission.scenario.model import Vehicle, Wind
from clotho_mission.scenario.positions import to_enu
from clotho_mission.scenario.problems import Problems
from clotho_mission.scenario.zones import ZonePolygon


def vehicle_ids(problems: Problems, items: Any) -> list[str] | None:
    """The vehicle ids as written (also of vehicles with other mistakes); duplicates flagged.

    None when some vehicle has no usable id: then an id elsewhere (priority) cannot be judged.
    """
    ids: list[str] = []
    seen: dict[str, int] = {}
    complete = isinstance(items, list) and bool(items)
    for i, item in enumerate(items if isinstance(items, list) else []):
        vid = item.get("id") if isinstance(item, dict) else None
        if not isinstance(vid, str) or not VEHICLE_ID_PATTERN.match(vid):
            complete = False
            continue
        if vid in seen:
            problems.at(
                ("vehicles", i, "id"),
                f'expected a unique vehicle id, got "{vid}" again (also vehicles[{seen[vid]}])',
            )
            complete = False
            continue
        seen[vid] = i
        ids.append(vid)
    return ids if complete else None


def priority_known(
    problems: Problems, given: schema.DeconflictionIn | None, known: list[str] | None
) -> None:
    """Every id in ``deconfliction.priority`` names a vehicle (when the ids can be judged)."""
    if given is None or known is None:
        return
    named: list[str] = []
    for i, vid in enumerate(given.priority or []):
        if vid not in known:
            # suggest first among the vehicles the list has not named yet
            best = suggest(vid, [k for k in known if k not in named]) or suggest(vid, known)
            hint = f'; did you mean "{best}"?' if best else ""
            problems.at(
                ("deconfliction", "priority", i),
                f'expected a vehicle id ({", ".join(known)}), got "{vid}"{hint}',
            )
        named.append(vid)


def loiter_radius(problems: Problems, loc: Loc, radius_m: float, turn_radius_m: float) -> None:
    """A loiter circle tighter than the aircraft can turn is flown wide: refuse it."""
    if radius_m < turn_radius_m:
        problems.at(
            loc + ("loiter_radius",),
            f"expected at least the aircraft's minimum turn radius {turn_radius_m:g} m "
            f"(a tighter circle is flown wide), got {radius_m:g}",
        )


def clearance(
    problems: Problems,
    vehicles_in: list[Any],
    mission_in: schema.MissionIn | None,
    zones: list[ZonePolygon],
    margin: float,
    frame: EnuFrame,
) -> None:
    """Start, goal and landing points outside every zone, farther than ``margin`` from it."""
    if not zones:
        return
    checks: list[tuple[Loc, str, schema.PositionIn]] = []
    for i, v in enumerate(vehicles_in):
        if v is None:
            continue
        checks += [
            (("vehicles", i, "start"), "start", v.start),
            (("vehicles", i, "goal"), "goal", v.goal),
        ]
        if v.mission is not None and v.mission.land is not None:
            land = v.mission.land.point
            checks.append((("vehicles", i, "mission", "land", "point"), "landing point", land))
    if mission_in is not None and mission_in.land is not None:
        checks.append((("mission", "land", "point"), "landing point", mission_in.land.point))
    if not checks:
        return
    points = shapely.points([to_enu(p, frame) for _, _, p in checks])
    polygons = np.asarray([p for _, p in zones], dtype=object)
    # one vectorised distance matrix: checks x zones
    distance = shapely.distance(points[:, None], polygons[None, :])
    for (loc, what, _), row in zip(checks, distance, strict=True):
        for (zone, _), d in zip(zones, row, strict=True):
            if d == 0.0:
                problems.at(
                    loc,
                    f'expected a {what} outside every no-fly zone, got one inside zone "{zone.id}"',
                )
            elif d <= margin:
                problems.at(
                    loc,
                    f"expected a {what} farther than planner.margin = {show(margin)} m from "
                    f'every no-fly zone, got {d:.1f} m from zone "{zone.id}"',
                )


def wind_within_reach(
    problems: Problems, wind: Wind, vehicles: list[Vehicle | None], single: bool
) -> None:
    """Every wind band a vehicle flies through (from the ground to its altitude) blows slower
    than the vehicle's ``speed.max``: against a wind as fast as that it makes no headway."""
    bottom = 0.0
    for i, band in enumerate(wind.bands):
        blocked = [
            v
            for v in vehicles
            if v is not None and v.altitude_m > bottom and band.speed_ms >= v.aircraft.speed.max_ms
        ]
        if blocked:
            names = ", ".join(f"{v.id} ({show(v.aircraft.speed.max_ms)} m/s)" for v in blocked)
            problems.at(
                ("wind", "speed") if single else ("wind", i, "speed"),
                f"expected a wind slower than the top airspeed (speed.max) of every aircraft that "
                f"flies through it, {names}, got {show(band.speed_ms)} m/s (no headway upwind)",
            )
        bottom = band.below_m if band.below_m is not None else math.inf
