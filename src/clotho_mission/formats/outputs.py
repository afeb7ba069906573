"""The ground-station files of a fleet plan: one place that turns a :class:`FleetPlan` into
``<id>.plan`` (QGroundControl), ``<id>.waypoints`` (Mission Planner / MAVProxy) and
``fleet.geojson``. Used by ``plan`` (all of them) and ``export`` (the ones asked for).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from clotho_mission.errors import FormatError, Problem
from clotho_mission.formats import OUTPUT_KINDS
from clotho_mission.formats.fleet_plan import PATH_POINT_STEP_M, FleetPlan, VehiclePlan
from clotho_mission.formats.geojson import GeoJsonVehicle, write_fleet_geojson
from clotho_mission.formats.qgc_plan import write_plan
from clotho_mission.formats.waypoints import write_waypoints

KINDS = OUTPUT_KINDS


def _mission_of(plan_name: str, v: VehiclePlan):  # type: ignore[no-untyped-def]
    if v.mission is None:
        raise FormatError(
            [Problem(plan_name, f"vehicles[{v.id}].mission", "the plan has no mission items")]
        )
    return v.mission


def _zone_rings_latlon(plan: FleetPlan) -> list[tuple[tuple[float, float], ...]]:
    frame = plan.frame
    rings = []
    for z in plan.zones:
        e, n = np.asarray(z.exterior, dtype=float).T
        lat, lon, _ = frame.to_geodetic(e, n)
        rings.append(tuple((float(a), float(b)) for a, b in zip(lat, lon)))
    return rings


def path_points_latlon(plan: FleetPlan, v: VehiclePlan) -> list[list[float]]:
    """The vehicle's planned path as [lat, lon, alt_rel_m] at most 5 m apart (as in the plan file)."""
    samples = v.path.sample_spacing(PATH_POINT_STEP_M)
    lat, lon, _ = plan.frame.to_geodetic(samples.east_m, samples.north_m)
    return [[float(a), float(b), v.altitude_m] for a, b in zip(lat, lon)]


def write_outputs(
    out_dir: str | os.PathLike[str],
    plan: FleetPlan,
    kinds: Iterable[str] = KINDS,
    *,
    source: str = "fleet plan",
) -> list[Path]:
    """Write the requested kinds of file for every vehicle into ``out_dir``; returns the paths.

    Every file is written atomically. The plan's no-fly zones go into each .plan as exclusion
    fences, so QGroundControl shows (and can enforce) them.
    """
    wanted = tuple(kinds)
    unknown = [k for k in wanted if k not in KINDS]
    if unknown:
        raise ValueError(f"unknown output kinds {unknown}; expected some of {KINDS}")
    out = Path(out_dir)
    written: list[Path] = []
    fences = _zone_rings_latlon(plan) if "plan" in wanted else []
    for v in plan.vehicles:
        mission = _mission_of(source, v)
        if "plan" in wanted:
            target = out / f"{v.id}.plan"
            write_plan(
                target,
                mission.items,
                autopilot=mission.autopilot,
                home=mission.home,
                cruise_speed_ms=v.aircraft.speed.cruise_ms,
                exclusion_zones=fences,
            )
            written.append(target)
        if "waypoints" in wanted:
            target = out / f"{v.id}.waypoints"
            write_waypoints(target, mission.items, autopilot=mission.autopilot, home=mission.home)
            written.append(target)
    if "geojson" in wanted:
        target = out / "fleet.geojson"
        write_fleet_geojson(
            target,
            [
                GeoJsonVehicle(
                    v.id,
                    path_points_latlon(plan, v),
                    _mission_of(source, v).items,
                    _mission_of(source, v).autopilot,
                )
                for v in plan.vehicles
            ],
            plan.zones,
            plan.frame,
        )
        written.append(target)
    return written
