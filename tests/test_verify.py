"""Independent dense verification of timed fleet plans (timing.verify_fleet)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    DeconflictionSettings,
    SpeedLimits,
    Zone,
)
from clotho_mission.timing import (
    TimingVehicle,
    Trajectory,
    VerifyVehicle,
    constant_speed,
    deconflict,
    verify_fleet,
)

SPEED = SpeedLimits(min_ms=5.0, max_ms=25.0, cruise_ms=18.0)
ACCEL = AccelLimits(min_ms2=-10.0, max_ms2=10.0)
AIRCRAFT = Aircraft(
    kappa_max_per_m=1 / 260.0,
    sigma_max_per_m2=1e-4,
    min_turn_radius_m=260.0,
    bank_max_deg=13.8,
    bank_rate_max_deg_s=10.0,
    speed=SPEED,
    accel=ACCEL,
)


def line(east: float, north: float, heading_deg: float, length: float) -> Path:
    return Path((Segment.line(east, north, math.radians(heading_deg), length),))


def planned_crossing():
    paths = {"lead": line(-1000.0, 0.0, 0.0, 2000.0), "wing": line(0.0, -1000.0, 90.0, 2000.0)}
    timing = deconflict(
        [TimingVehicle(k, p, 100.0, SPEED, ACCEL) for k, p in paths.items()],
        DeconflictionSettings(safety_distance_m=20.0, priority=("lead", "wing")),
    )
    return paths, timing


def as_verify(paths, trajectories, altitudes=None):
    altitudes = altitudes or {}
    return [
        VerifyVehicle(k, paths[k], trajectories[k], altitudes.get(k, 100.0), AIRCRAFT)
        for k in paths
    ]


def test_a_deconflicted_plan_verifies_clean():
    paths, timing = planned_crossing()
    report = verify_fleet(as_verify(paths, timing.trajectories), [], 20.0)
    assert report.ok, report.violations
    assert report.min_separation_m >= 20.0
    assert report.matrix(["lead", "wing"])[0, 1] == pytest.approx(report.min_separation_m)


def test_verify_catches_a_tampered_plan_where_two_aircraft_meet():
    paths, timing = planned_crossing()
    tampered = dict(timing.trajectories)
    tampered["wing"] = constant_speed(2000.0, 18.0)  # back to the reference: they meet at (0, 0)
    report = verify_fleet(as_verify(paths, tampered), [], 20.0)
    assert not report.ok
    (v,) = [v for v in report.violations if v.kind == "separation"]
    assert v.vehicles == ("lead", "wing")
    assert v.t_s == pytest.approx(1000.0 / 18.0, abs=0.01)
    assert v.place_en_m == pytest.approx((0.0, 0.0), abs=0.5)
    assert report.min_separation_m < 0.5
    assert "lead and wing come" in v.message


def test_verify_finds_a_minimum_between_coarse_samples():
    # head-on at 50 m/s closing with a 20.5 m lateral offset: the minimum lasts an instant
    paths = {"a": line(0.0, 0.0, 0.0, 2000.0), "b": line(2000.0, 20.5, 180.0, 2000.0)}
    traj = {"a": constant_speed(2000.0, 25.0), "b": constant_speed(2000.0, 25.0)}
    report = verify_fleet(as_verify(paths, traj), [], 20.0)
    assert report.ok
    assert report.min_separation_m == pytest.approx(20.5, abs=1e-3)
    report = verify_fleet(as_verify(paths, traj), [], 21.0)
    assert [v.kind for v in report.violations] == ["separation"]


def test_verify_reports_speed_acceleration_and_consistency_violations():
    paths = {"a": line(0.0, 0.0, 0.0, 100.0)}
    t = np.array([0.0, 2.0, 4.0])
    bad = Trajectory(
        t, np.array([0.0, 57.0, 100.0]), np.array([30.0, 26.0, 18.0]), np.array([-2.0, -4.0, 0.0])
    )
    report = verify_fleet(as_verify(paths, {"a": bad}), [], 20.0)
    kinds = sorted({v.kind for v in report.violations})
    assert kinds == ["speed", "trajectory"]
    speed = next(v for v in report.violations if v.kind == "speed")
    assert "30.000 m/s outside [5, 25] at t = 0.00 s" in speed.message
    fast = Trajectory(
        np.array([0.0, 1.0]), np.array([0.0, 15.0]), np.array([10.0, 20.0]), np.array([10.5, 10.5])
    )
    # 10 -> 20 m/s in 1 s needs 10 m/s^2 but a says 10.5: both inconsistent and out of bounds
    report = verify_fleet(as_verify({"a": line(0, 0, 0, 15.0)}, {"a": fast}), [], 20.0)
    assert {v.kind for v in report.violations} == {"acceleration", "trajectory"}


def test_verify_checks_curvature_sharpness_and_continuity():
    tight = Segment.arc(0.0, 0.0, 0.0, 1 / 100.0, 50.0)  # radius 100 m < 260 m
    e, n, h, _ = tight.end
    jump = Segment.line(e + 5.0, n, h, 100.0)  # 5 m gap and a curvature jump
    path = Path((tight, jump))
    traj = constant_speed(path.length_m, 18.0)
    report = verify_fleet([VerifyVehicle("a", path, traj, 100.0, AIRCRAFT)], [], 20.0)
    kinds = [v.kind for v in report.violations]
    assert kinds.count("curvature") == 1 and kinds.count("continuity") == 1
    # each says when the aircraft flies it: the join is reached after the 50 m arc at 18 m/s
    join = next(v for v in report.violations if v.kind == "continuity")
    assert join.t_s == pytest.approx(50.0 / 18.0)
    sharp = Path((Segment.clothoid(0.0, 0.0, 0.0, 0.0, 1e-3, 3.0),))
    report = verify_fleet(
        [VerifyVehicle("a", sharp, constant_speed(3.0, 18.0), 100.0, AIRCRAFT)], [], 20.0
    )
    assert [v.kind for v in report.violations] == ["sharpness"]


def test_verify_reports_zone_entries_with_time_and_place():
    zone = Zone("P1", ((400.0, -50.0), (600.0, -50.0), (600.0, 50.0), (400.0, 50.0)))
    edge = Zone(
        "E", ((0.0, 0.0), (100.0, 0.0), (100.0, -30.0), (0.0, -30.0))
    )  # path runs along its edge
    paths = {"a": line(0.0, 0.0, 0.0, 1000.0)}
    report = verify_fleet(as_verify(paths, {"a": constant_speed(1000.0, 20.0)}), [zone, edge], 20.0)
    (v,) = report.violations
    assert v.kind == "zone" and "zone P1" in v.message
    assert v.t_s == pytest.approx(20.0, abs=0.1)
    assert v.place_en_m == pytest.approx((400.0, 0.0), abs=1.0)


# -- the command line --------------------------------------------------------------------------


def write_plan(tmp_path, trajectories=None):
    from clotho_mission.formats.fleet_plan import FleetPlan, VehiclePlan, write_fleet_plan
    from clotho_mission.scenario.model import Origin, Pose

    paths, timing = planned_crossing()
    trajectories = trajectories or timing.trajectories
    vehicles = tuple(
        VehiclePlan(
            id=k,
            altitude_m=100.0,
            aircraft=AIRCRAFT,
            start=Pose(*paths[k].start_pose),
            goal=Pose(*paths[k].end_pose),
            path=paths[k],
            trajectory=trajectories[k],
        )
        for k in paths
    )
    plan = FleetPlan(
        name="crossing",
        origin=Origin(41.0, 14.0, 50.0),
        zones=(),
        margin_m=0.0,
        deconfliction=DeconflictionSettings(safety_distance_m=20.0, priority=("lead", "wing")),
        vehicles=vehicles,
    )
    out = tmp_path / "fleet_plan.json"
    write_fleet_plan(out, plan)
    return out


def test_verify_command_passes_a_clean_plan_and_fails_a_tampered_one(tmp_path, capsys):
    import json

    from clotho_mission.cli.main import main

    clean = write_plan(tmp_path)
    assert main(["verify", str(clean)]) == 0
    assert "plan verified" in capsys.readouterr().out
    # tamper: the wing flies its undisturbed reference and meets the lead at the crossing
    data = json.loads(clean.read_text())
    wing = next(v for v in data["vehicles"] if v["id"] == "wing")
    wing["trajectory"].update(constant_speed(2000.0, 18.0).resampled(0.1).to_dict())
    clean.write_text(json.dumps(data))
    assert main(["verify", str(clean), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is False
    (bad,) = [v for v in report["violations"] if v["kind"] == "separation"]
    assert bad["vehicles"] == ["lead", "wing"]
    assert bad["t_s"] == pytest.approx(55.56, abs=0.05)
    assert main(["verify", str(tmp_path)]) == 1
    assert "lead and wing come" in capsys.readouterr().out
