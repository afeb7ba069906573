"""`verify --as-flown`: what the mission items command, beside what was planned."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from clotho_mission.cli.main import main
from clotho_mission.formats.fleet_plan import write_fleet_plan
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_WAYPOINT,
    deg_to_e7,
)
from clotho_mission.pipeline import run_pipeline
from clotho_mission.scenario.loader import load_scenario

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


@pytest.fixture(scope="module")
def case3_plan():
    return run_pipeline(load_scenario(MISSIONS / "paper_case3.yaml")).plan


def _verify(path: Path, capsys) -> tuple[int, dict]:
    status = main(["verify", str(path), "--as-flown", "--json"])
    return status, json.loads(capsys.readouterr().out)


def test_case3_as_commanded_keeps_separation_and_clearance(case3_plan, tmp_path, capsys):
    write_fleet_plan(tmp_path / "fleet_plan.json", case3_plan)
    status, doc = _verify(tmp_path, capsys)
    assert status == 0, doc["as_commanded"]["violations"]
    flown = doc["as_commanded"]
    assert flown["min_separation_m"] >= 20.0
    assert {(p["a"], p["b"]) for p in flown["pairs"]} == {
        ("uav1", "uav2"),
        ("uav1", "uav3"),
        ("uav2", "uav3"),
    }
    for v in flown["vehicles"]:
        assert v["commanded_zone_clearance_m"] >= 0.0
        # the commanded legs arrive within a second of the planned trajectory
        assert v["commanded_arrival_s"] == pytest.approx(v["planned_arrival_s"], abs=1.0)


def test_a_waypoint_moved_into_a_zone_is_caught_as_flown(case3_plan, tmp_path, capsys):
    uav1 = case3_plan.vehicle("uav1")
    items = list(uav1.mission.items)
    route = [k for k, i in enumerate(items) if i.command == CMD_NAV_WAYPOINT and k > 0]
    k = route[len(route) // 2]
    # the middle of zone P1 (E 1250 m, N 500 m)
    lat, lon, _ = case3_plan.frame.to_geodetic(1250.0, 500.0)
    items[k] = replace(items[k], x=deg_to_e7(float(lat)), y=deg_to_e7(float(lon)))
    tampered = replace(
        case3_plan,
        vehicles=tuple(
            replace(v, mission=replace(v.mission, items=tuple(items))) if v.id == "uav1" else v
            for v in case3_plan.vehicles
        ),
    )
    write_fleet_plan(tmp_path / "fleet_plan.json", tampered)
    status, doc = _verify(tmp_path, capsys)
    assert status == 1
    assert any("uav1 cuts" in v for v in doc["as_commanded"]["violations"])
    assert doc["ok"] is False


def test_a_speed_ramp_as_micro_legs_is_caught_before_upload(case3_plan, tmp_path, capsys):
    # what made ArduPlane loop in SITL: a speed ramp as waypoints 1.5-2 m apart, each followed
    # by a DO_CHANGE_SPEED, inserted after uav1's first route waypoint
    uav1 = case3_plan.vehicle("uav1")
    items = list(uav1.mission.items)
    hold = next(i for i, it in enumerate(items) if it.command == CMD_NAV_LOITER_UNLIM)
    k = next(i for i in range(hold, len(items)) if items[i].command == CMD_NAV_WAYPOINT)
    nxt = next(i for i in range(k + 1, len(items)) if items[i].command == CMD_NAV_WAYPOINT)
    frame = case3_plan.frame
    e0, n0, _ = frame.to_enu(items[k].lat_deg, items[k].lon_deg, 0.0)
    e1, n1, _ = frame.to_enu(items[nxt].lat_deg, items[nxt].lon_deg, 0.0)
    unit = ((e1 - e0), (n1 - n0))
    length = float((unit[0] ** 2 + unit[1] ** 2) ** 0.5)
    speed = next(it for it in items if it.command == CMD_DO_CHANGE_SPEED)
    ramp = []
    for j in range(1, 26):
        d = 1.75 * j
        lat, lon, _ = frame.to_geodetic(e0 + unit[0] * d / length, n0 + unit[1] * d / length)
        ramp += [
            replace(items[k], x=deg_to_e7(float(lat)), y=deg_to_e7(float(lon)), param2=1.0),
            replace(speed, param2=speed.param2 + 0.02 * j),
        ]
    changed = [*items[: k + 1], *ramp, *items[k + 1 :]]
    changed = [it.with_seq(i) for i, it in enumerate(changed)]
    tampered = replace(
        case3_plan,
        vehicles=tuple(
            replace(v, mission=replace(v.mission, items=tuple(changed))) if v.id == "uav1" else v
            for v in case3_plan.vehicles
        ),
    )
    write_fleet_plan(tmp_path / "fleet_plan.json", tampered)
    status, doc = _verify(tmp_path, capsys)
    assert status == 1
    skipped = [v for v in doc["as_commanded"]["violations"] if "would be skipped" in v]
    assert len(skipped) >= 20 and all(v.startswith("as commanded, uav1:") for v in skipped)
