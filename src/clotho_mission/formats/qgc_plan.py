"""QGroundControl ``.plan`` files (JSON), written as QGC writes them and read with QGC's own loader
rules (QGC ``PlanMasterController`` / ``MissionController``, summarised with sources in the
project's reference shared/reference/formats.md §1).

Writer: the top level ``fileType: "Plan"``, ``groundStation: "QGroundControl"``, ``version: 1``
and all three sections — ``mission`` (version 2, ``firmwareType`` 3 for ArduPilot / 12 for PX4,
``vehicleType`` 1 fixed wing, integer ``cruiseSpeed`` / ``hoverSpeed`` so Mission Planner's
int-typed reader accepts them too, ``globalPlanAltitudeMode`` 1 relative, ``plannedHomePosition``
[lat, lon, alt AMSL], ``items``), ``geoFence`` (version 2; no-fly zones become exclusion
polygons, version 1, ``[lat, lon]`` vertices, clockwise as QGC's dev guide draws them) and
``rallyPoints`` (version 2). Keys sorted, 4-space indent, as Qt writes. Every item is a
``SimpleItem`` with 7 ``params``; ``doJumpId`` is QGC's sequence number (home = 0). Items that fly
to an altitude also carry ``Altitude`` (a number), ``AltitudeMode`` (a number, from the frame) and
``AMSLAltAboveTerrain`` (null). ``null`` appears only where QGC allows it: in ``params`` (a NaN)
and ``AMSLAltAboveTerrain``.

Reader: :func:`plan_problems` checks a document against QGC's loader rules (numbered below and in
shared/reference/formats.md §1.1-1.5) and :func:`read_plan` refuses a file that breaks any of them,
naming each problem; legacy items (``coordinate`` + 4 ``params``, QGC's "V2" item format, e.g. the
SectionTest sample) are converted as QGC converts them, and version-1 fence / rally sections are
ignored as QGC ignores them.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from clotho_mission.errors import FormatError, Problem
from clotho_mission.formats.atomic import write_text_atomic
from clotho_mission.formats.qgc_plan_rules import (
    FENCE_POLYGON_VERSION,
    GEOFENCE_VERSION,
    MISSION_VERSION,
    PLAN_FILE_VERSION,
    RALLY_VERSION,
    is_number,
    plan_problems,
)
from clotho_mission.mission.items import (
    ALTITUDE_COMMANDS,
    CMD_DO_JUMP,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_GLOBAL_TERRAIN_ALT,
    FRAME_GLOBAL_TERRAIN_ALT_INT,
    Home,
    MissionItem,
)

#: MAV_AUTOPILOT values QGC stores as ``firmwareType``
FIRMWARE_TYPE = {"ardupilot": 3, "px4": 12}
#: MAV_TYPE_FIXED_WING
VEHICLE_TYPE_FIXED_WING = 1

#: QGC AltitudeMode by MAV_FRAME (1 relative, 2 absolute, 4 terrain frame)
_ALTITUDE_MODE = {
    FRAME_GLOBAL_RELATIVE_ALT: 1,
    FRAME_GLOBAL_RELATIVE_ALT_INT: 1,
    FRAME_GLOBAL: 2,
    FRAME_GLOBAL_INT: 2,
    FRAME_GLOBAL_TERRAIN_ALT: 4,
    FRAME_GLOBAL_TERRAIN_ALT_INT: 4,
}

LatLon = tuple[float, float]


@dataclass(frozen=True)
class PlanFile:
    """A loaded ``.plan``: home, items numbered for ``autopilot`` (ArduPilot: item 0 is home;
    PX4: no home item), and what else the file said."""

    home: Home
    items: tuple[MissionItem, ...]
    autopilot: str
    firmware_type: int
    vehicle_type: int | None
    cruise_speed_ms: float | None
    #: geofence polygons as (inclusion, [(lat, lon), ...])
    fence_polygons: tuple[tuple[bool, tuple[LatLon, ...]], ...] = ()
    #: things that loaded but need the operator's attention (e.g. terrain-computed altitudes)
    warnings: tuple[str, ...] = ()


# -- writing ---------------------------------------------------------------------------------
def _number(value: float) -> float | int | None:
    """A JSON number as Qt writes it: integral values without ".0"; NaN as null (params only)."""
    if math.isnan(value):
        return None
    if math.isinf(value):
        raise ValueError("a .plan cannot hold an infinite value")
    if value == int(value) and abs(value) < 2**53:
        return int(value)
    return float(value)


def _simple_item(
    item: MissionItem, do_jump_id: int, jump_target_ids: dict[int, int]
) -> dict[str, Any]:
    params: list[float | int | None] = [_number(p) for p in item.param_list]
    if item.command == CMD_DO_JUMP:
        # .plan DO_JUMP targets are doJumpIds, QGC maps them back to sequence numbers on load
        target = int(item.param1)
        if target not in jump_target_ids:
            raise ValueError(
                f"DO_JUMP at seq {item.seq} targets seq {target}, which is not in the mission"
            )
        params[0] = jump_target_ids[target]
    out: dict[str, Any] = {
        "autoContinue": bool(item.autocontinue),
        "command": int(item.command),
        "doJumpId": do_jump_id,
        "frame": int(item.frame),
        "params": params,
        "type": "SimpleItem",
    }
    if item.command in ALTITUDE_COMMANDS:
        if not math.isfinite(item.z):
            raise ValueError(f"item {item.seq} ({item.command_name}) needs a finite altitude")
        out["AMSLAltAboveTerrain"] = None
        out["Altitude"] = _number(item.z)
        out["AltitudeMode"] = _ALTITUDE_MODE.get(item.frame, 2)
    return out


def _clockwise(ring: list[LatLon]) -> list[LatLon]:
    # shoelace in (lon, lat): positive area = counter-clockwise seen from above
    area = sum(
        (ring[i][1] * ring[(i + 1) % len(ring)][0] - ring[(i + 1) % len(ring)][1] * ring[i][0])
        for i in range(len(ring))
    )
    return ring[::-1] if area > 0 else ring


def plan_document(
    items: tuple[MissionItem, ...] | list[MissionItem],
    *,
    autopilot: str,
    home: Home | None = None,
    cruise_speed_ms: float = 15.0,
    hover_speed_ms: float = 5.0,
    vehicle_type: int = VEHICLE_TYPE_FIXED_WING,
    exclusion_zones: tuple[tuple[LatLon, ...], ...] | list[tuple[LatLon, ...]] = (),
) -> dict[str, Any]:
    """The .plan JSON document for one vehicle's items.

    ArduPilot items start with the home item (seq 0), which becomes ``plannedHomePosition``;
    PX4 items have no home item, so ``home`` is required. ``exclusion_zones`` are rings of
    (lat, lon) written as exclusion fence polygons.
    """
    if autopilot not in FIRMWARE_TYPE:
        raise ValueError(f"unknown autopilot {autopilot!r}")
    items = list(items)
    if autopilot == "ardupilot":
        if not items or items[0].seq != 0:
            raise ValueError("an ArduPilot mission starts with its home item (seq 0)")
        home = home if home is not None else Home.from_item(items[0])
        body = items[1:]
        offset = 0  # QGC numbering equals ArduPilot's: home is 0
    else:
        if home is None:
            raise ValueError("a PX4 mission has no home item: pass home=")
        body = items
        offset = 1  # QGC counts the planned home as 0
    jump_ids = {item.seq: item.seq + offset for item in body}
    mission_items = [_simple_item(item, item.seq + offset, jump_ids) for item in body]
    polygons = []
    for ring in exclusion_zones:
        vertices = _clockwise([(float(lat), float(lon)) for lat, lon in ring])
        if len(vertices) < 3:
            raise ValueError("a fence polygon needs at least 3 vertices")
        polygons.append(
            {
                "inclusion": False,
                "polygon": [[_number(lat), _number(lon)] for lat, lon in vertices],
                "version": FENCE_POLYGON_VERSION,
            }
        )
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": polygons, "version": GEOFENCE_VERSION},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": int(round(cruise_speed_ms)),
            "firmwareType": FIRMWARE_TYPE[autopilot],
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": int(round(hover_speed_ms)),
            "items": mission_items,
            "plannedHomePosition": [
                _number(home.lat_deg),
                _number(home.lon_deg),
                _number(home.alt_m),
            ],
            "vehicleType": vehicle_type,
            "version": MISSION_VERSION,
        },
        "rallyPoints": {"points": [], "version": RALLY_VERSION},
        "version": PLAN_FILE_VERSION,
    }


def format_plan(document: dict[str, Any]) -> str:
    """Serialise as Qt does: sorted keys, 4-space indent; NaN is never written (``null`` only)."""
    return json.dumps(document, indent=4, sort_keys=True, allow_nan=False) + "\n"


def write_plan(
    path: str | os.PathLike[str],
    items: tuple[MissionItem, ...] | list[MissionItem],
    *,
    autopilot: str,
    home: Home | None = None,
    cruise_speed_ms: float = 15.0,
    exclusion_zones: tuple[tuple[LatLon, ...], ...] | list[tuple[LatLon, ...]] = (),
) -> None:
    """Write one vehicle's ``.plan`` atomically (see :func:`plan_document`)."""
    document = plan_document(
        items,
        autopilot=autopilot,
        home=home,
        cruise_speed_ms=cruise_speed_ms,
        exclusion_zones=exclusion_zones,
    )
    write_text_atomic(path, format_plan(document))


# -- QGC's loader rules ----------------------------------------------------------------------
def _f(value: object) -> float:
    return math.nan if value is None else float(value)  # type: ignore[arg-type]


def plan_from_document(
    document: Any, *, file: str = "<plan>", autopilot: str | None = None
) -> PlanFile:
    """Items from a parsed .plan document; raises :class:`FormatError` listing QGC-rule problems.

    ``autopilot`` decides the numbering (default: from ``firmwareType``, 12 = PX4, else ArduPilot).
    """
    problems = plan_problems(document)
    if problems:
        raise FormatError([Problem(file, "", p) for p in problems])
    mission = document["mission"]
    firmware = int(mission["firmwareType"])
    if autopilot is None:
        autopilot = "px4" if firmware == FIRMWARE_TYPE["px4"] else "ardupilot"
    if autopilot not in FIRMWARE_TYPE:
        raise ValueError(f"unknown autopilot {autopilot!r}")
    lat, lon, alt = (_f(v) for v in mission["plannedHomePosition"])
    home = Home(lat, lon, alt)
    warnings = []
    offset = 1 if autopilot == "ardupilot" else 0  # seq of the first item after home
    raw: list[tuple[int | None, MissionItem]] = []
    for i, entry in enumerate(mission["items"]):
        if "coordinate" in entry:  # legacy V2 item: 4 params + coordinate
            params = [*entry["params"], *entry["coordinate"]]
        else:
            params = list(entry["params"])
        p = [_f(v) for v in params]
        frame = int(entry["frame"])
        command = int(entry["command"])
        if command in ALTITUDE_COMMANDS and math.isnan(p[6]):
            mode = entry.get("AltitudeMode")
            warnings.append(
                f"{file}: mission.items[{i}]: altitude unset (AltitudeMode {mode}: QGC computes it from "
                "terrain data); the vehicle will refuse this item until it has an altitude"
            )
        item = MissionItem.from_param_list(
            i + offset, frame, command, p, autocontinue=bool(entry["autoContinue"])
        )
        jump_id = int(entry["doJumpId"]) if is_number(entry.get("doJumpId")) else None
        raw.append((jump_id, item))
    by_jump_id = {jid: item.seq for jid, item in raw if jid is not None}
    items = []
    for _, item in raw:
        if item.command == CMD_DO_JUMP:
            item = replace(item, param1=float(by_jump_id[int(item.param1)]))
        items.append(item)
    if autopilot == "ardupilot":
        if all(math.isfinite(v) for v in (home.lat_deg, home.lon_deg, home.alt_m)):
            items.insert(0, home.as_item())
        else:
            # QGC reads a null home as "not set"; ArduPilot replaces item 0 by its own home anyway
            warnings.append(
                f"{file}: mission.plannedHomePosition is not set; item 0 (home) is a placeholder at "
                "0, 0 that ArduPilot replaces with its own home"
            )
            items.insert(0, Home(0.0, 0.0, 0.0).as_item())
    fence = document["geoFence"]
    polygons: list[tuple[bool, tuple[LatLon, ...]]] = []
    if fence.get("version") == GEOFENCE_VERSION:
        for poly in fence["polygons"]:
            ring = tuple((float(v[0]), float(v[1])) for v in poly["polygon"])
            polygons.append((bool(poly["inclusion"]), ring))
    cruise = mission.get("cruiseSpeed")
    vehicle_type = mission.get("vehicleType")
    return PlanFile(
        home=home,
        items=tuple(items),
        autopilot=autopilot,
        firmware_type=firmware,
        vehicle_type=int(vehicle_type) if is_number(vehicle_type) else None,
        cruise_speed_ms=float(cruise) if is_number(cruise) else None,
        fence_polygons=tuple(polygons),
        warnings=tuple(warnings),
    )


def read_plan(path: str | os.PathLike[str], *, autopilot: str | None = None) -> PlanFile:
    """Load a QGroundControl ``.plan`` file (see :func:`plan_from_document`)."""
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise FormatError.single(name, "", f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise FormatError.single(
            name, "", f"not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError.single(name, f"line {exc.lineno}", f"not valid JSON: {exc.msg}") from None
    return plan_from_document(document, file=name, autopilot=autopilot)


__all__ = [
    "FIRMWARE_TYPE",
    "PlanFile",
    "format_plan",
    "plan_document",
    "plan_from_document",
    "plan_problems",
    "read_plan",
    "write_plan",
]
