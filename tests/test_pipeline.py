"""The whole pipeline on the paper's fleet case, and fleet_plan.json as the contract between commands."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.errors import FormatError
from clotho_mission.formats.fleet_plan import (
    PATH_POINT_STEP_M,
    TRAJECTORY_STEP_S,
    fleet_plan_to_dict,
    read_fleet_plan,
    write_fleet_plan,
)
from clotho_mission.pipeline import run_pipeline
from clotho_mission.scenario.loader import load_scenario

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


@pytest.fixture(scope="module")
def case3_run():
    return run_pipeline(load_scenario(MISSIONS / "paper_case3.yaml"))


def test_case3_plan_is_verified_and_separated(case3_run):
    run = case3_run
    assert run.ok, run.plan.verification
    assert run.verification.min_separation_m >= 20.0
    for v in run.plan.vehicles:
        # paths start at A and end at B with the prescribed headings
        e, n, h = v.path.start_pose
        assert (e, n) == pytest.approx((v.start.east_m, v.start.north_m), abs=1e-6)
        assert math.remainder(h - v.start.heading_rad, math.tau) == pytest.approx(0, abs=1e-9)
        e, n, h = v.path.end_pose
        assert (e, n) == pytest.approx((v.goal.east_m, v.goal.north_m), abs=1e-6)
        assert math.remainder(h - v.goal.heading_rad, math.tau) == pytest.approx(0, abs=1e-9)
        # the trajectory covers the whole path from t = 0
        assert v.trajectory.t_s[0] == 0.0
        assert v.trajectory.s_m[-1] == pytest.approx(v.path.length_m, abs=1e-3)
        assert v.mission is not None and len(v.mission.items) > 3


def test_fleet_plan_has_the_keys_design_fixes(case3_run, tmp_path):
    out = tmp_path / "fleet_plan.json"
    write_fleet_plan(out, case3_run.plan)
    doc = json.loads(out.read_text())
    assert doc["format"] == "clotho-mission/fleet-plan" and doc["version"] == 1
    assert set(doc["origin"]) == {"lat", "lon", "alt"}
    assert doc["scenario"]["vehicles"][0]["id"] == "uav1"
    for v in doc["vehicles"]:
        path = v["path"]
        assert path["length_m"] == pytest.approx(sum(s["length_m"] for s in path["segments"]))
        assert {s["kind"] for s in path["segments"]} <= {"line", "clothoid", "arc"}
        # points at most 5 m apart along the path, from start to goal
        pts = np.array(path["points"])
        assert pts.shape[1] == 3
        frame = case3_run.plan.frame
        e, n, _ = frame.to_enu(pts[:, 0], pts[:, 1])
        step = np.hypot(np.diff(e), np.diff(n))
        assert step.max() <= PATH_POINT_STEP_M + 1e-3
        traj = v["trajectory"]
        assert traj["t_s"][0] == 0.0
        assert np.max(np.diff(traj["t_s"])) <= TRAJECTORY_STEP_S + 1e-9
        assert len(traj["points"]) == len(traj["t_s"]) == len(traj["v_ms"]) == len(traj["a_ms2"])
        items = v["mission"]["items"]
        assert all(len(i["params"]) == 7 for i in items)
        assert [i["seq"] for i in items] == list(range(len(items)))
    sep = doc["separation"]
    assert sep["min_m"] >= 20.0
    assert {(p["a"], p["b"]) for p in sep["pairs"]} == {
        ("uav1", "uav2"),
        ("uav1", "uav3"),
        ("uav2", "uav3"),
    }


def test_fleet_plan_round_trips_exactly(case3_run, tmp_path):
    first = tmp_path / "a.json"
    write_fleet_plan(first, case3_run.plan)
    back = read_fleet_plan(first)
    for a, b in zip(case3_run.plan.vehicles, back.vehicles):
        assert a.path == b.path  # segments bit for bit
        assert a.mission == b.mission
        assert a.aircraft == b.aircraft
    assert back.zones == case3_run.plan.zones
    assert back.deconfliction == case3_run.plan.deconfliction
    second = tmp_path / "b.json"
    write_fleet_plan(second, back)
    assert first.read_bytes() == second.read_bytes()
    assert fleet_plan_to_dict(back)["vehicles"][0]["trajectory"]["t_s"][-1] == pytest.approx(
        case3_run.plan.vehicles[0].trajectory.arrival_s
    )


@pytest.mark.parametrize(
    ("mutate", "key", "words"),
    [
        (lambda d: d.update(format="something-else"), "format", "expected"),
        (lambda d: d.update(version=7), "version", "expected 1"),
        (lambda d: d.pop("origin"), "origin", "missing"),
        (lambda d: d["origin"].update(lat="north"), "origin.lat", "expected int/float"),
        (lambda d: d["vehicles"][1].pop("id"), "vehicles[1].id", "missing"),
        (
            lambda d: d["vehicles"][0]["path"]["segments"][0].pop("kind"),
            "vehicles[0].path.segments",
            "malformed",
        ),
        (
            lambda d: d["vehicles"][2]["mission"]["items"][3]["params"].pop(),
            "vehicles[2].mission.items[3].params",
            "7 parameters",
        ),
        (
            lambda d: d["vehicles"][1]["mission"]["speed_schedule"]["issue_t_s"].__setitem__(0, "x"),
            "vehicles[1].mission.speed_schedule.issue_t_s",
            "list of numbers",
        ),
        (
            lambda d: d["vehicles"][0]["mission"]["speed_schedule"]["ground_ms"].pop(),
            "vehicles[0].mission.speed_schedule",
            "one speed per issue time",
        ),
    ],
)
def test_bad_fleet_plans_name_file_and_key(case3_run, tmp_path, mutate, key, words):
    doc = fleet_plan_to_dict(case3_run.plan)
    mutate(doc)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(FormatError) as err:
        read_fleet_plan(bad)
    problem = err.value.problems[0]
    assert problem.file == str(bad)
    assert problem.key == key
    assert words in problem.message


def test_unreadable_fleet_plan_is_a_format_error(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": ')
    with pytest.raises(FormatError, match="not valid JSON"):
        read_fleet_plan(broken)
    with pytest.raises(FormatError, match="cannot read"):
        read_fleet_plan(tmp_path / "absent.json")


def test_hold_loiters_never_come_within_the_safety_distance(case3_run):
    # Holding aircraft circle before t = 0, outside the timed plan: their circles must be kept
    # apart in 3-D (here, by stacking them in altitude layers).
    frame = case3_run.plan.frame
    holds = []
    for v in case3_run.plan.vehicles:
        loiters = [i for i in v.mission.items if i.command == 17]  # NAV_LOITER_UNLIM
        hold = loiters[0]
        e, n, _ = frame.to_enu(hold.lat_deg, hold.lon_deg)
        holds.append((float(e), float(n), abs(hold.param3), hold.z))
    safety = case3_run.plan.deconfliction.safety_distance_m
    for i, (ea, na, ra, za) in enumerate(holds):
        for eb, nb, rb, zb in holds[i + 1 :]:
            horizontal_gap = math.hypot(ea - eb, na - nb) - ra - rb
            assert abs(za - zb) >= safety or horizontal_gap >= safety
