"""QGroundControl .plan files: QGC's loader rules (shared/reference/formats.md §1) one by one,
every sample, and exact round trips of our own items."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import pytest

from clotho_mission.errors import FormatError
from clotho_mission.formats.qgc_plan import (
    format_plan,
    plan_document,
    plan_from_document,
    plan_problems,
    read_plan,
    write_plan,
)
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_DO_JUMP,
    CMD_DO_LAND_START,
    CMD_NAV_LAND,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    Home,
    MissionItem,
)

SAMPLES = Path(__file__).parent / "data" / "formats_samples"
HOME = Home(41.1155, 14.1781, 50.0)
ZONE = ((41.12, 14.19), (41.12, 14.20), (41.13, 14.20), (41.13, 14.19))


def _items(autopilot: str) -> list[MissionItem]:
    body = [
        MissionItem(
            0,
            FRAME_GLOBAL_RELATIVE_ALT,
            CMD_NAV_TAKEOFF,
            param1=15.0,
            x=411155000,
            y=141781000,
            z=50.0,
        ),
        MissionItem(
            0,
            FRAME_MISSION,
            CMD_DO_CHANGE_SPEED,
            param2=18.37,
            param3=-1.0 if autopilot == "ardupilot" else 0.0,
        ),
        MissionItem(
            0,
            FRAME_GLOBAL_RELATIVE_ALT,
            CMD_NAV_LOITER_UNLIM,
            param3=80.0,
            x=411101234,
            y=141700001,
            z=100.0,
        ),
        MissionItem(
            0,
            FRAME_GLOBAL_RELATIVE_ALT,
            CMD_NAV_WAYPOINT,
            param2=9.0,
            x=411167891,
            y=141812345,
            z=100.0,
        ),
        MissionItem(
            0,
            FRAME_GLOBAL_RELATIVE_ALT,
            CMD_NAV_WAYPOINT,
            param2=9.0,
            param4=math.nan,
            x=411198765,
            y=141898765,
            z=100.25,
        ),
        MissionItem(0, FRAME_MISSION, CMD_DO_LAND_START, x=411200000, y=141900000),
        MissionItem(0, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_LAND, x=411210000, y=141910000, z=0.0),
        MissionItem(0, FRAME_MISSION, CMD_NAV_RETURN_TO_LAUNCH),
    ]
    if autopilot == "ardupilot":
        body.insert(0, HOME.as_item())
    return [item.with_seq(i) for i, item in enumerate(body)]


def _doc(autopilot: str = "ardupilot") -> dict[str, Any]:
    return json.loads(
        format_plan(
            plan_document(_items(autopilot), autopilot=autopilot, home=HOME, exclusion_zones=[ZONE])
        )
    )


def _same(
    a: tuple[MissionItem, ...] | list[MissionItem], b: tuple[MissionItem, ...] | list[MissionItem]
) -> bool:
    return len(a) == len(b) and all(x.same_as(y, param_tol=0.0, z_tol_m=0.0) for x, y in zip(a, b))


# -- what we write -----------------------------------------------------------------------------
@pytest.mark.parametrize(("autopilot", "firmware"), [("ardupilot", 3), ("px4", 12)])
def test_our_plan_has_every_section_and_version(autopilot: str, firmware: int):
    doc = _doc(autopilot)
    assert plan_problems(doc) == []
    assert (doc["fileType"], doc["groundStation"], doc["version"]) == ("Plan", "QGroundControl", 1)
    assert doc["geoFence"]["version"] == 2 and doc["rallyPoints"] == {"points": [], "version": 2}
    mission = doc["mission"]
    assert (mission["version"], mission["firmwareType"], mission["vehicleType"]) == (2, firmware, 1)
    assert mission["plannedHomePosition"] == [41.1155, 14.1781, 50]
    assert isinstance(mission["cruiseSpeed"], int) and isinstance(mission["hoverSpeed"], int)
    # QGC numbering: home is 0, so the first item is doJumpId 1 for both autopilots
    assert [i["doJumpId"] for i in mission["items"]] == list(range(1, 9))


def test_altitude_keys_only_on_items_that_fly_to_an_altitude():
    for entry in _doc()["mission"]["items"]:
        has = {"Altitude", "AltitudeMode", "AMSLAltAboveTerrain"} & entry.keys()
        if entry["command"] in (
            CMD_NAV_TAKEOFF,
            CMD_NAV_LOITER_UNLIM,
            CMD_NAV_WAYPOINT,
            CMD_NAV_LAND,
        ):
            assert len(has) == 3
            assert entry["AltitudeMode"] == 1 and entry["Altitude"] == entry["params"][6]
            assert entry["AMSLAltAboveTerrain"] is None
        else:
            assert not has
        assert len(entry["params"]) == 7 and entry["type"] == "SimpleItem"


def _nulls(value: Any, path: str = "") -> list[str]:
    if value is None:
        return [path]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _nulls(v, f"{path}.{k}")]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in _nulls(v, f"{path}[{i}]")]
    return []


def test_null_only_where_qgc_allows_it():
    nulls = _nulls(_doc())
    assert nulls  # NaN yaw and AMSLAltAboveTerrain are there
    for path in nulls:
        assert path.endswith(".AMSLAltAboveTerrain") or ".params[" in path, path


def test_written_like_qt_sorted_keys_four_space_indent(tmp_path: Path):
    path = tmp_path / "uav1.plan"
    write_plan(path, _items("ardupilot"), autopilot="ardupilot")
    text = path.read_text()
    assert text.startswith('{\n    "fileType": "Plan",\n    "geoFence": {')
    assert text == json.dumps(json.loads(text), indent=4, sort_keys=True) + "\n"
    assert "NaN" not in text


def test_zones_become_clockwise_exclusion_polygons():
    polygon = _doc()["geoFence"]["polygons"][0]
    assert polygon["inclusion"] is False and polygon["version"] == 1
    ring = polygon["polygon"]
    area = sum(
        ring[i][1] * ring[(i + 1) % 4][0] - ring[(i + 1) % 4][1] * ring[i][0] for i in range(4)
    )
    assert area < 0  # clockwise in (lon, lat)
    assert all(len(v) == 2 for v in ring)


# -- round trips -----------------------------------------------------------------------------
@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_items_round_trip_exactly(tmp_path: Path, autopilot: str):
    path = tmp_path / "uav1.plan"
    write_plan(path, _items(autopilot), autopilot=autopilot, home=HOME, exclusion_zones=[ZONE])
    loaded = read_plan(path)
    assert loaded.autopilot == autopilot and loaded.home == HOME
    assert _same(loaded.items, _items(autopilot))
    assert loaded.fence_polygons[0][0] is False and len(loaded.fence_polygons[0][1]) == 4
    again = tmp_path / "again.plan"
    write_plan(
        again,
        loaded.items,
        autopilot=autopilot,
        home=loaded.home,
        exclusion_zones=[loaded.fence_polygons[0][1]],
    )
    assert again.read_bytes() == path.read_bytes()


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_do_jump_targets_travel_as_do_jump_ids(autopilot: str):
    items = _items(autopilot)
    target = items[-3].seq
    items.append(
        MissionItem(len(items), FRAME_MISSION, CMD_DO_JUMP, param1=float(target), param2=2.0)
    )
    doc = plan_document(items, autopilot=autopilot, home=HOME)
    jump = doc["mission"]["items"][-1]
    by_id = {e["doJumpId"]: e for e in doc["mission"]["items"]}
    assert by_id[jump["params"][0]]["command"] == items[target].command
    assert _same(plan_from_document(json.loads(format_plan(doc))).items, items)


# -- samples ---------------------------------------------------------------------------------
@pytest.mark.parametrize("sample", sorted(SAMPLES.glob("*.plan")), ids=lambda p: p.name)
def test_every_plan_sample_loads(sample: Path):
    loaded = read_plan(sample)
    doc = json.loads(sample.read_text())
    n = len(doc["mission"]["items"])
    assert len(loaded.items) == n + (1 if loaded.autopilot == "ardupilot" else 0)
    assert loaded.home.lat_deg == doc["mission"]["plannedHomePosition"][0]


def test_arduplane_sample_reads_speeds_terrain_and_home():
    loaded = read_plan(SAMPLES / "qgc_test_ArduPilotSITL-ArduPlane.plan")
    assert loaded.items[0].frame == 0 and loaded.items[0].z == 584.0  # plannedHomePosition
    speed = next(i for i in loaded.items if i.command == CMD_DO_CHANGE_SPEED)
    assert (speed.frame, speed.param1, speed.param2, speed.param3) == (2, 1.0, 18.0, -1.0)
    loiter_turns = loaded.items[4]
    assert loiter_turns.command == 18 and math.isnan(loiter_turns.z)
    assert any("AltitudeMode 3" in w for w in loaded.warnings)


def test_legacy_section_test_plan_loads_with_its_coordinates():
    loaded = read_plan(SAMPLES / "qgc_unittest_SectionTest_legacy.plan")
    assert loaded.autopilot == "px4" and len(loaded.items) == 5
    first = loaded.items[0]
    assert (first.command, first.x, first.y, first.z) == (22, 476331200, -1220907630, 20.0)
    assert loaded.items[3].command == 205 and loaded.items[3].z == 2.0
    assert loaded.fence_polygons == ()  # version-1 fence ignored, as QGC does


def test_fence_sample_keeps_inclusion_and_exclusion_polygons():
    loaded = read_plan(SAMPLES / "qgc_custom_ce_geofence_home_base.plan")
    assert [inc for inc, _ in loaded.fence_polygons] == [True, False]
    assert loaded.fence_polygons[1][1][0] == (38.750552, -77.4971324)


# -- QGC's loader rules, one by one ----------------------------------------------------------
def _set(doc: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    keys = path.split("/")
    target = doc
    for k in keys[:-1]:
        target = target[int(k)] if isinstance(target, list) else target[k]
    last = keys[-1]
    if value is _DELETE:
        del target[last]
    elif isinstance(target, list):
        target[int(last)] = value
    else:
        target[last] = value
    return doc


_DELETE = object()
CASES = [
    (1, lambda d: [d]),
    (2, lambda d: _set(d, "groundStation", _DELETE)),
    (2, lambda d: _set(d, "groundStation", 7)),
    (3, lambda d: _set(d, "fileType", "Mission")),
    (3, lambda d: _set(d, "fileType", _DELETE)),
    (4, lambda d: _set(d, "version", 2)),
    (4, lambda d: _set(d, "version", 0)),
    (4, lambda d: _set(d, "version", "1")),
    (5, lambda d: _set(d, "geoFence", _DELETE)),
    (5, lambda d: _set(d, "rallyPoints", _DELETE)),
    (5, lambda d: _set(d, "mission", [])),
    (6, lambda d: _set(d, "mission/firmwareType", _DELETE)),
    (6, lambda d: _set(d, "mission/plannedHomePosition", [41.0, 14.0])),
    (6, lambda d: _set(d, "mission/items", {})),
    (6, lambda d: _set(d, "mission/globalPlanAltitudeMode", "relative")),
    (7, lambda d: _set(d, "mission/items/0/type", "Waypoint")),
    (7, lambda d: _set(d, "mission/items/0/type", "ComplexItem")),
    (8, lambda d: _set(d, "mission/items/0/autoContinue", 1)),
    (8, lambda d: _set(d, "mission/items/0/params", [0, 0, 0, 0, 0, 0])),
    (8, lambda d: _set(d, "mission/items/0/params/1", "fast")),
    (8, lambda d: _set(d, "mission/items/0/frame", _DELETE)),
    (9, lambda d: _set(d, "mission/items/0/AltitudeMode", _DELETE)),
    (9, lambda d: _set(d, "mission/items/0/Altitude", None)),
    (9, lambda d: _set(d, "mission/items/0/AltitudeMode", None)),
    (11, lambda d: _set(d, "geoFence/version", 3)),
    (11, lambda d: _set(d, "geoFence/polygons/0/version", 2)),
    (11, lambda d: _set(d, "geoFence/polygons/0/inclusion", _DELETE)),
    (11, lambda d: _set(d, "geoFence/polygons/0/polygon/0", [41.1, 14.1, 0])),
    (11, lambda d: _set(d, "geoFence/circles", None)),
    (12, lambda d: _set(d, "rallyPoints/version", 3)),
    (12, lambda d: _set(d, "rallyPoints/points", [[41.1, 14.1]])),
]


@pytest.mark.parametrize(("rule", "mutate"), CASES)
def test_each_qgc_loader_rule_refuses_a_broken_plan(rule: int, mutate: Any):
    problems = plan_problems(mutate(_doc()))
    assert any(p.startswith(f"rule {rule}:") for p in problems), problems
    with pytest.raises(FormatError):
        plan_from_document(mutate(_doc()), file="x.plan")


def test_do_jump_to_a_missing_id_is_rule_10():
    doc = _doc()
    doc["mission"]["items"].append(
        {
            "autoContinue": True,
            "command": 177,
            "doJumpId": 99,
            "frame": 2,
            "params": [42, 1, 0, 0, 0, 0, 0],
            "type": "SimpleItem",
        }
    )
    assert any(
        p.startswith("rule 10:") and "Could not find doJumpId: 42" in p for p in plan_problems(doc)
    )


def test_version_1_fence_and_rally_sections_are_ignored_like_qgc():
    doc = _set(
        _set(_doc(), "geoFence", {"polygon": [], "version": 1}),
        "rallyPoints",
        {"points": [], "version": 1},
    )
    assert plan_problems(doc) == []


def test_altitude_keys_on_a_non_altitude_command_are_not_checked():
    doc = _set(_doc(), "mission/items/1/Altitude", "ignored")  # DO_CHANGE_SPEED
    assert plan_problems(doc) == []


def test_read_plan_names_the_file_for_bad_json_and_bad_content(tmp_path: Path):
    bad = tmp_path / "bad.plan"
    bad.write_text('{"fileType": "Plan",\n "version": }')
    with pytest.raises(FormatError) as err:
        read_plan(bad)
    assert err.value.problems[0].key == "line 2" and "not valid JSON" in str(err.value)
    wrong = tmp_path / "wrong.plan"
    wrong.write_text(json.dumps(_set(_doc(), "version", 2)))
    with pytest.raises(FormatError, match="newer than current supported version 1"):
        read_plan(wrong)


def test_writer_refuses_an_item_without_an_altitude():
    items = _items("ardupilot")
    items[4] = MissionItem(4, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_WAYPOINT, x=1, y=1, z=math.nan)
    with pytest.raises(ValueError, match="finite altitude"):
        plan_document(items, autopilot="ardupilot")


def test_a_null_home_loads_with_a_placeholder_item_0():
    doc = _set(_doc(), "mission/plannedHomePosition", [None, None, None])
    assert plan_problems(doc) == []  # null is allowed there (QGC reads NaN)
    loaded = plan_from_document(doc, file="x.plan")
    assert (loaded.items[0].x, loaded.items[0].y, loaded.items[0].frame) == (0, 0, 0)
    assert math.isnan(loaded.home.lat_deg) and "placeholder" in loaded.warnings[0]
    assert _same(loaded.items[1:], _items("ardupilot")[1:])
