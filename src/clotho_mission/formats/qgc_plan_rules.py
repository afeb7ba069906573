"""QGroundControl's loader rules for ``.plan`` files, one check per rule (QGC
``PlanMasterController::loadFromJson`` / ``MissionController::load`` / ``GeoFenceController`` /
``RallyPointController``; summarised with sources in shared/reference/formats.md §1.1-1.5).

:func:`plan_problems` names every rule a document breaks; :mod:`clotho_mission.formats.qgc_plan`
refuses a file that breaks any. Kept apart from the writer and reader so that each rule reads
beside its number.
"""

from __future__ import annotations

from typing import Any, TypeGuard

from clotho_mission.mission.items import ALTITUDE_COMMANDS, CMD_DO_JUMP

PLAN_FILE_VERSION = 1
MISSION_VERSION = 2
GEOFENCE_VERSION = 2
FENCE_POLYGON_VERSION = 1
RALLY_VERSION = 2


def is_number(v: object) -> TypeGuard[float]:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _num_or_null(v: object) -> bool:
    return v is None or is_number(v)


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
        if not is_number(item.get(key)):
            out.append(f"rule 8: {where}.{key} is required and must be a number")
    if not isinstance(item.get("autoContinue"), bool):
        out.append(f"rule 8: {where}.autoContinue is required and must be true or false")
    if "doJumpId" in item and not is_number(item["doJumpId"]):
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
    if is_number(command) and int(command) in ALTITUDE_COMMANDS:
        keys = ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain")
        present = [k for k in keys if k in item]
        if present and len(present) != 3:
            missing = [k for k in keys if k not in item]
            out.append(
                f"rule 9: {where}: {', '.join(missing)} required when {present[0]} is present"
            )
        if "AltitudeMode" in item and not is_number(item["AltitudeMode"]):
            out.append(f"rule 9: {where}.AltitudeMode must be a number")
        if "Altitude" in item and not is_number(item["Altitude"]):
            out.append(f"rule 9: {where}.Altitude must be a number")
        if "AMSLAltAboveTerrain" in item and not _num_or_null(item["AMSLAltAboveTerrain"]):
            out.append(f"rule 9: {where}.AMSLAltAboveTerrain must be a number or null")
    if is_number(command) and int(command) == CMD_DO_JUMP and isinstance(params, list) and params:
        target = params[0]
        if not is_number(target) or int(target) not in do_jump_ids:
            out.append(f"rule 10: {where}: Could not find doJumpId: {target}")
    return out


def _fence_problems(fence: dict[str, Any]) -> list[str]:
    version = fence.get("version")
    if version is None or version == 1:
        return []  # rule 11: QGC silently ignores a version-1 (or unversioned) fence
    out = []
    if not is_number(version) or version != GEOFENCE_VERSION:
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
            isinstance(v, list) and len(v) == 2 and all(is_number(c) for c in v) for v in vertices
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
            and is_number(c.get("radius"))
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
    if not is_number(version) or version != RALLY_VERSION:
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
    if not is_number(version):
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
        if not is_number(mission.get("firmwareType")):
            out.append("rule 6: mission.firmwareType is required and must be a number")
        home = mission.get("plannedHomePosition")
        if not (isinstance(home, list) and len(home) == 3 and all(_num_or_null(v) for v in home)):
            out.append("rule 6: mission.plannedHomePosition must be [lat, lon, alt]")
        for key in ("globalPlanAltitudeMode", "vehicleType"):
            if key in mission and not is_number(mission[key]):
                out.append(f"rule 6: mission.{key} must be a number")
        items = mission.get("items")
        if not isinstance(items, list):
            out.append("rule 6: mission.items is required and must be an array")
        else:
            ids = {
                int(it["doJumpId"])
                for it in items
                if isinstance(it, dict) and is_number(it.get("doJumpId"))
            }
            for i, item in enumerate(items):
                out.extend(_item_problems(i, item, ids))
    if "geoFence" in sections:
        out.extend(_fence_problems(sections["geoFence"]))
    if "rallyPoints" in sections:
        out.extend(_rally_problems(sections["rallyPoints"]))
    return out


# -- reading ---------------------------------------------------------------------------------
