"""Seeded random fleets crossing a field of rotated rectangular no-fly zones (issue 10's setup).

The field is the square [0, field_m] x [0, field_m] of the ENU frame. In it:

- ``zones`` rectangles, sides drawn uniformly in [zone_min_m, zone_max_m], rotated by a uniform
  angle in [0, 180) deg, centred uniformly in the middle of the field (``zone_inset`` of the side
  kept free on every border). A zone is redrawn until its circumscribed circle, grown by the
  margin, keeps ``gap_m`` from every earlier zone's (so zones never merge and every gap between
  them is at least ``gap_m`` wide).
- ``aircraft`` vehicles, each crossing the field: it picks one of the four sides at random, starts
  on it (uniformly along the side's middle 80 %) and ends on the opposite side (likewise), so
  every straight line from start to goal runs across the field. The start heading points from A
  to B turned by a uniform angle in [-heading_spread_deg, +heading_spread_deg]; the goal heading
  likewise, independently. A start or goal closer than 2 turn radii plus the margin to a zone's
  circumscribed circle is redrawn, so no aircraft starts or ends boxed in.

Defaults are issue 10's: 8 aircraft, 4 zones, min turn radius 200 m, margin 30 m, planner
grid_points 16 / directions 6; the speeds and accelerations are those of the paper's case files
(ArduPlane's TECS limits), all aircraft at 100 m. Draws come from one ``numpy.random.default_rng
(seed)`` in a fixed order, so the same seed always gives the same fleet (on every platform numpy
supports: only uniform draws are used).

:func:`zone_field_document` returns the scenario as a scenario *document* (the YAML file's tree,
ENU positions) and :func:`zone_field_scenario` the validated :class:`Scenario` of the same values,
built here without the loader (this package sits below the file edge); the tests check that the
loader reads the document to the same values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    DeconflictionSettings,
    MissionSettings,
    Origin,
    PlannerSettings,
    Pose,
    Scenario,
    SpeedLimits,
    Vehicle,
    Zone,
    compass_deg_to_enu_rad,
)
from clotho_mission.synthetic.airframe import synthetic_aircraft

#: attempts to place one zone or one aircraft before the field is declared too crowded
_MAX_TRIES = 1000


@dataclass(frozen=True)
class ZoneField:
    """The parameters of a zone-field fleet (see the module docstring); defaults are issue 10's."""

    aircraft: int = 8
    zones: int = 4
    field_m: float = 4000.0
    zone_min_m: float = 300.0
    zone_max_m: float = 800.0
    zone_inset: float = 0.2
    gap_m: float = 150.0
    heading_spread_deg: float = 45.0
    min_turn_radius_m: float = 200.0
    bank_rate_max_deg_s: float = 10.0
    margin_m: float = 30.0
    grid_points: int = 16
    directions: int = 6
    altitude_m: float = 100.0
    speed_ms: tuple[float, float, float] = (10.5, 25.0, 18.0)  # min, max, cruise
    accel_ms2: tuple[float, float] = (-0.35, 0.9)  # min, max
    safety_distance_m: float = 20.0
    origin: tuple[float, float, float] = (41.1155, 14.1781, 50.0)  # lat, lon, alt

    def __post_init__(self) -> None:
        if self.aircraft < 1 or self.zones < 0:
            raise ValueError("a zone field needs at least one aircraft and zones >= 0")
        if not (0 < self.zone_min_m <= self.zone_max_m < self.field_m):
            raise ValueError("zone sides must satisfy 0 < zone_min_m <= zone_max_m < field_m")
        if not (0 <= self.zone_inset < 0.5):
            raise ValueError("zone_inset must be in [0, 0.5)")


def _rectangle(rng: np.random.Generator, p: ZoneField) -> tuple[np.ndarray, float]:
    """One rotated rectangle (4, 2), counter-clockwise, and its circumscribed radius."""
    w, h = rng.uniform(p.zone_min_m, p.zone_max_m, size=2)
    angle = math.radians(float(rng.uniform(0.0, 180.0)))
    lo, hi = p.zone_inset * p.field_m, (1.0 - p.zone_inset) * p.field_m
    centre = rng.uniform(lo, hi, size=2)
    half = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2.0
    c, s = math.cos(angle), math.sin(angle)
    corners = half @ np.array([[c, s], [-s, c]]) + centre
    return corners, 0.5 * math.hypot(w, h)


def _zones(rng: np.random.Generator, p: ZoneField) -> list[tuple[np.ndarray, float]]:
    placed: list[tuple[np.ndarray, float]] = []
    for _ in range(p.zones):
        for _ in range(_MAX_TRIES):
            corners, radius = _rectangle(rng, p)
            centre = corners.mean(axis=0)
            clear = all(
                math.dist(centre, other.mean(axis=0)) >= radius + r + 2.0 * p.margin_m + p.gap_m
                for other, r in placed
            )
            if clear:
                placed.append((corners, radius))
                break
        else:
            raise ValueError(f"cannot place {p.zones} zones of this size in the field")
    return placed


def _side_point(side: int, along: float, size: float) -> tuple[float, float]:
    """A point on side 0 west, 1 east, 2 south, 3 north, ``along`` in [0, 1] of its length."""
    if side in (0, 1):
        return (0.0 if side == 0 else size, along * size)
    return (along * size, 0.0 if side == 2 else size)


def _clear_of(
    point: tuple[float, float], zones: list[tuple[np.ndarray, float]], keep: float
) -> bool:
    return all(math.dist(point, c.mean(axis=0)) >= r + keep for c, r in zones)


def _compass_deg(east: float, north: float) -> float:
    return math.degrees(math.atan2(east, north)) % 360.0


def zone_field_document(seed: int, params: ZoneField | None = None) -> dict[str, Any]:
    """The fleet of ``seed`` as a scenario document (what a scenario YAML file holds)."""
    p = params or ZoneField()
    rng = np.random.default_rng(seed)
    zones = _zones(rng, p)
    keep = 2.0 * p.min_turn_radius_m + p.margin_m
    vehicles = []
    for k in range(p.aircraft):
        for _ in range(_MAX_TRIES):
            side = int(rng.integers(0, 4))
            along_a, along_b = rng.uniform(0.1, 0.9, size=2)
            spread_a, spread_b = rng.uniform(-p.heading_spread_deg, p.heading_spread_deg, size=2)
            a = _side_point(side, float(along_a), p.field_m)
            b = _side_point(side ^ 1, float(along_b), p.field_m)
            if _clear_of(a, zones, keep) and _clear_of(b, zones, keep):
                break
        else:
            raise ValueError("cannot place an aircraft clear of the zones; enlarge the field")
        course = _compass_deg(b[0] - a[0], b[1] - a[1])
        vehicles.append(
            {
                "id": f"uav{k + 1}",
                "start": {"east": round(a[0], 3), "north": round(a[1], 3)},
                "start_heading": round((course + float(spread_a)) % 360.0, 6),
                "goal": {"east": round(b[0], 3), "north": round(b[1], 3)},
                "goal_heading": round((course + float(spread_b)) % 360.0, 6),
                "altitude": p.altitude_m,
            }
        )
    lat, lon, alt = p.origin
    v_min, v_max, v_cruise = p.speed_ms
    # the loader's defaults for a loiter circle (1.2 turn radii, rounded up to 10 m) and the hold
    loiter = max(80.0, 10.0 * math.ceil(1.2 * p.min_turn_radius_m / 10.0))
    return {
        "version": 1,
        "name": f"Zone field, seed {seed}: {p.aircraft} aircraft, {p.zones} zones",
        "origin": {"lat": lat, "lon": lon, "alt": alt},
        "aircraft": {
            "min_turn_radius": p.min_turn_radius_m,
            "bank_rate_max_deg_s": p.bank_rate_max_deg_s,
            "speed": {"min": v_min, "max": v_max, "cruise": v_cruise},
            "accel": {"min": p.accel_ms2[0], "max": p.accel_ms2[1]},
        },
        "planner": {
            "grid_points": p.grid_points,
            "directions": p.directions,
            "margin": p.margin_m,
        },
        "deconfliction": {"safety_distance": p.safety_distance_m},
        "mission": {"loiter_radius": loiter, "hold_distance": 3.0 * loiter},
        "vehicles": vehicles,
        "no_fly_zones": [
            {
                "id": f"Z{i + 1}",
                "polygon": [
                    {"east": round(float(x), 3), "north": round(float(y), 3)} for x, y in corners
                ],
            }
            for i, (corners, _) in enumerate(zones)
        ],
    }


def _aircraft(p: ZoneField) -> Aircraft:
    v_min, v_max, v_cruise = p.speed_ms
    return synthetic_aircraft(
        p.min_turn_radius_m,
        p.bank_rate_max_deg_s,
        SpeedLimits(v_min, v_max, v_cruise),
        AccelLimits(*p.accel_ms2),
    )


def zone_field_scenario(seed: int, params: ZoneField | None = None) -> Scenario:
    """The fleet of ``seed`` as a validated scenario (the values of :func:`zone_field_document`).

    ``echo`` is the document itself (a valid scenario document); ``source`` names the generator.
    """
    p = params or ZoneField()
    doc = zone_field_document(seed, p)
    aircraft = _aircraft(p)

    def pose(point: dict[str, float], heading_deg: float) -> Pose:
        return Pose(point["east"], point["north"], compass_deg_to_enu_rad(heading_deg))

    vehicles = tuple(
        Vehicle(
            v["id"],
            pose(v["start"], v["start_heading"]),
            pose(v["goal"], v["goal_heading"]),
            v["altitude"],
            aircraft,
        )
        for v in doc["vehicles"]
    )
    zones = tuple(
        Zone(z["id"], tuple((c["east"], c["north"]) for c in z["polygon"]))
        for z in doc["no_fly_zones"]
    )
    lat, lon, alt = p.origin
    return Scenario(
        name=doc["name"],
        source=f"synthetic:zone_field:{seed}",
        origin=Origin(lat, lon, alt),
        vehicles=vehicles,
        zones=zones,
        planner=PlannerSettings(p.grid_points, p.directions, p.margin_m),
        deconfliction=DeconflictionSettings(
            safety_distance_m=p.safety_distance_m, priority=tuple(v.id for v in vehicles)
        ),
        mission=MissionSettings(
            loiter_radius_m=doc["mission"]["loiter_radius"],
            hold_distance_m=doc["mission"]["hold_distance"],
        ),
        echo=doc,
    )
