"""Bad scenario files: every mistake is named with its file, key path and what was expected.

Each case starts from a small valid scenario, breaks one thing and asserts the exact file and key
path of the problem and the essential words of its message. None may raise anything but
ScenarioError (the CLI turns that into `error: ...` and exit status 2, never a traceback).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from tests.scenario_doc import SQUARE, scenario_doc, write_doc

from clotho_mission.errors import Problem, ScenarioError
from clotho_mission.scenario.loader import load_scenario


def edit(fn: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    doc = scenario_doc()
    fn(doc)
    return doc


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    """An edit that sets a dotted path (list indices as numbers), e.g. 'vehicles.1.altitude'."""

    def fn(doc: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node: Any = doc
        for part in parents:
            node = node[int(part)] if part.isdigit() else node[part]
        node[int(last) if last.isdigit() else last] = value

    return fn


def _del(path: str) -> Callable[[dict[str, Any]], None]:
    def fn(doc: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node: Any = doc
        for part in parents:
            node = node[int(part)] if part.isdigit() else node[part]
        del node[last]

    return fn


def _both(*fns: Callable[[dict[str, Any]], None]) -> Callable[[dict[str, Any]], None]:
    def fn(doc: dict[str, Any]) -> None:
        for f in fns:
            f(doc)

    return fn


# (case id, document edit, key path, words the message must contain)
CASES: list[tuple[str, Callable[[dict[str, Any]], None], str, list[str]]] = [
    ("heading_word", _set("vehicles.1.start_heading", "north"), "vehicles[1].start_heading",
     ['expected degrees in [0, 360), got "north"']),
    ("heading_360", _set("vehicles.0.goal_heading", 360), "vehicles[0].goal_heading",
     ["expected degrees in [0, 360), got 360"]),
    ("heading_negative", _set("vehicles.0.start_heading", -45), "vehicles[0].start_heading",
     ["[0, 360)", "got -45"]),
    ("cruise_above_max", _set("aircraft.speed.cruise", 30), "aircraft.speed.cruise",
     ["expected cruise within [min, max] = [5, 25] m/s, got 30"]),
    ("min_above_max", _set("aircraft.speed.min", 30), "aircraft.speed.max",
     ["expected max >= min = 30 m/s, got 25"]),
    ("speed_zero", _set("aircraft.speed.min", 0), "aircraft.speed.min",
     ["expected a speed in m/s > 0, got 0"]),
    ("speed_quoted", _set("aircraft.speed.max", "25"), "aircraft.speed.max",
     ['expected a speed in m/s > 0, got "25"']),
    ("accel_min_positive", _set("aircraft.accel.min", 2), "aircraft.accel.min",
     ["expected an acceleration in m/s^2 < 0, got 2"]),
    ("accel_max_negative", _set("aircraft.accel.max", -1), "aircraft.accel.max",
     ["m/s^2 > 0", "got -1"]),
    ("radius_negative", _set("aircraft.min_turn_radius", -260), "aircraft.min_turn_radius",
     ["expected a distance in metres > 0, got -260"]),
    ("roll_rate_zero", _set("aircraft.bank_rate_max_deg_s", 0), "aircraft.bank_rate_max_deg_s",
     ["expected a roll rate in deg/s > 0, got 0"]),
    ("bank_90", _both(_del("aircraft.min_turn_radius"), _set("aircraft.bank_max_deg", 90)),
     "aircraft.bank_max_deg", ["expected a bank angle in degrees in (0, 90), got 90"]),
    ("radius_and_bank", _set("aircraft.bank_max_deg", 30), "aircraft",
     ["expected one of min_turn_radius and bank_max_deg, got both"]),
    ("no_turn_spec", _del("aircraft.min_turn_radius"), "aircraft.min_turn_radius",
     ["required key is missing", "bank_max_deg"]),
    ("missing_roll_rate", _del("aircraft.bank_rate_max_deg_s"), "aircraft.bank_rate_max_deg_s",
     ["required key is missing"]),
    ("override_breaks_one_vehicle", _set("vehicles.1.aircraft", {"speed": {"cruise": 40}}),
     "vehicles[1].aircraft.speed.cruise", ["expected cruise within [min, max] = [5, 25] m/s, got 40"]),
    ("override_unknown_key", _set("vehicles.0.aircraft", {"sped": {"max": 30}}),
     "vehicles[0].aircraft.sped", ['unknown key "sped"', 'did you mean "speed"?']),
    ("safety_distance_negative", _set("deconfliction.safety_distance", -20),
     "deconfliction.safety_distance", ["expected a distance in metres > 0, got -20"]),
    ("priority_unknown_id", _set("deconfliction.priority", ["uav1", "uav3"]),
     "deconfliction.priority[1]", ['expected a vehicle id (uav1, uav2), got "uav3"', 'did you mean "uav2"?']),
    ("priority_twice", _set("deconfliction.priority", ["uav2", "uav2"]),
     "deconfliction.priority[1]", ['expected each vehicle once, got "uav2" a second time']),
    ("arrival_typo", _set("deconfliction.arrival", "simultanous"), "deconfliction.arrival",
     ['expected one of simultaneous, cruise, got "simultanous"', 'did you mean "simultaneous"?']),
    ("altitude_layer_negative", _set("deconfliction.altitude_layers", [100, -30]),
     "deconfliction.altitude_layers[1]", ["expected an altitude above home in metres > 0, got -30"]),
    ("altitude_layer_twice", _set("deconfliction.altitude_layers", [100, 130, 100]),
     "deconfliction.altitude_layers[2]", ["expected distinct altitudes, got 100 twice"]),
    ("time_limit_zero", _set("deconfliction.time_limit_s", 0), "deconfliction.time_limit_s",
     ["expected a time in seconds > 0, got 0"]),
    ("unknown_top_key", _set("vehicle", []), "vehicle", ['unknown key "vehicle"', 'did you mean "vehicles"?']),
    ("unknown_key_alias", _set("vehicles.0.start", {"x": 0, "north": 0}), "vehicles[0].start.x",
     ['unknown key "x"', 'did you mean "east"?']),
    ("unknown_key_no_match", _set("planner.zzz", 1), "planner.zzz",
     ['unknown key "zzz"', "expected one of: grid_points, directions, margin, corner_routes, tangent_routes, refine"]),
    ("mixed_position", _set("vehicles.0.goal", {"east": 2000, "lat": 41.2}), "vehicles[0].goal",
     ["expected a position {lat: .., lon: ..} or {east: .., north: ..}", '"east": 2000']),
    ("half_position", _set("vehicles.0.goal", {"east": 2000}), "vehicles[0].goal",
     ["expected a position", "got {\"east\": 2000}"]),
    ("latitude_range", _set("vehicles.0.start", {"lat": 141.1, "lon": 14.2}), "vehicles[0].start.lat",
     ["expected latitude in degrees in [-90, 90], got 141.1"]),
    ("position_not_mapping", _set("vehicles.0.start", [0, 0]), "vehicles[0].start",
     ["expected a mapping of keys to values, got [0, 0]"]),
    ("missing_goal", _del("vehicles.1.goal"), "vehicles[1].goal", ["required key is missing"]),
    ("missing_altitude", _del("vehicles.0.altitude"), "vehicles[0].altitude", ["required key is missing"]),
    ("altitude_zero", _set("vehicles.0.altitude", 0), "vehicles[0].altitude",
     ["expected an altitude above home in metres > 0, got 0"]),
    ("vehicle_id_unsafe", _set("vehicles.0.id", "uav 1/a"), "vehicles[0].id",
     ["expected an id of letters, digits", "names the output files", 'got "uav 1/a"']),
    ("vehicle_id_duplicate", _set("vehicles.1.id", "uav1"), "vehicles[1].id",
     ['expected a unique vehicle id, got "uav1" again (also vehicles[0])']),
    ("vehicles_empty", _set("vehicles", []), "vehicles", ["expected a non-empty list, got []"]),
    ("vehicles_not_list", _set("vehicles", {"uav1": {}}), "vehicles", ["expected a list, got {"]),
    ("version_2", _set("version", 2), "version", ["expected 1", "got 2"]),
    ("version_missing", _del("version"), "version", ["required key is missing"]),
    ("grid_points_float", _set("planner.grid_points", 16.5), "planner.grid_points",
     ["expected an integer >= 1 (the paper's m), got 16.5"]),
    ("directions_zero", _set("planner.directions", 0), "planner.directions",
     ["expected an integer >= 1 (the paper's n), got 0"]),
    ("margin_negative", _set("planner.margin", -5), "planner.margin",
     ["expected a distance in metres >= 0, got -5"]),
    ("corner_routes_word", _set("planner.corner_routes", "maybe"), "planner.corner_routes",
     ['expected true or false, got "maybe"']),
    ("zone_two_vertices", _set("no_fly_zones.0.polygon", SQUARE[:2]), "no_fly_zones[0].polygon",
     ["expected a polygon of at least 3 distinct vertices, got 2"]),
    ("zone_repeated_vertices", _set("no_fly_zones.0.polygon", [SQUARE[0], SQUARE[0], SQUARE[1], SQUARE[0]]),
     "no_fly_zones[0].polygon", ["at least 3 distinct vertices, got 2"]),
    ("zone_bow_tie", _set("no_fly_zones.0.polygon", [SQUARE[0], SQUARE[2], SQUARE[1], SQUARE[3]]),
     "no_fly_zones[0].polygon", ["expected a simple polygon (edges must not cross)", "self-intersection at east 900.0 m, north 1100.0 m"]),
    ("zone_duplicate_id", _set("no_fly_zones", [{"id": "P1", "polygon": SQUARE},
                                                {"id": "P1", "polygon": [{"east": 3000 + p["east"], "north": p["north"]} for p in SQUARE]}]),
     "no_fly_zones[1].id", ['expected a unique zone id, got "P1" again (also no_fly_zones[0])']),
    ("zone_polygon_and_geojson", _set("no_fly_zones.0.geojson", "z.geojson"), "no_fly_zones[0]",
     ["expected a zone with either `polygon: [positions]` or `geojson: <file>`"]),
    ("zone_geojson_with_id", _set("no_fly_zones.0", {"geojson": "z.geojson", "id": "X"}), "no_fly_zones[0]",
     ["`geojson: <file>` alone (ids and holes come from the file)"]),
    ("zone_neither", _set("no_fly_zones", [{"id": "P9"}]), "no_fly_zones[0]",
     ["either `polygon: [positions]` or `geojson: <file>`"]),
    ("geojson_missing_file", _set("no_fly_zones", [{"geojson": "nowhere.geojson"}]), "no_fly_zones[0].geojson",
     ['expected an existing GeoJSON file, got "nowhere.geojson"', "no file"]),
    ("start_inside_zone", _set("vehicles.0.start", {"east": 700, "north": 700}), "vehicles[0].start",
     ['expected a start outside every no-fly zone, got one inside zone "P1"']),
    ("goal_inside_zone", _set("vehicles.1.goal", {"east": 1000, "north": 1000}), "vehicles[1].goal",
     ['expected a goal outside every no-fly zone, got one inside zone "P1"']),
    ("start_within_margin", _both(_set("planner.margin", 50), _set("vehicles.0.start", {"east": 570, "north": 900})),
     "vehicles[0].start", ["farther than planner.margin = 50 m", 'got 30.0 m from zone "P1"']),
    ("east_north_without_origin", _del("origin"), "origin",
     ["required key is missing", "{east, north}", "vehicles[0].start"]),
    ("far_from_origin", _set("vehicles.0.goal", {"lat": 14.1781, "lon": 41.1155}), "vehicles[0].goal",
     ["within 200 km of the origin", "lat and lon swapped?"]),
    ("end_land_without_land", _set("mission", {"end": "land"}), "mission.land",
     ["required key is missing", "`end: land` needs `land: {point: .., heading: ..}`"]),
    ("autopilot_typo", _set("mission", {"autopilot": "ardupilto"}), "mission.autopilot",
     ['expected one of ardupilot, px4, got "ardupilto"', 'did you mean "ardupilot"?']),
    ("max_items_one", _set("mission", {"max_items": 1}), "mission.max_items",
     ["expected an integer >= 2, got 1"]),
    ("takeoff_pitch", _set("mission", {"takeoff": {"pitch_deg": 60, "altitude": 40}}), "mission.takeoff.pitch_deg",
     ["expected a climb pitch in degrees in (0, 45], got 60"]),
    ("land_point_in_zone", _set("mission", {"end": "land", "land": {"point": {"east": 900, "north": 900}, "heading": 90}}),
     "mission.land.point", ['expected a landing point outside every no-fly zone, got one inside zone "P1"']),
    ("vehicle_mission_end_land", _set("vehicles.1.mission", {"end": "land"}), "vehicles[1].mission.land",
     ["`end: land` needs"]),
    ("wind_speed_negative", _set("wind", {"speed": -1, "from_deg": 270}), "wind.speed",
     ["expected a wind speed in m/s >= 0, got -1"]),
    ("wind_speed_quoted", _set("wind", {"speed": "6", "from_deg": 270}), "wind.speed",
     ['expected a wind speed in m/s >= 0, got "6"']),
    ("wind_from_360", _set("wind", {"speed": 6, "from_deg": 360}), "wind.from_deg",
     ["expected compass degrees in [0, 360) (where the wind blows from), got 360"]),
    ("wind_missing_direction", _set("wind", {"speed": 6}), "wind.from_deg", ["required key is missing"]),
    ("wind_unknown_key", _set("wind", {"speed": 6, "from_deg": 270, "gust": 3}), "wind.gust",
     ['unknown key "gust"', "expected one of: below_m, speed, from_deg"]),
    ("wind_band_unknown_key", _set("wind", [{"below_m": 150, "speed": 5, "from_deg": 250},
                                            {"speed": 8, "from_deg": 270, "gust": 3}]),
     "wind[1].gust", ['unknown key "gust"', "expected one of: below_m, speed, from_deg"]),
    ("wind_single_with_top", _set("wind", {"below_m": 150, "speed": 6, "from_deg": 270}), "wind.below_m",
     ["expected no below_m in a single wind (winds by altitude are a list of bands), got 150"]),
    ("wind_not_mapping", _set("wind", 6), "wind",
     ["expected a wind {speed: .., from_deg: ..} or a list of altitude bands, got 6"]),
    ("wind_no_bands", _set("wind", []), "wind", ["expected at least one wind band, got []"]),
    ("wind_band_without_top", _set("wind", [{"speed": 5, "from_deg": 250}, {"speed": 8, "from_deg": 270}]),
     "wind[0].below_m", ["required key is missing: every band but the last gives its top, below_m"]),
    ("wind_last_band_with_top", _set("wind", [{"below_m": 150, "speed": 5, "from_deg": 250},
                                              {"below_m": 300, "speed": 8, "from_deg": 270}]),
     "wind[1].below_m", ["expected no below_m on the last band (it reaches all the way up), got 300"]),
    ("wind_bands_descending", _set("wind", [{"below_m": 200, "speed": 5, "from_deg": 250},
                                            {"below_m": 150, "speed": 6, "from_deg": 260},
                                            {"speed": 8, "from_deg": 270}]),
     "wind[1].below_m", ["expected below_m above the band before (200 m), got 150"]),
    ("wind_band_top_zero", _set("wind", [{"below_m": 0, "speed": 5, "from_deg": 250}, {"speed": 8, "from_deg": 270}]),
     "wind[0].below_m", ["expected an altitude above home in metres > 0, got 0"]),
    ("wind_as_fast_as_the_aircraft", _set("wind", {"speed": 25, "from_deg": 270}), "wind.speed",
     ["expected a wind slower than the top airspeed (speed.max) of every aircraft that flies through it, "
      "uav1 (25 m/s), uav2 (25 m/s), got 25 m/s (no headway upwind)"]),
    ("wind_band_too_fast", _both(_set("vehicles.1.altitude", 200),
                                 _set("wind", [{"below_m": 150, "speed": 5, "from_deg": 250},
                                               {"speed": 30, "from_deg": 270}])),
     "wind[1].speed", ["flies through it, uav2 (25 m/s), got 30 m/s"]),
    ("site_temperature_range", _set("site", {"temperature_c": 120}), "site.temperature_c",
     ["expected a temperature in degrees Celsius in [-60, 60], got 120"]),
    ("site_temperature_alias", _set("site", {"temperature": 15}), "site.temperature",
     ['unknown key "temperature"', 'did you mean "temperature_c"?']),
    ("site_not_mapping", _set("site", 15), "site", ["expected a mapping of keys to values, got 15"]),
]  # fmt: skip


def _problems(path: Path) -> tuple[Problem, ...]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.exit_status == 2
    return info.value.problems


def test_the_base_scenario_is_valid(tmp_path: Path) -> None:
    scenario = load_scenario(write_doc(tmp_path, scenario_doc()))
    assert [v.id for v in scenario.vehicles] == ["uav1", "uav2"]


def test_there_are_enough_distinct_bad_inputs() -> None:
    assert len({case[0] for case in CASES}) == len(CASES) >= 25


@pytest.mark.parametrize(("case", "change", "key", "words"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_names_file_key_and_expectation(
    tmp_path: Path, case: str, change: Callable[[dict[str, Any]], None], key: str, words: list[str]
) -> None:
    path = write_doc(tmp_path, edit(change))
    problems = _problems(path)
    # one mistake, one message: no follow-on noise
    assert [p.key for p in problems] == [key], [str(p) for p in problems]
    problem = problems[0]
    assert problem.file == str(path)
    for word in words:
        assert word in problem.message, f"{word!r} not in {problem.message!r}"
    # the rendered form is what the CLI prints: "<file>: <key>: <message>"
    assert str(problem).startswith(f"{path}: {key}: ")


def test_all_problems_are_reported_at_once_in_file_order(tmp_path: Path) -> None:
    doc = scenario_doc()
    doc["vehicles"][0]["start_heading"] = "north"
    doc["vehicles"][1]["altitude"] = -5
    doc["aircraft"]["speed"]["cruise"] = 30
    doc["planner"]["grid_point"] = 16
    doc["no_fly_zones"][0]["polygon"] = SQUARE[:2]
    keys = [p.key for p in _problems(write_doc(tmp_path, doc))]
    assert keys == [
        "aircraft.speed.cruise",
        "planner.grid_point",
        "vehicles[0].start_heading",
        "vehicles[1].altitude",
        "no_fly_zones[0].polygon",
    ]


def test_a_merged_aircraft_reports_every_rule_it_breaks_at_once(tmp_path: Path) -> None:
    doc = scenario_doc()
    doc["aircraft"].update(bank_max_deg=30, speed={"min": 30, "max": 25, "cruise": 18})
    del doc["aircraft"]["bank_rate_max_deg_s"]
    problems = _problems(write_doc(tmp_path, doc))
    messages = {p.key: p.message.rsplit(" (line", 1)[0] for p in problems}
    assert messages == {
        "aircraft": "expected one of min_turn_radius and bank_max_deg, got both",
        "aircraft.bank_rate_max_deg_s": "required key is missing (the roll rate, deg/s)",
        "aircraft.speed.max": "expected max >= min = 30 m/s, got 25",
    }


def test_a_default_some_vehicle_lacks_is_reported_once_at_the_defaults(tmp_path: Path) -> None:
    doc = scenario_doc()
    del doc["aircraft"]["bank_rate_max_deg_s"]
    doc["vehicles"][0]["aircraft"] = {"bank_rate_max_deg_s": 12}
    (problem,) = _problems(write_doc(tmp_path, doc))  # uav2 lacks it; uav1 gives its own
    assert problem.key == "aircraft.bank_rate_max_deg_s"
    assert problem.message.startswith("required key is missing (the roll rate, deg/s)")


def test_message_carries_the_line_of_the_key(tmp_path: Path) -> None:
    path = tmp_path / "lines.yaml"
    text = yaml.safe_dump(scenario_doc(), sort_keys=False).replace(
        "start_heading: 45", "start_heading: east", 1
    )
    path.write_text(text, encoding="utf-8")
    (problem,) = _problems(path)
    line = next(i for i, row in enumerate(text.splitlines(), 1) if "start_heading: east" in row)
    assert problem.message.endswith(f"(line {line})")


def test_yaml_syntax_error_gives_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text(
        "version: 1\nname: x\nvehicles:\n  - id: uav1\n   start: {east: 0\n", encoding="utf-8"
    )
    (problem,) = _problems(path)
    assert problem.file.startswith(f"{path}:")
    assert problem.file.rsplit(":", 1)[1].isdigit()
    assert "not valid YAML" in problem.message


def test_duplicate_yaml_key_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "dup.yaml"
    text = yaml.safe_dump(scenario_doc(), sort_keys=False).replace(
        "name: test\n", "name: test\nname: again\n"
    )
    path.write_text(text, encoding="utf-8")
    problems = _problems(path)
    assert [p.key for p in problems] == ["name"]
    assert "duplicate key (first on line 2)" in problems[0].message


@pytest.mark.parametrize(
    ("text", "words"),
    [("", "got an empty file"), ("- 1\n- 2\n", "got [1, 2]"), ("just words\n", 'got "just words"')],
)
def test_a_file_that_is_not_a_mapping(tmp_path: Path, text: str, words: str) -> None:
    path = tmp_path / "odd.yaml"
    path.write_text(text, encoding="utf-8")
    (problem,) = _problems(path)
    assert problem.key == "" and words in problem.message


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    (problem,) = _problems(tmp_path / "nope.yaml")
    assert problem.message == "file not found"
    (problem,) = _problems(tmp_path)
    assert "got a directory" in problem.message
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"\xff\xfe\x00bad")
    (problem,) = _problems(binary)
    assert "cannot read" in problem.message


def _write_geojson(tmp_path: Path, doc: Any) -> Path:
    (tmp_path / "z.geojson").write_text(json.dumps(doc), encoding="utf-8")
    scenario = scenario_doc()
    scenario["no_fly_zones"] = [{"geojson": "z.geojson"}]
    return write_doc(tmp_path, scenario)


def _polygon_feature(coords: Any) -> dict[str, Any]:
    return {
        "type": "Feature",
        "properties": {"id": "G"},
        "geometry": {"type": "Polygon", "coordinates": coords},
    }


def test_geojson_errors_name_the_geojson_file_and_its_key(tmp_path: Path) -> None:
    ring = [[14.20, 41.13], [14.21, 41.13], "oops", [14.20, 41.13]]
    path = _write_geojson(
        tmp_path, {"type": "FeatureCollection", "features": [_polygon_feature([ring])]}
    )
    (problem,) = _problems(path)
    assert problem.file == str(tmp_path / "z.geojson")
    assert problem.key == "features[0].geometry.coordinates[0][2]"
    assert (
        "expected a [lon, lat] position in degrees" in problem.message
        and 'got "oops"' in problem.message
    )


def test_geojson_lat_lon_swapped_is_caught(tmp_path: Path) -> None:
    ring = [[41.13, 14.20], [41.13, 14.21], [41.14, 14.21], [41.13, 14.20]]
    path = _write_geojson(
        tmp_path, {"type": "FeatureCollection", "features": [_polygon_feature([ring])]}
    )
    (problem,) = _problems(path)
    assert problem.file == str(tmp_path / "z.geojson")
    assert problem.key == "features[0].geometry.coordinates[0][0]"
    assert "GeoJSON is [lon, lat]" in problem.message


def test_geojson_not_json_and_without_polygons(tmp_path: Path) -> None:
    path = _write_geojson(tmp_path, {})
    (tmp_path / "z.geojson").write_text("{\n  'type': 1\n}", encoding="utf-8")
    (problem,) = _problems(path)
    assert problem.file == f"{tmp_path / 'z.geojson'}:2" and "not valid JSON" in problem.message
    point = {
        "type": "Feature",
        "properties": {},
        "geometry": {"type": "Point", "coordinates": [14.2, 41.1]},
    }
    path = _write_geojson(tmp_path, {"type": "FeatureCollection", "features": [point]})
    (problem,) = _problems(path)
    assert problem.key == "no_fly_zones[0].geojson"
    assert "expected at least one Polygon or MultiPolygon" in problem.message


def _keys(node: Any, prefix: str = "") -> list[str]:
    """Every dotted key path in a document (list indices as numbers)."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(f"{prefix}{k}")
            out += _keys(v, f"{prefix}{k}.")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append(f"{prefix}{i}")
            out += _keys(v, f"{prefix}{i}.")
    return out


JUNK = (None, "x", -1, [1], {"a": 1}, True)


def test_garbage_never_raises_anything_but_scenario_error(tmp_path: Path) -> None:
    # a sweep of wrong types into every key of the base scenario
    for key in _keys(scenario_doc()):
        for junk in JUNK:
            doc = edit(_set(key, junk))
            try:
                load_scenario(write_doc(tmp_path, doc))
            except ScenarioError as exc:
                assert exc.problems


def test_garbage_in_the_weather_never_raises_anything_but_scenario_error(tmp_path: Path) -> None:
    weather = {
        "site": {"temperature_c": 15},
        "wind": [{"below_m": 150, "speed": 5, "from_deg": 250}, {"speed": 8, "from_deg": 270}],
    }
    load_scenario(write_doc(tmp_path, scenario_doc(**weather)))  # valid as it stands
    for key in _keys(weather):
        for junk in JUNK:
            doc = scenario_doc(**weather)
            _set(key, junk)(doc)
            try:
                load_scenario(write_doc(tmp_path, doc))
            except ScenarioError as exc:
                assert exc.problems


def test_a_key_that_is_not_a_name_is_reported_with_its_line(tmp_path: Path) -> None:
    path = tmp_path / "keys.yaml"
    text = yaml.safe_dump(scenario_doc(), sort_keys=False).replace(
        "  grid_points: 16\n", "  grid_points: 16\n  7: 3\n"
    )
    path.write_text(text, encoding="utf-8")
    (problem,) = _problems(path)
    line = text.splitlines().index("  7: 3") + 1
    assert problem.key == "planner"
    assert problem.message == f"expected a key that is a name, got 7 (line {line})"
