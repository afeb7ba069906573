"""Taking up a plan: a fleet_plan.json (or its vehicle's part) becomes this vehicle's mission.

"The vehicle's part" is a fleet plan whose ``vehicles`` holds only this vehicle (any fleet plan is
accepted; the other vehicles are dropped). A plan is refused, with the reason, when it is not a
fleet plan, failed its verification, lacks this vehicle or its mission, was made for another
autopilot, or has no hold to release from or no end item to abort to.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.errors import FormatError, MissionError, Problem
from clotho_mission.fleet.config import FleetConfig
from clotho_mission.fleet.missions import VehicleMission, resolve_missions
from clotho_mission.fleet.release import release_item
from clotho_mission.formats.fleet_plan import VehiclePlan, fleet_plan_from_dict

#: where an explicit abort sends the vehicle, in order of preference (see end_item)
END_COMMANDS = (
    mavlink.MAV_CMD_NAV_LOITER_UNLIM,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_DO_LAND_START,
)


@dataclass(frozen=True)
class AcceptedPlan:
    plan_id: str  # the first 16 hex digits of the SHA-256 of the vehicle's part
    document: dict[str, Any]  # the vehicle's part: a fleet plan with only this vehicle
    vehicle: VehiclePlan
    mission: VehicleMission
    release_seq: int  # A: the first route waypoint after the hold
    end_seq: int  # the end loiter (or RTL / landing start) the mission ends in


def end_item(items: Any, release_seq: int, vehicle: str) -> int:
    """The item an abort sends the vehicle to: the mission's own end after the route.

    The end loiter at B (``mission.end: loiter``, the default) is preferred: jumping to it keeps the
    vehicle in AUTO (no mode change), flying to a circle that the whole-flight check placed clear
    of the zones and of the other aircraft's end loiters. RTL (a mode change, at RTL_ALTITUDE,
    straight home across the others' routes) is what the mission itself ends in only when it was
    planned with ``end: rtl``; then that item is used, and with ``end: land`` the DO_LAND_START.
    """
    for index in range(release_seq + 1, len(items)):
        if items[index].command in END_COMMANDS:
            return index
    raise MissionError(
        vehicle,
        f"its mission has no end loiter, RTL or landing after item {release_seq}, so an abort "
        "would have nowhere planned to go (plan with `mission: {end: loiter}`)",
    )


def accept_plan(data: Any, fleet: FleetConfig, source: str) -> AcceptedPlan:
    """The plan in ``data`` (JSON bytes / text, or a parsed document) for the one vehicle of
    ``fleet`` (the daemon's one-vehicle fleet), its mission picked as ``upload`` picks it.

    Raises FormatError (not a fleet plan, another vehicle's, failed verification) or MissionError
    (no hold, no end item), naming ``source``.
    """
    (config,) = fleet.vehicles
    vehicle_id, autopilot = config.id, config.autopilot
    if isinstance(data, (bytes, str)):
        try:
            data = json.loads(data)
        except (ValueError, UnicodeDecodeError) as exc:
            raise FormatError([Problem(source, "", f"not valid JSON: {exc}")]) from None
    if not isinstance(data, dict):
        raise FormatError([Problem(source, "", "expected a fleet plan (a JSON object)")])
    entries = data.get("vehicles")
    mine = (
        [v for v in entries if isinstance(v, dict) and v.get("id") == vehicle_id]
        if isinstance(entries, list)
        else []
    )
    part = dict(data, vehicles=mine) if mine else data
    plan = fleet_plan_from_dict(part, source)
    if plan.verification:
        raise FormatError(
            [
                Problem(
                    source, "verification", f"the plan failed verification: {plan.verification[0]}"
                )
            ]
        )
    if not mine:
        known = ", ".join(v.id for v in plan.vehicles) or "none"
        raise FormatError(
            [
                Problem(
                    source, "vehicles", f"no vehicle {vehicle_id!r} in this plan (it has: {known})"
                )
            ]
        )
    vehicle = plan.vehicle(vehicle_id)
    if vehicle.mission is None or not vehicle.mission.items:
        raise FormatError([Problem(source, "vehicles[0].mission", "this vehicle has no mission")])
    if autopilot and vehicle.mission.autopilot != autopilot:
        raise FormatError(
            [
                Problem(
                    source,
                    "vehicles[0].mission.autopilot",
                    f"expected a mission for {autopilot} (daemon.yaml), got {vehicle.mission.autopilot}",
                )
            ]
        )
    # the mission as `upload` takes it from a fleet plan: numbered, with the plan's home and
    # max_deviation for the vehicle checks before upload
    mission = resolve_missions(fleet, plan)[vehicle_id]
    items = mission.items
    release_seq = release_item(items, vehicle_id)
    end_seq = end_item(items, release_seq, vehicle_id)
    canonical = json.dumps(part, sort_keys=True, separators=(",", ":")).encode()
    return AcceptedPlan(
        plan_id=hashlib.sha256(canonical).hexdigest()[:16],
        document=part,
        vehicle=vehicle,
        mission=replace(mission, source=source),
        release_seq=release_seq,
        end_seq=end_seq,
    )
