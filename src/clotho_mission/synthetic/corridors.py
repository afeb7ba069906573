"""Seeded synthetic fleets of 100-1000 aircraft on crossing corridors around shared zones.

The airspace is a square with ``c`` east-west and ``c`` north-south corridors (a lattice:
``c * c`` crossings), ``c = max(1, round(sqrt(n / 100)))``, so the fleet's density per corridor
stays about the same as it grows. Each corridor has :attr:`CorridorLayout.lanes` parallel lanes
and :attr:`CorridorLayout.layers` altitude layers; like the semicircular rule, even layers fly
east / north and odd layers west / south, so opposite traffic on one lane is vertically separated
and only crossing corridors on the same layer meet. The aircraft of one lane and layer fly as a
train, ``train_gap_m`` apart along the lane, each with a seeded along-track offset (so crossings
are not synchronised) and a seeded heading error at A and B (so paths turn). One rectangular
no-fly zone sits in every cell between the corridors, shared by the whole fleet: the planner
must keep every turn clear of them.

Holds (``mission.start: hold``) lie upstream of A outside the square and end loiters beyond B,
with lanes far enough apart (:attr:`CorridorLayout.lane_spacing_m`) for two loiter circles side
by side. Pure: a seed and sizes in, a :class:`~clotho_mission.scenario.model.Scenario` out, with
its echo (a scenario document in ENU metres that the loader reads back to the same fleet).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Any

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
    enu_rad_to_compass_deg,
)
from clotho_mission.synthetic.airframe import synthetic_aircraft

DEFAULT_ORIGIN = Origin(41.1155, 14.1781, 50.0)


@dataclass(frozen=True)
class CorridorLayout:
    """The numbers that shape a corridor fleet (SI units; headings in radians)."""

    lanes: int = 6
    layers: int = 4
    lane_spacing_m: float = 250.0
    layer_spacing_m: float = 30.0
    base_altitude_m: float = 100.0
    #: centre-to-centre distance between parallel corridors, and from the square's edge
    corridor_spacing_m: float = 3000.0
    train_gap_m: float = 900.0
    #: seeded along-track offset of each aircraft (uniform in [0, jitter))
    along_jitter_m: float = 300.0
    heading_jitter_rad: float = 0.12
    safety_distance_m: float = 20.0
    min_turn_radius_m: float = 260.0
    bank_rate_max_deg_s: float = 10.0
    speed: SpeedLimits = SpeedLimits(10.5, 25.0, 18.0)
    accel: AccelLimits = AccelLimits(-0.35, 0.9)
    #: fraction of a lattice cell's free width a zone covers
    zone_fill: float = 0.5


def corridors_per_axis(n: int) -> int:
    return max(1, round(math.sqrt(n / 100.0)))


def aircraft_limits(layout: CorridorLayout) -> Aircraft:
    """The fleet's airframe: turn limits at speed.max (paper eqs. 3 and 4, per metre)."""
    return synthetic_aircraft(
        layout.min_turn_radius_m, layout.bank_rate_max_deg_s, layout.speed, layout.accel
    )


def corridor_fleet(
    n: int,
    seed: int = 0,
    layout: CorridorLayout | None = None,
    origin: Origin = DEFAULT_ORIGIN,
) -> Scenario:
    """``n`` aircraft (1..2000) on crossing corridors (module docstring); same seed, same fleet."""
    if not 1 <= n <= 2000:
        raise ValueError(f"n must be in 1..2000, got {n}")
    lay = layout or CorridorLayout()
    rng = random.Random(seed)
    c = corridors_per_axis(n)
    side = (c + 1) * lay.corridor_spacing_m
    per_corridor_layer = math.ceil(n / (2 * c * lay.layers))
    trains = math.ceil(per_corridor_layer / lay.lanes)
    half_width = 0.5 * (lay.lanes - 1) * lay.lane_spacing_m
    # slots: (axis, corridor, layer, lane, car); fill round-robin so any n spreads evenly
    slots = [
        (axis, k, layer, lane, car)
        for car in range(trains)
        for lane in range(lay.lanes)
        for layer in range(lay.layers)
        for k in range(c)
        for axis in (0, 1)
    ][:n]
    craft = aircraft_limits(lay)
    vehicles = []
    for number, (axis, k, layer, lane, car) in enumerate(slots, start=1):
        centre = (k + 1) * lay.corridor_spacing_m
        across = centre - half_width + lane * lay.lane_spacing_m
        back = car * lay.train_gap_m + rng.uniform(0.0, lay.along_jitter_m)
        forward = layer % 2 == 0  # even layers east / north, odd west / south
        a_along = -back if forward else side + back
        b_along = side - back if forward else back
        heading = (0.0 if axis == 0 else math.pi / 2) + (0.0 if forward else math.pi)
        h_a = _heading(heading + rng.uniform(-lay.heading_jitter_rad, lay.heading_jitter_rad))
        h_b = _heading(heading + rng.uniform(-lay.heading_jitter_rad, lay.heading_jitter_rad))
        a_along, b_along, across = round(a_along, 2), round(b_along, 2), round(across, 2)
        if axis == 0:
            start, goal = Pose(a_along, across, h_a), Pose(b_along, across, h_b)
        else:
            start, goal = Pose(across, a_along, h_a), Pose(across, b_along, h_b)
        vehicles.append(
            Vehicle(
                f"c{number:04d}",
                start,
                goal,
                lay.base_altitude_m + layer * lay.layer_spacing_m,
                craft,
            )
        )
    zones = _zones(c, lay, half_width)
    ids = tuple(v.id for v in vehicles)
    deconfliction = DeconflictionSettings(
        safety_distance_m=lay.safety_distance_m, priority=ids, arrival="cruise"
    )
    name = f"Corridor fleet of {n} aircraft (seed {seed})"
    planner = PlannerSettings()
    mission = MissionSettings()
    scenario = Scenario(
        name, f"synthetic:corridors:{n}:{seed}", origin, tuple(vehicles), zones, planner,
        deconfliction, mission,
    )  # fmt: skip
    return Scenario(
        name, scenario.source, origin, scenario.vehicles, zones, planner, deconfliction, mission,
        echo=scenario_document(scenario, lay),
    )  # fmt: skip


def _heading(rad: float) -> float:
    """An ENU heading that is a round compass figure (0.01 deg), as a file would give it."""
    return compass_deg_to_enu_rad(round(enu_rad_to_compass_deg(rad), 2))


def _zones(c: int, lay: CorridorLayout, half_width: float) -> tuple[Zone, ...]:
    """One square zone centred in every interior cell of the corridor lattice (and the cells
    along the edges), clear of the corridors by half the free width's remainder."""
    free = lay.corridor_spacing_m - 2 * half_width - 2 * lay.lane_spacing_m
    size = max(free * lay.zone_fill, 0.0)
    if size <= 0:
        return ()
    out = []
    for i in range(c + 1):
        for j in range(c + 1):
            if (c == 1) and (i + j) % 2:
                continue  # two zones for a single crossing, on the diagonal
            ce, cn = (i + 0.5) * lay.corridor_spacing_m, (j + 0.5) * lay.corridor_spacing_m
            h = 0.5 * size
            ring = ((ce - h, cn - h), (ce + h, cn - h), (ce + h, cn + h), (ce - h, cn + h))
            out.append(Zone(f"Z{i}{j}", ring))
    return tuple(out)


def scenario_document(scenario: Scenario, lay: CorridorLayout) -> dict[str, Any]:
    """The fleet as a scenario document (ENU metres, compass degrees) that the loader reads."""

    def compass(rad: float) -> float:
        return round(enu_rad_to_compass_deg(rad), 2)

    d = scenario.deconfliction
    return {
        "version": 1,
        "name": scenario.name,
        "origin": {
            "lat": scenario.origin.lat_deg,
            "lon": scenario.origin.lon_deg,
            "alt": scenario.origin.alt_m,
        },
        "aircraft": {
            "min_turn_radius": lay.min_turn_radius_m,
            "bank_rate_max_deg_s": lay.bank_rate_max_deg_s,
            "speed": {
                "min": lay.speed.min_ms,
                "max": lay.speed.max_ms,
                "cruise": lay.speed.cruise_ms,
            },
            "accel": {"min": lay.accel.min_ms2, "max": lay.accel.max_ms2},
        },
        "planner": {
            "grid_points": scenario.planner.grid_points,
            "directions": scenario.planner.directions,
        },
        "deconfliction": {
            "safety_distance": d.safety_distance_m,
            "priority": list(d.priority),
            "arrival": d.arrival,
        },
        "vehicles": [
            {
                "id": v.id,
                "start": {"east": v.start.east_m, "north": v.start.north_m},
                "start_heading": compass(v.start.heading_rad),
                "goal": {"east": v.goal.east_m, "north": v.goal.north_m},
                "goal_heading": compass(v.goal.heading_rad),
                "altitude": v.altitude_m,
            }
            for v in scenario.vehicles
        ],
        "no_fly_zones": [
            {"id": z.id, "polygon": [{"east": e, "north": n} for e, n in z.exterior]}
            for z in scenario.zones
        ],
    }
