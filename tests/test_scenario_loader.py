"""Good scenario files become the right frozen ENU values."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import shapely
import yaml
from tests.scenario_doc import scenario_doc, write_doc

from clotho_mission.errors import ScenarioError
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.limits import G0
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.scenario.model import (
    Origin,
    Scenario,
    compass_deg_to_enu_rad,
    enu_rad_to_compass_deg,
)

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
PAPER_FILES = [
    "paper_case1.yaml",
    "paper_case2.yaml",
    "paper_case2_latlon.yaml",
    "paper_case3.yaml",
    "paper_case4_10uav.yaml",
]


@pytest.mark.parametrize(
    ("compass", "enu"),
    [(45, math.pi / 4), (67.5, math.pi / 8), (0, math.pi / 2), (90, 0.0), (180, -math.pi / 2),
     (270, math.pi), (315, 3 * math.pi / 4), (359.5, math.radians(90.5))],
)  # fmt: skip
def test_compass_degrees_become_enu_radians(compass: float, enu: float) -> None:
    assert compass_deg_to_enu_rad(compass) == pytest.approx(enu, abs=1e-12)
    assert enu_rad_to_compass_deg(enu) == pytest.approx(compass, abs=1e-9)


@pytest.mark.parametrize("name", PAPER_FILES)
def test_every_bundled_scenario_loads(name: str) -> None:
    scenario = load_scenario(MISSIONS / name)
    assert scenario.vehicles and scenario.source == str(MISSIONS / name)
    json.dumps(scenario.echo)  # JSON-able


def test_paper_case2_values() -> None:
    s = load_scenario(MISSIONS / "paper_case2.yaml")
    assert s.origin == Origin(41.1155, 14.1781, 50.0)
    (v,) = s.vehicles
    assert (v.start.east_m, v.start.north_m) == (0.0, 0.0)
    assert (v.goal.east_m, v.goal.north_m) == (2000.0, 2000.0)
    assert v.start.heading_rad == pytest.approx(math.pi / 4, abs=1e-12)
    assert v.goal.heading_rad == pytest.approx(math.pi / 8, abs=1e-12)
    assert v.altitude_m == 100.0
    a = v.aircraft
    assert a.kappa_max_per_m == pytest.approx(1 / 260)
    assert a.min_turn_radius_m == pytest.approx(260.0)
    # bank at speed.max from eq. (3), and the per-metre sharpness of DESIGN.md's physics note
    bank = math.atan(25.0**2 / (G0 * 260.0))
    assert a.bank_max_deg == pytest.approx(math.degrees(bank))
    sigma = G0 * math.radians(10.0) / (math.cos(bank) ** 2 * 25.0**3)
    assert a.sigma_max_per_m2 == pytest.approx(sigma, rel=1e-12)
    assert (a.speed.min_ms, a.speed.cruise_ms, a.speed.max_ms) == (5.0, 18.0, 25.0)
    # what ArduPlane's TECS flies at speed.max (the file's comment derives it)
    assert (a.accel.min_ms2, a.accel.max_ms2) == (-0.35, 0.9)
    (zone,) = s.zones
    assert zone.id == "P1" and zone.holes == () and zone.source == "inline"
    assert set(zone.exterior) == {
        (600.0, 600.0),
        (1200.0, 600.0),
        (1200.0, 1600.0),
        (600.0, 1600.0),
    }
    assert shapely.Polygon(zone.exterior).exterior.is_ccw
    assert s.planner.grid_points == 16 and s.planner.directions == 6 and s.planner.margin_m == 0.0
    assert s.deconfliction.priority == ("uav1",)
    assert s.mission.autopilot == "ardupilot" and s.mission.end == "loiter"


def test_paper_case3_completes_obstacle_2_and_keeps_the_table() -> None:
    s = load_scenario(MISSIONS / "paper_case3.yaml")
    assert [v.id for v in s.vehicles] == ["uav1", "uav2", "uav3"]
    assert [(v.start.east_m, v.start.north_m) for v in s.vehicles] == [(0, 0), (0, 300), (0, 600)]
    assert [(v.goal.east_m, v.goal.north_m) for v in s.vehicles] == [
        (2000, 1600), (2000, 2000), (2000, 1800)
    ]  # fmt: skip
    assert all(v.start.heading_rad == pytest.approx(math.pi / 4) for v in s.vehicles)
    assert all(v.goal.heading_rad == pytest.approx(math.pi / 8) for v in s.vehicles)
    p1, p2 = s.zones
    assert set(p1.exterior) == {(1000, 0), (1500, 0), (1500, 1000), (1000, 1000)}
    assert {(0, 1600), (800, 1600)} <= set(p2.exterior) and len(p2.exterior) == 4
    assert s.deconfliction.safety_distance_m == 20.0
    assert s.deconfliction.priority == ("uav1", "uav2", "uav3")


def test_ten_aircraft_case_forces_the_corridor() -> None:
    s = load_scenario(MISSIONS / "paper_case4_10uav.yaml")
    assert len(s.vehicles) == 10 and all(v.altitude_m == 100 for v in s.vehicles)
    p1, p2 = (shapely.Polygon(z.exterior) for z in s.zones)
    assert p1.bounds == (1000, 0, 1500, 1000) and p2.bounds == (1000, 1400, 1500, 2000)
    corridor = shapely.box(1000, 1000, 1500, 1400)
    lines = [
        shapely.LineString([(v.start.east_m, v.start.north_m), (v.goal.east_m, v.goal.north_m)])
        for v in s.vehicles
    ]
    for line in lines:  # each straight line threads the corridor, clear of both obstacles
        assert line.intersects(corridor) and not line.intersects(p1) and not line.intersects(p2)
    crossings = sum(a.crosses(b) for i, a in enumerate(lines) for b in lines[i + 1 :])
    assert crossings == 45  # every pair meets: the fleet must be deconflicted


def test_lat_lon_and_east_north_give_the_same_enu_within_a_millimetre() -> None:
    a = load_scenario(MISSIONS / "paper_case2.yaml")
    b = load_scenario(MISSIONS / "paper_case2_latlon.yaml")
    for va, vb in zip(a.vehicles, b.vehicles, strict=True):
        for pa, pb in ((va.start, vb.start), (va.goal, vb.goal)):
            assert math.dist((pa.east_m, pa.north_m), (pb.east_m, pb.north_m)) < 1e-3
            assert pa.heading_rad == pb.heading_rad
    (za,), (zb,) = a.zones, b.zones
    assert zb.id == "P1" and zb.source == "zones_example.geojson#0"
    assert shapely.Polygon(zb.exterior).exterior.is_ccw
    # the same ring, possibly starting at another vertex
    shift = min(range(4), key=lambda k: math.dist(za.exterior[0], zb.exterior[k]))
    for k in range(4):
        assert math.dist(za.exterior[k], zb.exterior[(k + shift) % 4]) < 1e-3


def test_origin_defaults_to_the_centroid_of_the_starts(tmp_path: Path) -> None:
    frame = EnuFrame(Origin(41.1155, 14.1781, 0.0))
    doc = scenario_doc()
    del doc["origin"], doc["no_fly_zones"]  # the zone is given in ENU metres: it needs an origin
    starts = [(0.0, 0.0), (0.0, 600.0)]
    doc["vehicles"] = []
    for k, (e, n) in enumerate(starts):
        lat, lon, _ = frame.point_to_geodetic(e, n)
        glat, glon, _ = frame.point_to_geodetic(e + 2000, n + 1500)
        doc["vehicles"].append(
            {"id": f"v{k}", "start": {"lat": lat, "lon": lon}, "start_heading": 90,
             "goal": {"lat": glat, "lon": glon}, "goal_heading": 90, "altitude": 80}
        )  # fmt: skip
    s = load_scenario(write_doc(tmp_path, doc))
    assert s.origin.alt_m == 0.0
    centre = frame.point_to_enu(s.origin.lat_deg, s.origin.lon_deg)
    assert math.dist(centre[:2], (0.0, 300.0)) < 0.05
    # the starts sit symmetrically about the new origin
    assert s.vehicles[0].start.north_m == pytest.approx(-s.vehicles[1].start.north_m, abs=0.05)


def test_vehicle_overrides_merge_key_by_key(tmp_path: Path) -> None:
    doc = scenario_doc()
    second = dict(doc["vehicles"][0], id="b", aircraft={"speed": {"max": 30}})
    third = dict(doc["vehicles"][0], id="c", aircraft={"bank_max_deg": 30, "accel": {"min": -3}})
    doc["vehicles"] = [doc["vehicles"][0], second, third]
    s = load_scenario(write_doc(tmp_path, doc))
    a, b, c = (v.aircraft for v in s.vehicles)
    assert a.speed.max_ms == 25 and b.speed.max_ms == 30
    assert b.speed.min_ms == 5 and b.speed.cruise_ms == 18  # the rest of speed is inherited
    assert b.min_turn_radius_m == pytest.approx(260)
    assert b.bank_max_deg == pytest.approx(math.degrees(math.atan(30**2 / (G0 * 260))))
    # a vehicle's bank_max_deg replaces the default min_turn_radius; kappa at its speed.max (eq. 3)
    assert c.bank_max_deg == pytest.approx(30)
    assert c.kappa_max_per_m == pytest.approx(G0 * math.tan(math.radians(30)) / 25**2)
    assert c.accel.min_ms2 == -3 and c.accel.max_ms2 == 10
    assert s.echo["vehicles"][2]["aircraft"] == {
        "bank_rate_max_deg_s": 10.0,
        "speed": {"min": 5.0, "max": 25.0, "cruise": 18.0},
        "accel": {"min": -3.0, "max": 10.0},
        "bank_max_deg": 30.0,
    }


def test_defaults_may_be_partial_when_every_vehicle_completes_them(tmp_path: Path) -> None:
    doc = scenario_doc()
    del doc["aircraft"]["min_turn_radius"]
    doc["vehicles"][0]["aircraft"] = {"min_turn_radius": 300}
    doc["vehicles"][1]["aircraft"] = {"bank_max_deg": 30}
    s = load_scenario(write_doc(tmp_path, doc))
    assert s.vehicles[0].aircraft.min_turn_radius_m == pytest.approx(300)
    assert s.vehicles[1].aircraft.bank_max_deg == pytest.approx(30)


def test_geojson_zones_polygons_multipolygons_holes_and_ids(tmp_path: Path) -> None:
    frame = EnuFrame(Origin(41.1155, 14.1781, 50.0))

    def ring(
        e0: float, n0: float, e1: float, n1: float, clockwise: bool = False
    ) -> list[list[float]]:
        pts = [(e0, n0), (e1, n0), (e1, n1), (e0, n1)]
        if clockwise:
            pts = pts[::-1]
        out = []
        for e, n in pts + pts[:1]:
            lat, lon, _ = frame.point_to_geodetic(e, n)
            out.append([lon, lat])  # RFC 7946 order
        return out

    features = [
        {"type": "Feature", "properties": {"name": "lake"},
         "geometry": {"type": "Polygon",
                      "coordinates": [ring(3000, 3000, 4000, 4000, clockwise=True),
                                      ring(3400, 3400, 3600, 3600)]}},
        {"type": "Feature", "id": "twin", "properties": {},
         "geometry": {"type": "MultiPolygon",
                      "coordinates": [[ring(-3000, 0, -2500, 500)], [ring(-3000, 1000, -2500, 1500)]]}},
        {"type": "Feature", "properties": None,
         "geometry": {"type": "Polygon", "coordinates": [ring(5000, -500, 5500, 0)]}},
        {"type": "Feature", "properties": {"name": "a point"},
         "geometry": {"type": "Point", "coordinates": [14.2, 41.1]}},
    ]  # fmt: skip
    sub = tmp_path / "zones"
    sub.mkdir()
    (sub / "nfz.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features}), encoding="utf-8"
    )
    doc = scenario_doc(no_fly_zones=[{"geojson": "zones/nfz.geojson"}, {"id": "inline1", "polygon": [
        {"east": 600, "north": 600}, {"east": 600, "north": 1600}, {"east": 1200, "north": 1600},
        {"east": 1200, "north": 600}]}])  # fmt: skip
    s = load_scenario(write_doc(tmp_path, doc))
    ids = [z.id for z in s.zones]
    assert ids == ["lake", "twin-1", "twin-2", "zones/nfz.geojson#2", "inline1"]
    lake = s.zones[0]
    assert lake.source == "zones/nfz.geojson#0"
    assert len(lake.holes) == 1
    poly = shapely.Polygon(lake.exterior, lake.holes)
    assert poly.exterior.is_ccw and not poly.interiors[0].is_ccw  # normalised orientation
    assert poly.area == pytest.approx(1000 * 1000 - 200 * 200, rel=1e-5)
    assert lake.bounds == pytest.approx((3000, 3000, 4000, 4000), abs=1e-3)
    assert s.zones[1].bounds == pytest.approx((-3000, 0, -2500, 500), abs=1e-3)
    assert shapely.Polygon(s.zones[4].exterior).exterior.is_ccw  # a clockwise inline ring too
    # the echo inlines the GeoJSON zones, so fleet_plan.json needs no other file
    assert [z["id"] for z in s.echo["no_fly_zones"]] == ids
    assert "holes" in s.echo["no_fly_zones"][0]


def test_priority_defaults_and_completion(tmp_path: Path) -> None:
    doc = scenario_doc()
    doc["vehicles"] += [dict(doc["vehicles"][0], id=i) for i in ("b", "c")]
    assert load_scenario(write_doc(tmp_path, doc)).deconfliction.priority == (
        "uav1",
        "uav2",
        "b",
        "c",
    )
    doc["deconfliction"] = {"priority": ["c"], "altitude_layers": [100, 130], "arrival": "cruise"}
    s = load_scenario(write_doc(tmp_path, doc))
    assert s.deconfliction.priority == ("c", "uav1", "uav2", "b")
    assert [v.id for v in s.vehicles_by_priority] == ["c", "uav1", "uav2", "b"]
    assert s.deconfliction.altitude_layers_m == (100.0, 130.0)
    assert s.deconfliction.arrival == "cruise"


def test_mission_settings_defaults_and_per_vehicle_overrides(tmp_path: Path) -> None:
    doc = scenario_doc(
        mission={
            "autopilot": "px4",
            "end": "land",
            "land": {"point": {"east": -500, "north": 0}, "heading": 270},
            "takeoff": {"altitude": 40},
        }
    )
    doc["vehicles"].append(
        dict(doc["vehicles"][0], id="b", mission={"end": "rtl", "max_items": 120})
    )
    s = load_scenario(write_doc(tmp_path, doc))
    m = s.mission
    assert m.autopilot == "px4" and m.end == "land" and m.start == "hold"
    assert m.land is not None and (m.land.east_m, m.land.north_m) == (-500, 0)
    assert m.land.approach_heading_rad == pytest.approx(math.pi)
    assert m.takeoff is not None and (m.takeoff.pitch_deg, m.takeoff.altitude_m) == (15.0, 40.0)
    assert (m.max_deviation_m, m.speed_step_ms, m.max_items) == (3.0, 0.5, 300)
    assert s.mission_for("uav1") is m
    own = s.mission_for("b")
    assert own.end == "rtl" and own.max_items == 120 and own.autopilot == "px4"
    assert own.takeoff == m.takeoff


def test_start_clear_of_a_grown_zone_is_accepted(tmp_path: Path) -> None:
    square = [{"east": 600, "north": 600}, {"east": 1200, "north": 600},
              {"east": 1200, "north": 1600}, {"east": 600, "north": 1600}]  # fmt: skip
    doc = scenario_doc(no_fly_zones=[{"id": "P1", "polygon": square}], planner={"margin": 50})
    doc["vehicles"][0]["start"] = {"east": 540, "north": 900}  # 60 m from the zone
    assert load_scenario(write_doc(tmp_path, doc)).planner.margin_m == 50


def test_echo_is_itself_a_scenario_that_loads_to_the_same_values(tmp_path: Path) -> None:
    for name in PAPER_FILES:
        original = load_scenario(MISSIONS / name)
        copy = tmp_path / f"echo_{name}"
        copy.write_text(yaml.safe_dump(original.echo), encoding="utf-8")
        again = load_scenario(copy)
        _assert_same(original, again)


def _assert_same(a: Scenario, b: Scenario) -> None:
    assert (a.name, a.origin, a.planner, a.deconfliction, a.mission) == (
        b.name, b.origin, b.planner, b.deconfliction, b.mission
    )  # fmt: skip
    for va, vb in zip(a.vehicles, b.vehicles, strict=True):
        assert va.id == vb.id and va.aircraft == vb.aircraft and va.altitude_m == vb.altitude_m
        for pa, pb in ((va.start, vb.start), (va.goal, vb.goal)):
            assert math.dist((pa.east_m, pa.north_m), (pb.east_m, pb.north_m)) < 1e-6
            assert pa.heading_rad == pytest.approx(pb.heading_rad, abs=1e-12)
    for za, zb in zip(a.zones, b.zones, strict=True):
        assert za.id == zb.id
        assert max(math.dist(p, q) for p, q in zip(za.exterior, zb.exterior, strict=True)) < 1e-6


def test_values_are_frozen() -> None:
    s = load_scenario(MISSIONS / "paper_case1.yaml")
    with pytest.raises(AttributeError):
        s.vehicles[0].start.east_m = 1.0  # type: ignore[misc]
    hash(s)  # usable as a cache key (the echo is left out of equality and hashing)


def test_yaml_anchors_and_merge_keys_share_vehicle_settings(tmp_path: Path) -> None:
    path = tmp_path / "anchors.yaml"
    path.write_text(
        "version: 1\n"
        "origin: {lat: 41, lon: 14}\n"
        "aircraft: {bank_max_deg: 30, bank_rate_max_deg_s: 20,\n"
        "           speed: {min: 12, max: 22, cruise: 16}, accel: {min: -2, max: 2}}\n"
        "vehicles:\n"
        "  - &first\n"
        "    id: a\n"
        "    start: {east: 0, north: 0}\n"
        "    start_heading: 0\n"
        "    goal: {east: 0, north: 3000}\n"
        "    goal_heading: 0\n"
        "    altitude: 50\n"
        "  - <<: *first\n"
        "    id: b\n"
        "    start: {east: 500, north: 0}\n",
        encoding="utf-8",
    )
    a, b = load_scenario(path).vehicles
    assert (b.id, b.start.east_m, b.goal.north_m, b.altitude_m) == ("b", 500.0, 3000.0, 50.0)
    assert a.start.heading_rad == pytest.approx(math.pi / 2)


def _schema_keys(model: Any, prefix: str = "") -> set[str]:
    from pydantic import BaseModel

    from clotho_mission.scenario.messages import model_in

    keys = set()
    for name, info in model.model_fields.items():
        keys.add(prefix + name)
        sub = model_in(info.annotation)
        if sub is not None and issubclass(sub, BaseModel):
            keys |= _schema_keys(sub, f"{prefix}{name}.")
    return keys


def _doc_keys(node: Any, prefix: str = "") -> set[str]:
    keys: set[str] = set()
    if isinstance(node, dict):
        for k, v in node.items():
            keys.add(prefix + k)
            keys |= _doc_keys(v, f"{prefix}{k}.")
    elif isinstance(node, list):
        for v in node:
            keys |= _doc_keys(v, prefix)
    return keys


def test_the_reference_scenario_loads_and_names_every_key() -> None:
    from clotho_mission.scenario import schema

    path = MISSIONS / "scenario_reference.yaml"
    s = load_scenario(path)
    assert [z.id for z in s.zones] == ["Z1", "P1"] and len(s.zones[0].holes) == 1
    assert s.mission_for("uav2").end == "rtl" and s.mission.end == "land"
    known = {k for k in _schema_keys(schema.TopIn) if "." not in k}
    for section, model in schema.SECTIONS.items():
        known |= _schema_keys(model, f"{section}.")
    # a vehicle's aircraft / mission overrides have the sections' keys
    known = {k for k in known if not k.startswith(("vehicles.aircraft.", "vehicles.mission."))}
    documented = _doc_keys(yaml.safe_load(path.read_text(encoding="utf-8")))
    documented = {
        k for k in documented if not k.startswith(("vehicles.aircraft.", "vehicles.mission."))
    }

    # a position is {lat, lon} or {east, north}: the reference shows both forms, not everywhere
    def positions_folded(keys: set[str]) -> set[str]:
        return {
            k.rsplit(".", 1)[0] + ".<position>"
            if k.rsplit(".", 1)[-1] in ("lat", "lon", "east", "north")
            and not k.startswith("origin")
            else k
            for k in keys
        }

    known, documented = positions_folded(known), positions_folded(documented)
    # bank_max_deg is the alternative to min_turn_radius: documented, shown in a comment
    known.discard("aircraft.bank_max_deg")
    assert known - documented == set(), "keys the reference does not show"
    assert documented - known == set()


def test_importing_the_model_pulls_in_no_file_or_geometry_library() -> None:
    import subprocess
    import sys

    code = (
        "import sys, clotho_mission.scenario.model\n"
        "print(sorted(m for m in ('yaml', 'shapely', 'pydantic', 'pyproj') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("wrap", ["geometry", "feature"])
def test_geojson_file_may_hold_a_single_feature_or_a_bare_geometry(
    tmp_path: Path, wrap: str
) -> None:
    frame = EnuFrame(Origin(41.1155, 14.1781, 50.0))
    ring = []
    for e, n in [(600, 600), (1200, 600), (1200, 1600), (600, 1600), (600, 600)]:
        lat, lon, _ = frame.point_to_geodetic(e, n)
        ring.append([lon, lat])
    geometry = {"type": "Polygon", "coordinates": [ring]}
    doc: dict[str, Any] = geometry
    if wrap == "feature":
        doc = {"type": "Feature", "properties": {"id": 7}, "geometry": geometry}
    (tmp_path / "one.geojson").write_text(json.dumps(doc), encoding="utf-8")
    s = load_scenario(write_doc(tmp_path, scenario_doc(no_fly_zones=[{"geojson": "one.geojson"}])))
    (zone,) = s.zones
    assert zone.id == ("7" if wrap == "feature" else "one.geojson#0")
    assert zone.bounds == pytest.approx((600, 600, 1200, 1600), abs=1e-6)


def test_loiter_circles_default_to_what_the_aircraft_can_fly():
    s = load_scenario(MISSIONS / "paper_case3.yaml")
    # R = 260 m: loiters default to 1.2 R rounded up to 10 m, the hold 3 loiter radii before A
    assert s.mission.loiter_radius_m == 320.0
    assert s.mission.hold_distance_m == 960.0


def test_a_loiter_tighter_than_the_turn_radius_is_refused(tmp_path):
    text = (MISSIONS / "paper_case3.yaml").read_text()
    bad = tmp_path / "tight.yaml"
    bad.write_text(text.replace("end: loiter}", "end: loiter, loiter_radius: 100}"))
    with pytest.raises(ScenarioError) as err:
        load_scenario(bad)
    (problem,) = err.value.problems
    assert problem.key == "mission.loiter_radius"
    assert "minimum turn radius 260 m" in problem.message and "got 100" in problem.message


def test_still_air_and_isa_when_the_file_gives_no_weather(tmp_path: Path) -> None:
    s = load_scenario(write_doc(tmp_path, scenario_doc()))
    assert s.wind.is_still and s.wind.bands == ()
    assert s.wind.vector_at(0.0) == (0.0, 0.0) and s.wind.vector_at(5000.0) == (0.0, 0.0)
    assert s.site.temperature_c is None
    # nothing is echoed that the file did not give: fleet plans without weather stay as they were
    assert "wind" not in s.echo and "site" not in s.echo
    # and `wind:` / `site:` left empty mean the same
    s = load_scenario(write_doc(tmp_path, scenario_doc(wind=None, site=None)))
    assert s.wind.is_still and s.site.temperature_c is None
    assert "wind" not in s.echo and "site" not in s.echo


def test_a_wind_from_the_west_moves_the_air_east(tmp_path: Path) -> None:
    s = load_scenario(write_doc(tmp_path, scenario_doc(wind={"speed": 6, "from_deg": 270})))
    east, north = s.wind.vector_at(100.0)
    assert (east, north) == pytest.approx((6.0, 0.0), abs=1e-12)
    # from 45 deg (north-east): toward the south-west, both components negative, 6 m/s in all
    s = load_scenario(write_doc(tmp_path, scenario_doc(wind={"speed": 6, "from_deg": 45})))
    east, north = s.wind.vector_at(100.0)
    assert east == pytest.approx(-6 / math.sqrt(2)) and north == pytest.approx(-6 / math.sqrt(2))


def test_wind_bands_hold_up_to_their_top_and_the_last_reaches_all_the_way_up(
    tmp_path: Path,
) -> None:
    bands = [
        {"below_m": 150, "speed": 5, "from_deg": 0},
        {"below_m": 400, "speed": 7, "from_deg": 180},
        {"speed": 8, "from_deg": 90},
    ]
    s = load_scenario(write_doc(tmp_path, scenario_doc(wind=bands, site={"temperature_c": -5})))
    assert s.wind.vector_at(0.0) == pytest.approx((0.0, -5.0), abs=1e-12)  # from north: south
    assert s.wind.vector_at(149.9) == pytest.approx((0.0, -5.0), abs=1e-12)
    assert s.wind.vector_at(150.0) == pytest.approx((0.0, 7.0), abs=1e-12)  # the band above
    assert s.wind.vector_at(2000.0) == pytest.approx((-8.0, 0.0), abs=1e-12)  # from east: west
    assert s.site.temperature_c == -5.0
    # the echo is a scenario that loads to the same weather
    again = load_scenario(write_doc(tmp_path, s.echo, "echo.yaml"))
    assert again.wind == s.wind and again.site == s.site


def test_a_single_wind_echoes_as_one_band_and_loads_again(tmp_path: Path) -> None:
    s = load_scenario(write_doc(tmp_path, scenario_doc(wind={"speed": 6, "from_deg": 270})))
    assert s.echo["wind"] == [{"speed": 6.0, "from_deg": 270.0}]
    assert load_scenario(write_doc(tmp_path, s.echo, "echo.yaml")).wind == s.wind


def test_a_strong_wind_above_every_aircraft_is_no_obstacle(tmp_path: Path) -> None:
    # both aircraft fly at 100 m, below the band of 40 m/s: they never meet it
    bands = [{"below_m": 300, "speed": 6, "from_deg": 270}, {"speed": 40, "from_deg": 270}]
    s = load_scenario(write_doc(tmp_path, scenario_doc(wind=bands)))
    assert s.wind.vector_at(1000.0) == pytest.approx((40.0, 0.0), abs=1e-12)
