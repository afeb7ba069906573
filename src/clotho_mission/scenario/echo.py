"""The validated scenario echoed for fleet_plan.json: defaults filled, zones inlined in ENU.

The echo is itself a valid scenario document that loads to the same values (the tests check it).
``site`` and ``wind`` are echoed only when the file gives them, so that a scenario without them
keeps the fleet plan it always had.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from clotho_mission.scenario import schema
from clotho_mission.scenario.model import (
    DeconflictionSettings,
    MissionSettings,
    Origin,
    PlannerSettings,
    Site,
    Wind,
)
from clotho_mission.scenario.settings import AircraftEntry
from clotho_mission.scenario.zones import ZonePolygon, zone_echo


@dataclass(frozen=True)
class EchoParts:
    """What the echo is made of: the values and, where the echo shows them as written, the
    validated sections."""

    name: str
    origin: Origin
    aircraft_in: schema.AircraftIn | None
    mission_in: schema.MissionIn | None
    vehicles_in: list[Any]
    aircraft: list[AircraftEntry | None]
    zones: list[ZonePolygon]
    planner: PlannerSettings
    deconfliction: DeconflictionSettings
    mission: MissionSettings
    site: Site | None
    wind: Wind | None


def echo(parts: EchoParts) -> dict[str, Any]:
    """The echo as a plain, independent JSON tree."""
    origin, planner, deconfliction = parts.origin, parts.planner, parts.deconfliction
    out: dict[str, Any] = {
        "version": schema.SCENARIO_VERSION,
        "name": parts.name,
        "origin": {"lat": origin.lat_deg, "lon": origin.lon_deg, "alt": origin.alt_m},
    }
    if parts.aircraft_in is not None:
        out["aircraft"] = parts.aircraft_in.model_dump(exclude_none=True)
    out["planner"] = {
        "grid_points": planner.grid_points,
        "directions": planner.directions,
        "margin": planner.margin_m,
        "corner_routes": planner.corner_routes,
        "tangent_routes": planner.tangent_routes,
        "refine": planner.refine,
    }
    out["deconfliction"] = {
        "safety_distance": deconfliction.safety_distance_m,
        "priority": list(deconfliction.priority),
        "arrival": deconfliction.arrival,
        "altitude_layers": list(deconfliction.altitude_layers_m),
        "time_limit_s": deconfliction.time_limit_s,
        "start_tolerance_s": deconfliction.start_tolerance_s,
        "speed_headroom_ms": deconfliction.speed_headroom_ms,
    }
    out["mission"] = _mission_echo(parts.mission_in, parts.mission)
    if parts.site is not None:
        out["site"] = {"temperature_c": parts.site.temperature_c}
    if parts.wind is not None:
        out["wind"] = wind_echo(parts.wind)
    vehicles = []
    for v, entry in zip(parts.vehicles_in, parts.aircraft, strict=True):
        assert v is not None and entry is not None
        item: dict[str, Any] = {
            "id": v.id,
            "start": v.start.echo(),
            "start_heading": v.start_heading,
            "goal": v.goal.echo(),
            "goal_heading": v.goal_heading,
            "altitude": v.altitude,
            "aircraft": entry[1],
        }
        if v.mission is not None:
            item["mission"] = v.mission.model_dump(exclude_none=True)
        vehicles.append(item)
    out["vehicles"] = vehicles
    out["no_fly_zones"] = [zone_echo(zone) for zone, _ in parts.zones]
    return json.loads(json.dumps(out))


def wind_echo(wind: Wind) -> list[dict[str, float]]:
    """The wind as its list of bands (a single wind is one band without ``below_m``)."""
    out = []
    for band in wind.bands:
        item = {"speed": band.speed_ms, "from_deg": band.from_deg}
        if band.below_m is not None:
            item = {"below_m": band.below_m, **item}
        out.append(item)
    return out


def _mission_echo(given: schema.MissionIn | None, m: MissionSettings) -> dict[str, Any]:
    out: dict[str, Any] = {
        "autopilot": m.autopilot,
        "start": m.start,
        "end": m.end,
        "max_deviation": m.max_deviation_m,
        "speed_step": m.speed_step_ms,
        "max_items": m.max_items,
        "loiter_radius": m.loiter_radius_m,
        "hold_distance": m.hold_distance_m,
    }
    if given is not None and given.land is not None:
        out["land"] = {"point": given.land.point.echo(), "heading": given.land.heading}
    if m.takeoff is not None:
        out["takeoff"] = {"pitch_deg": m.takeoff.pitch_deg, "altitude": m.takeoff.altitude_m}
    return out
