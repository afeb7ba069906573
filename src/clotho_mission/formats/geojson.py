"""``fleet.geojson``: the fleet's planned paths, mission legs, waypoints and no-fly zones (RFC 7946).

One FeatureCollection. Per vehicle: a LineString ``kind: "path"`` (the planned curve), a
LineString ``kind: "legs"`` (the straight legs the autopilot flies between the mission's
positional items) and one Point ``kind: "waypoint"`` per positional item with its ``seq``,
``command``, ``speed_ms`` (the DO_CHANGE_SPEED airspeed commanded on the leg that leaves it, in the
autopilot's convention: EAS for ArduPlane, CAS for PX4, not the planned true airspeed) and
``acceptance_radius_m``. Per zone: a Polygon ``kind: "zone"``. Positions are [lon, lat] (RFC 7946
§3.1.1) rounded to 1e-7 degree; altitudes relative to home go in the properties
(``alt_rel_m``), not in the coordinates (RFC 7946 heights are ellipsoidal). Polygon rings are
closed, exteriors counter-clockwise and holes clockwise (§3.1.6).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from clotho_mission.formats.atomic import write_text_atomic
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_TAKEOFF,
    FRAME_GLOBAL,
    MissionItem,
)

_DIGITS = 7


class _Frame(Protocol):
    def to_geodetic(self, east_m: Any, north_m: Any, up_m: Any = 0.0) -> tuple[Any, Any, Any]: ...


class _Zone(Protocol):
    @property
    def id(self) -> str: ...
    @property
    def exterior(self) -> Sequence[tuple[float, float]]: ...
    @property
    def holes(self) -> Sequence[Sequence[tuple[float, float]]]: ...


@dataclass(frozen=True)
class GeoJsonVehicle:
    """What the GeoJSON shows of one vehicle: planned path points [lat, lon, alt_rel_m] (as in
    fleet_plan.json ``path.points``) and its mission items."""

    id: str
    path_points: Sequence[Sequence[float]]
    items: Sequence[MissionItem]
    autopilot: str = "ardupilot"


def _position(lat: float, lon: float) -> list[float]:
    return [round(float(lon), _DIGITS), round(float(lat), _DIGITS)]


def _signed_area(ring: list[list[float]]) -> float:
    x = np.array([p[0] for p in ring])
    y = np.array([p[1] for p in ring])
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _ring(points: list[list[float]], ccw: bool) -> list[list[float]]:
    ring = [p for i, p in enumerate(points) if i == 0 or p != points[i - 1]]
    if len(ring) > 1 and ring[0] == ring[-1]:
        ring = ring[:-1]
    if (_signed_area(ring) > 0) != ccw:
        ring = ring[::-1]
    return [*ring, ring[0]]  # closed, as RFC 7946 requires


def _route_items(
    items: Sequence[MissionItem], autopilot: str
) -> list[tuple[MissionItem, float | None]]:
    """Positional items after home with real coordinates, each with the speed commanded on the leg
    that leaves it (None until a DO_CHANGE_SPEED has run)."""
    out: list[tuple[MissionItem, float | None]] = []
    speed: float | None = None
    body = list(items[1:]) if autopilot == "ardupilot" and items else list(items)
    for item in body:
        if item.command == CMD_DO_CHANGE_SPEED and item.param2 > 0:
            speed = float(item.param2)
            if out:  # the DO item runs when the previous waypoint is reached
                out[-1] = (out[-1][0], speed)
            continue
        if not item.has_altitude or (item.x == 0 and item.y == 0):
            continue
        if item.command == CMD_NAV_TAKEOFF and item.frame == FRAME_GLOBAL and item.x == 0:
            continue
        out.append((item, speed))
    return out


def fleet_feature_collection(
    vehicles: Sequence[GeoJsonVehicle],
    zones: Sequence[_Zone] = (),
    frame: _Frame | None = None,
) -> dict[str, Any]:
    """The fleet.geojson document (pure). ``zones`` are ENU zones, converted with ``frame``."""
    features: list[dict[str, Any]] = []
    for vehicle in vehicles:
        path = [_position(p[0], p[1]) for p in vehicle.path_points]
        if len(path) >= 2:
            features.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "LineString", "coordinates": path},
                    "properties": {"vehicle": vehicle.id, "kind": "path"},
                }
            )
        route = _route_items(vehicle.items, vehicle.autopilot)
        if len(route) >= 2:
            features.append(
                {
                    "type": "Feature",
                    "geometry": {
                        "type": "LineString",
                        "coordinates": [_position(i.lat_deg, i.lon_deg) for i, _ in route],
                    },
                    "properties": {"vehicle": vehicle.id, "kind": "legs"},
                }
            )
        for item, speed in route:
            features.append(
                {
                    "type": "Feature",
                    "geometry": {
                        "type": "Point",
                        "coordinates": _position(item.lat_deg, item.lon_deg),
                    },
                    "properties": {
                        "vehicle": vehicle.id,
                        "kind": "waypoint",
                        "seq": item.seq,
                        "command": item.command_name.removeprefix("MAV_CMD_"),
                        "command_id": item.command,
                        "speed_ms": speed,
                        "acceptance_radius_m": item.param2 if item.command == 16 else None,
                        "alt_rel_m": item.z if math.isfinite(item.z) else None,
                    },
                }
            )
    if zones:
        if frame is None:
            raise ValueError("zones are in ENU metres: pass the frame to convert them")
        for zone in zones:
            rings = []
            for k, ring in enumerate([zone.exterior, *zone.holes]):
                e = np.array([p[0] for p in ring], dtype=float)
                n = np.array([p[1] for p in ring], dtype=float)
                lat, lon, _ = frame.to_geodetic(e, n, 0.0)
                rings.append(_ring([_position(a, b) for a, b in zip(lat, lon)], ccw=(k == 0)))
            features.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "Polygon", "coordinates": rings},
                    "properties": {"zone": zone.id, "kind": "zone"},
                }
            )
    return {"type": "FeatureCollection", "features": features}


def write_fleet_geojson(
    path: str | os.PathLike[str],
    vehicles: Sequence[GeoJsonVehicle],
    zones: Sequence[_Zone] = (),
    frame: _Frame | None = None,
) -> None:
    """Write ``fleet.geojson`` atomically (see :func:`fleet_feature_collection`)."""
    document = fleet_feature_collection(vehicles, zones, frame)
    write_text_atomic(path, json.dumps(document, separators=(",", ":"), allow_nan=False) + "\n")


__all__ = ["GeoJsonVehicle", "fleet_feature_collection", "write_fleet_geojson"]
