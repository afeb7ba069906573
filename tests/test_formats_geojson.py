"""fleet.geojson (RFC 7946) and the export command that writes it with the .plan / .waypoints."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.cli.main import main
from clotho_mission.formats.fleet_plan import (
    FleetPlan,
    MissionRecord,
    VehiclePlan,
    write_fleet_plan,
)
from clotho_mission.formats.geojson import (
    GeoJsonVehicle,
    fleet_feature_collection,
    write_fleet_geojson,
)
from clotho_mission.formats.qgc_plan import read_plan
from clotho_mission.formats.waypoints import read_waypoints
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.geometry.path import Path as GeoPath
from clotho_mission.geometry.segments import Segment
from clotho_mission.geometry.turns import make_turn
from clotho_mission.mission import build_mission
from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED, CMD_NAV_WAYPOINT
from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    DeconflictionSettings,
    MissionSettings,
    Origin,
    Pose,
    SpeedLimits,
    Zone,
)
from clotho_mission.timing.trajectory import Trajectory

ORIGIN = Origin(41.1155, 14.1781, 50.0)
FRAME = EnuFrame(ORIGIN)
AIRCRAFT = Aircraft(
    1 / 260, 1e-4, 260.0, 30.0, 10.0, SpeedLimits(12.0, 25.0, 18.0), AccelLimits(-1.0, 1.0)
)
# a zone given clockwise with a counter-clockwise hole: the writer must fix both windings
ZONE = Zone(
    "P1",
    ((2000.0, 2000.0), (2000.0, 2600.0), (2600.0, 2600.0), (2600.0, 2000.0)),
    (((2200.0, 2200.0), (2400.0, 2200.0), (2400.0, 2400.0), (2200.0, 2400.0)),),
)


def _path() -> GeoPath:
    turn = make_turn(0.0, math.pi / 2, TurnLimits(1 / 260, 1e-4))
    segs = [Segment.line(-turn.offset_m - 800.0, 0.0, 0.0, 800.0), *turn.placed_at(0.0, 0.0)]
    e, n, h, _ = segs[-1].end
    segs.append(Segment.line(e, n, h, 800.0))
    return GeoPath.from_segments(segs)


def _vehicle(vid: str, autopilot: str):
    path = _path()
    t = np.arange(0.0, 200.0, 0.1)
    v = np.interp(t, [0, 20, 30, 200], [18, 18, 20, 20])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.1)])
    end = int(np.searchsorted(s, path.length_m)) + 1
    traj = Trajectory(t[:end], s[:end], v[:end], np.gradient(v, t)[:end])
    mission = build_mission(
        vid, path, traj, 100.0, MissionSettings(autopilot=autopilot), FRAME, [ZONE], AIRCRAFT
    )
    return path, traj, mission


def _signed_area(ring: list[list[float]]) -> float:
    return 0.5 * sum(
        ring[i][0] * ring[i + 1][1] - ring[i + 1][0] * ring[i][1] for i in range(len(ring) - 1)
    )


def test_feature_collection_follows_rfc_7946():
    path, _, mission = _vehicle("uav1", "ardupilot")
    samples = path.sample_spacing(5.0)
    lat, lon, _ = FRAME.to_geodetic(samples.east_m, samples.north_m)
    points = [[a, b, 100.0] for a, b in zip(lat, lon)]
    doc = fleet_feature_collection([GeoJsonVehicle("uav1", points, mission.items)], [ZONE], FRAME)
    assert doc["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("path") == 1 and kinds.count("legs") == 1 and kinds.count("zone") == 1
    by_kind = {k: [f for f in doc["features"] if f["properties"]["kind"] == k] for k in set(kinds)}
    path_line = by_kind["path"][0]["geometry"]
    assert path_line["type"] == "LineString"
    assert path_line["coordinates"][0] == pytest.approx(
        [round(lon[0], 7), round(lat[0], 7)]
    )  # [lon, lat]
    legs = by_kind["legs"][0]["geometry"]["coordinates"]
    assert len(legs) == mission.stats.waypoint_count + 2  # hold loiter, A..B, end loiter
    zone = by_kind["zone"][0]["geometry"]
    assert zone["type"] == "Polygon" and len(zone["coordinates"]) == 2
    exterior, hole = zone["coordinates"]
    assert exterior[0] == exterior[-1] and hole[0] == hole[-1]  # closed rings
    assert _signed_area(exterior) > 0 and _signed_area(hole) < 0  # CCW exterior, CW hole
    assert all(14.0 < p[0] < 14.3 and 41.0 < p[1] < 41.2 for p in exterior)


def test_waypoints_carry_seq_command_and_commanded_speed():
    _, _, mission = _vehicle("uav1", "px4")
    doc = fleet_feature_collection([GeoJsonVehicle("uav1", [], mission.items, "px4")])
    waypoints = [f for f in doc["features"] if f["properties"]["kind"] == "waypoint"]
    by_seq = {f["properties"]["seq"]: f["properties"] for f in waypoints}
    speed = None
    for item in mission.items:
        if item.command == CMD_DO_CHANGE_SPEED:
            speed = item.param2
            continue
        if item.command == CMD_NAV_WAYPOINT:
            props = by_seq[item.seq]
            assert (
                props["command"] == "NAV_WAYPOINT" and props["acceptance_radius_m"] == item.param2
            )
            nxt = mission.items[item.seq + 1] if item.seq + 1 < len(mission.items) else None
            expected = (
                nxt.param2 if nxt is not None and nxt.command == CMD_DO_CHANGE_SPEED else speed
            )
            assert props["speed_ms"] == expected
            assert props["alt_rel_m"] == 100.0


def test_written_file_is_plain_json_without_nan(tmp_path: Path):
    _, _, mission = _vehicle("uav1", "ardupilot")
    target = tmp_path / "fleet.geojson"
    write_fleet_geojson(target, [GeoJsonVehicle("uav1", [], mission.items)], [ZONE], FRAME)
    assert json.loads(target.read_text())["type"] == "FeatureCollection"
    with pytest.raises(ValueError, match="frame"):
        fleet_feature_collection([], [ZONE], None)


def _fleet_plan(tmp_path: Path) -> Path:
    vehicles = []
    for vid, autopilot in (("uav1", "ardupilot"), ("uav2", "px4")):
        path, traj, mission = _vehicle(vid, autopilot)
        vehicles.append(
            VehiclePlan(
                id=vid,
                altitude_m=100.0,
                aircraft=AIRCRAFT,
                start=Pose(*path.start_pose),
                goal=Pose(*path.end_pose),
                path=path,
                trajectory=traj,
                mission=MissionRecord(autopilot, mission.items, mission.home),
            )
        )
    plan = FleetPlan("test", ORIGIN, (ZONE,), 0.0, DeconflictionSettings(), tuple(vehicles))
    target = tmp_path / "plan" / "fleet_plan.json"
    target.parent.mkdir()
    write_fleet_plan(target, plan)
    return target


def test_export_command_writes_files_that_load_back(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    plan_file = _fleet_plan(tmp_path)
    out = tmp_path / "out"
    assert main(["export", str(plan_file), "-o", str(out), "--json"]) == 0
    files = json.loads(capsys.readouterr().out)["files"]
    assert sorted(Path(f).name for f in files) == [
        "fleet.geojson",
        "uav1.plan",
        "uav1.waypoints",
        "uav2.plan",
        "uav2.waypoints",
    ]
    _, _, m1 = _vehicle("uav1", "ardupilot")
    _, _, m2 = _vehicle("uav2", "px4")
    assert read_plan(out / "uav1.plan").items == m1.items
    assert read_waypoints(out / "uav2.waypoints", autopilot="px4").items == m2.items
    assert read_plan(out / "uav2.plan").autopilot == "px4"


def test_export_one_format_next_to_the_plan(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    plan_file = _fleet_plan(tmp_path)
    assert main(["export", str(plan_file), "--format", "waypoints"]) == 0
    assert sorted(p.name for p in plan_file.parent.iterdir()) == [
        "fleet_plan.json",
        "uav1.waypoints",
        "uav2.waypoints",
    ]
    assert "wrote" in capsys.readouterr().out


def test_export_of_a_broken_plan_is_an_error_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    bad = tmp_path / "fleet_plan.json"
    bad.write_text("{}")
    assert main(["export", str(bad)]) == 2
    assert capsys.readouterr().err.startswith("error: ")
