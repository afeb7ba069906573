"""Positions of a scenario file in the ENU frame: the origin, the projection, the range check.

A position is ``{lat, lon}`` (projected with :class:`~clotho_mission.geo.frame.EnuFrame`) or
``{east, north}`` (already ENU metres). The origin may be omitted when every position is
``{lat, lon}``; it is then the centroid of the start points (on the unit sphere, so it also works
across the antimeridian), alt 0.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.scenario import schema
from clotho_mission.scenario.messages import Loc, key_path
from clotho_mission.scenario.model import Origin, Pose, compass_deg_to_enu_rad
from clotho_mission.scenario.problems import Problems

#: points farther than this from the origin are refused: almost always swapped lat/lon
MAX_RANGE_M = 200_000.0


def to_enu(p: schema.PositionIn, frame: EnuFrame) -> tuple[float, float]:
    """(east, north) in metres of a position as written."""
    if p.lat is not None and p.lon is not None:
        return frame.point_to_plane(p.lat, p.lon)
    assert p.east is not None and p.north is not None
    return (p.east, p.north)


def pose(p: schema.PositionIn, heading_deg: float, frame: EnuFrame) -> Pose:
    """A position and a compass heading as an ENU pose."""
    east, north = to_enu(p, frame)
    return Pose(east, north, compass_deg_to_enu_rad(heading_deg))


def out_of_range(point: tuple[float, float], hint: str = "lat and lon swapped?") -> str | None:
    """Why ``point`` is too far from the origin to be meant, or None."""
    distance = math.hypot(*point)
    if distance <= MAX_RANGE_M:
        return None
    return (
        f"expected a point within {MAX_RANGE_M / 1000:.0f} km of the origin, got one "
        f"{distance / 1000:.0f} km away ({hint})"
    )


def in_range(problems: Problems, loc: Loc, point: tuple[float, float]) -> bool:
    """True if ``point`` is near enough to the origin; else a problem at ``loc``."""
    reason = out_of_range(point)
    if reason is not None:
        problems.at(loc, reason)
    return reason is None


def positions(
    vehicles_in: list[Any], zones_in: list[Any], mission: schema.MissionIn | None
) -> Iterator[tuple[Loc, schema.PositionIn]]:
    """Every position the file gives, with its key path."""
    for i, v in enumerate(vehicles_in):
        if v is None:
            continue
        yield ("vehicles", i, "start"), v.start
        yield ("vehicles", i, "goal"), v.goal
        if v.mission is not None and v.mission.land is not None:
            yield ("vehicles", i, "mission", "land", "point"), v.mission.land.point
    if mission is not None and mission.land is not None:
        yield ("mission", "land", "point"), mission.land.point
    for i, z in enumerate(zones_in):
        if z is None or z.polygon is None:
            continue
        for j, p in enumerate(z.polygon):
            yield ("no_fly_zones", i, "polygon", j), p
        for h, hole in enumerate(z.holes or []):
            for j, p in enumerate(hole):
                yield ("no_fly_zones", i, "holes", h, j), p


def origin(
    problems: Problems,
    given: schema.OriginIn | None,
    failed: bool,
    vehicles_in: list[Any],
    zones_in: list[Any],
    mission_in: schema.MissionIn | None,
) -> Origin | None:
    """The ENU origin: as given, else the centroid of the starts if every position is lat/lon."""
    if given is not None:
        return Origin(given.lat, given.lon, given.alt if given.alt is not None else 0.0)
    if failed:
        return None
    local = [loc for loc, p in positions(vehicles_in, zones_in, mission_in) if not p.is_geodetic]
    if local:
        problems.at(
            ("origin",),
            "required key is missing: positions given as {east, north} (first at "
            f"{key_path(local[0])}) need an origin {{lat: .., lon: .., alt: ..}}",
        )
        return None
    starts = [v.start for v in vehicles_in if v is not None]
    if not starts:
        return None
    return centroid([(p.lat, p.lon) for p in starts])


def centroid(points: list[tuple[float | None, float | None]]) -> Origin:
    """Mean direction of the points on the unit sphere (robust across the antimeridian)."""
    x = y = z = 0.0
    for lat, lon in points:
        assert lat is not None and lon is not None
        phi, lam = math.radians(lat), math.radians(lon)
        x += math.cos(phi) * math.cos(lam)
        y += math.cos(phi) * math.sin(lam)
        z += math.sin(phi)
    lat_deg = math.degrees(math.atan2(z, math.hypot(x, y)))
    lon_deg = math.degrees(math.atan2(y, x))
    return Origin(lat_deg, lon_deg, 0.0)
