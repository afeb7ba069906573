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
from typing import Any, TypeGuard

from clotho_mission.errors import FormatError, Problem
from clotho_mission.formats.atomic import write_text_atomic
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

PLAN_FILE_VERSION = 1
MISSION_VERSION = 2
GEOFENCE_VERSION = 2
FENCE_POLYGON_VERSION = 1
RALLY_VERSION = 2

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
def _is_num(v: object) -> TypeGuard[float]:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _num_or_null(v: object) -> bool:
    return v is None or _is_num(v)


def _item_problems(i: int, item: object, do_jump_ids: set[int]) -> list[str]:
    where = f"mission.items[{i}]"
    if not isinstance(item, dict):
        return [f"rule 7: {where} is not an object"]
    kind = item.get("type")
    if not isinstance(kind, str):
        return [f"rule 7: {where}.type is required and must be a string"]
    if kind == "ComplexItem":
        return [
            f"rule 7: {where} is a ComplexItem ({item.get('complexItemType')!r}); only SimpleItems are "
            "supported (in QGC, save the plan after converting the pattern, or export .waypoints)"
        ]
    if kind != "SimpleItem":
        return [f"rule 7: {where}: Unknown item type: {kind}"]
    out = []
    for key in ("frame", "command"):
        if not _is_num(item.get(key)):
            out.append(f"rule 8: {where}.{key} is required and must be a number")
    if not isinstance(item.get("autoContinue"), bool):
        out.append(f"rule 8: {where}.autoContinue is required and must be true or false")
    if "doJumpId" in item and not _is_num(item["doJumpId"]):
        out.append(f"rule 8: {where}.doJumpId must be a number")
    params = item.get("params")
    legacy = "coordinate" in item
    if not isinstance(params, list):
        out.append(f"rule 8: {where}.params is required and must be an array")
    elif legacy:
        coordinate = item["coordinate"]
        if len(params) != 4 or not isinstance(coordinate, list) or len(coordinate) != 3:
            out.append(f"rule 8: {where}: a legacy item needs 4 params and a 3-value coordinate")
    elif len(params) != 7:
        out.append(f"rule 8: {where}.params must contain 7 values, has {len(params)}")
    if isinstance(params, list):
        for k, p in enumerate(params[:4]):
            if not _num_or_null(p):
                out.append(f"rule 8: {where}.params[{k}] must be a number or null")
        for k, p in enumerate(params[4:7], start=4):
            if not _num_or_null(p):
                out.append(f"rule 8: {where}.params[{k}] must be a number or null")
    command = item.get("command")
    if _is_num(command) and int(command) in ALTITUDE_COMMANDS:
        keys = ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain")
        present = [k for k in keys if k in item]
        if present and len(present) != 3:
            missing = [k for k in keys if k not in item]
            out.append(
                f"rule 9: {where}: {', '.join(missing)} required when {present[0]} is present"
            )
        if "AltitudeMode" in item and not _is_num(item["AltitudeMode"]):
            out.append(f"rule 9: {where}.AltitudeMode must be a number")
        if "Altitude" in item and not _is_num(item["Altitude"]):
            out.append(f"rule 9: {where}.Altitude must be a number")
        if "AMSLAltAboveTerrain" in item and not _num_or_null(item["AMSLAltAboveTerrain"]):
            out.append(f"rule 9: {where}.AMSLAltAboveTerrain must be a number or null")
    if _is_num(command) and int(command) == CMD_DO_JUMP and isinstance(params, list) and params:
        target = params[0]
        if not _is_num(target) or int(target) not in do_jump_ids:
            out.append(f"rule 10: {where}: Could not find doJumpId: {target}")
    return out


def _fence_problems(fence: dict[str, Any]) -> list[str]:
    version = fence.get("version")
    if version is None or version == 1:
        return []  # rule 11: QGC silently ignores a version-1 (or unversioned) fence
    out = []
    if not _is_num(version) or version != GEOFENCE_VERSION:
        return [f"rule 11: geoFence: GeoFence supports version 2, got {version!r}"]
    for key in ("circles", "polygons"):
        if not isinstance(fence.get(key), list):
            out.append(f"rule 11: geoFence.{key} is required and must be an array")
    for k, poly in enumerate(fence.get("polygons") or []):
        where = f"geoFence.polygons[{k}]"
        if not isinstance(poly, dict):
            out.append(f"rule 11: {where}: GeoFence polygon not stored as object")
            continue
        if poly.get("version") != FENCE_POLYGON_VERSION:
            out.append(f"rule 11: {where}: GeoFence Polygon only supports version 1")
        if not isinstance(poly.get("inclusion"), bool):
            out.append(f"rule 11: {where}.inclusion is required and must be true or false")
        vertices = poly.get("polygon")
        if not isinstance(vertices, list) or not all(
            isinstance(v, list) and len(v) == 2 and all(_is_num(c) for c in v) for v in vertices
        ):
            out.append(f"rule 11: {where}.polygon must be an array of [lat, lon] pairs")
    for k, circle in enumerate(fence.get("circles") or []):
        where = f"geoFence.circles[{k}]"
        if not isinstance(circle, dict):
            out.append(f"rule 11: {where}: GeoFence circle not stored as object")
            continue
        if not isinstance(circle.get("inclusion"), bool):
            out.append(f"rule 11: {where}.inclusion is required and must be true or false")
        c = circle.get("circle")
        if not (
            isinstance(c, dict)
            and isinstance(c.get("center"), list)
            and len(c["center"]) == 2
            and _is_num(c.get("radius"))
        ):
            out.append(f"rule 11: {where}.circle needs center [lat, lon] and radius")
    if "breachReturn" in fence:
        br = fence["breachReturn"]
        if not (isinstance(br, list) and len(br) == 3):
            out.append("rule 11: geoFence.breachReturn must be [lat, lon, alt]")
    return out


def _rally_problems(rally: dict[str, Any]) -> list[str]:
    version = rally.get("version")
    if version == 1:
        return []  # rule 12: QGC silently ignores version-1 rally points
    if not _is_num(version) or version != RALLY_VERSION:
        return [f"rule 12: rallyPoints: Rally Points supports version 2, got {version!r}"]
    points = rally.get("points")
    if not isinstance(points, list):
        return ["rule 12: rallyPoints.points is required and must be an array"]
    return [
        f"rule 12: rallyPoints.points[{k}] must be [lat, lon, alt]"
        for k, p in enumerate(points)
        if not (isinstance(p, list) and len(p) == 3)
    ]


def plan_problems(document: object) -> list[str]:
    """Everything QGroundControl's ``.plan`` loader would refuse in ``document``.

    (QGC's loader rules, shared/reference/formats.md §1.)

    1. the root is a JSON object;
    2. ``groundStation`` is required and a string (its value is not checked);
    3. ``fileType`` is required, a string, and equals ``"Plan"``;
    4. ``version`` is required, a number, and equals 1 (< 1 "no longer supported", > 1 "newer");
    5. ``mission``, ``geoFence`` and ``rallyPoints`` are all required objects;
    6. ``mission.firmwareType`` is a required number, ``mission.plannedHomePosition`` a required
       array of exactly 3 numbers or nulls, ``mission.items`` a required array,
       ``globalPlanAltitudeMode`` and ``vehicleType`` numbers when present;
    7. every item has a string ``type``, ``"SimpleItem"`` (``"ComplexItem"`` is QGC-only);
    8. a SimpleItem has numbers ``frame`` and ``command``, a boolean ``autoContinue``, an optional
       number ``doJumpId``, and ``params`` with exactly 7 numbers-or-nulls (or, legacy, 4 params
       and a 3-value ``coordinate``);
    9. for commands with an altitude: ``AltitudeMode``, ``Altitude`` and ``AMSLAltAboveTerrain``
       all three or none; the first two numbers, the third a number or null;
    10. a DO_JUMP's ``params[0]`` is the ``doJumpId`` of an item of the plan;
    11. ``geoFence``: version 1 or missing is ignored; otherwise version 2, ``circles`` and
        ``polygons`` arrays of objects, polygons version 1 with a boolean ``inclusion`` and
        [lat, lon] vertices, circles with ``inclusion`` and a center/radius;
    12. ``rallyPoints``: version 1 is ignored; otherwise version 2 and ``points`` of [lat, lon, alt].
    """
    if not isinstance(document, dict):
        return ["rule 1: the file is not a JSON object"]
    out = []
    if not isinstance(document.get("groundStation"), str):
        out.append("rule 2: groundStation is required and must be a string")
    file_type = document.get("fileType")
    if not isinstance(file_type, str):
        out.append("rule 3: fileType is required and must be a string")
    elif file_type != "Plan":
        out.append(f"rule 3: Incorrect file type key expected:Plan actual:{file_type}")
    version = document.get("version")
    if not _is_num(version):
        out.append("rule 4: version is required and must be a number")
    elif version < PLAN_FILE_VERSION:
        out.append(f"rule 4: File version {version} is no longer supported")
    elif version > PLAN_FILE_VERSION:
        out.append(f"rule 4: File version {version} is newer than current supported version 1")
    sections = {}
    for key in ("mission", "geoFence", "rallyPoints"):
        value = document.get(key)
        if not isinstance(value, dict):
            out.append(f"rule 5: {key} is required and must be an object")
        else:
            sections[key] = value
    mission = sections.get("mission")
    if mission is not None:
        if not _is_num(mission.get("firmwareType")):
            out.append("rule 6: mission.firmwareType is required and must be a number")
        home = mission.get("plannedHomePosition")
        if not (isinstance(home, list) and len(home) == 3 and all(_num_or_null(v) for v in home)):
            out.append("rule 6: mission.plannedHomePosition must be [lat, lon, alt]")
        for key in ("globalPlanAltitudeMode", "vehicleType"):
            if key in mission and not _is_num(mission[key]):
                out.append(f"rule 6: mission.{key} must be a number")
        items = mission.get("items")
        if not isinstance(items, list):
            out.append("rule 6: mission.items is required and must be an array")
        else:
            ids = {
                int(it["doJumpId"])
                for it in items
                if isinstance(it, dict) and _is_num(it.get("doJumpId"))
            }
            for i, item in enumerate(items):
                out.extend(_item_problems(i, item, ids))
    if "geoFence" in sections:
        out.extend(_fence_problems(sections["geoFence"]))
    if "rallyPoints" in sections:
        out.extend(_rally_problems(sections["rallyPoints"]))
    return out


# -- reading ---------------------------------------------------------------------------------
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
        jump_id = int(entry["doJumpId"]) if _is_num(entry.get("doJumpId")) else None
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
        vehicle_type=int(vehicle_type) if _is_num(vehicle_type) else None,
        cruise_speed_ms=float(cruise) if _is_num(cruise) else None,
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
