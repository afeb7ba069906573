"""Whole-flight safety: the occupancy of every phase, one separation check over it, the placement
of holds and end loiters, and `plan` / `verify` refusing a fleet that loses R_safe anywhere.

Independent references: circle geometry by hand (annulus gaps), straight-line kinematics, and the
project's own missions checked against distances computed here from the items' coordinates.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    MissionItem,
    deg_to_e7,
)
from clotho_mission.safety.footprint import annulus
from clotho_mission.safety.occupancy import (
    ALTITUDE_BAND_M,
    Occupancy,
    Track,
    Volume,
    loiter_band_m,
    occupancy,
)
from clotho_mission.safety.separation import (
    closest_approaches,
    losses,
    pair_separation,
)
from clotho_mission.scenario.model import Origin

ROOT = Path(__file__).resolve().parents[1]
FRAME = EnuFrame(Origin(41.0, 14.0, 50.0))


def _pos(e: float, n: float) -> tuple[int, int]:
    lat, lon, _ = FRAME.to_geodetic(e, n, 100.0)
    return deg_to_e7(float(lat)), deg_to_e7(float(lon))


def _item(command: int, e: float = 0.0, n: float = 0.0, z: float = 100.0, **kw: float) -> MissionItem:
    x, y = _pos(e, n)
    frame = FRAME_MISSION if command == CMD_DO_CHANGE_SPEED else FRAME_GLOBAL_RELATIVE_ALT
    return MissionItem(seq=0, frame=frame, command=command, x=x, y=y, z=z, **kw)


def _mission(route: list[tuple[float, float]], end: MissionItem | None, speed: float = 20.0):
    items = [
        MissionItem(seq=0, frame=FRAME_MISSION, command=CMD_DO_CHANGE_SPEED, param2=speed),
        *[_item(CMD_NAV_WAYPOINT, e, n) for e, n in route],
    ]
    if end is not None:
        items.append(end)
    return tuple(it.with_seq(i) for i, it in enumerate(items))


def _straight(e0: float, n0: float, e1: float, n1: float, speed: float, up: float = 100.0) -> Track:
    length = math.hypot(e1 - e0, n1 - n0)
    t = np.linspace(0.0, length / speed, 201)
    f = t / t[-1]
    return Track(t, e0 + f * (e1 - e0), n0 + f * (n1 - n0), np.full(len(t), up))


def _occ(vid: str, route: list[tuple[float, float]], end: MissionItem | None, speed: float = 20.0):
    track = _straight(*route[0], *route[-1], speed)
    return occupancy(
        vid, _mission(route, end, speed), FRAME, track, turn_radius_m=100.0, runin_speed_ms=speed
    )


def test_two_end_loiters_that_overlap_at_one_altitude_lose_separation():
    # centres 200 m apart, radius 320 m: the circles cross (the bundled case 3 before the fix)
    a = _occ("a", [(0, 0), (2000, 0)], _item(CMD_NAV_LOITER_UNLIM, 2000, 0, param3=320.0))
    b = _occ("b", [(0, 200), (2000, 200)], _item(CMD_NAV_LOITER_UNLIM, 2000, 200, param3=320.0))
    hits = {h.phases: h for h in pair_separation(a, b)}
    assert hits["end loiter/end loiter"].min_m == 0.0
    assert losses(list(hits.values()), 20.0)


def test_end_loiters_apart_by_more_than_their_bands_keep_separation_by_the_hand_computed_gap():
    r = 100.0
    gap = 2000.0 - 2 * (r + loiter_band_m(r))  # centre distance minus both outer radii
    a = _occ("a", [(0, 0), (1000, 0)], _item(CMD_NAV_LOITER_UNLIM, 1000, 0, param3=r))
    b = _occ("b", [(0, 5000), (3000, 5000)], _item(CMD_NAV_LOITER_UNLIM, 3000, 0, param3=r))
    hit = next(h for h in pair_separation(a, b) if h.phases == "end loiter/end loiter")
    assert hit.min_m == pytest.approx(gap, abs=0.5)


def test_stacked_loiters_are_separated_by_their_altitude_gap_less_the_bands():
    e = (annulus(0.0, 0.0, 300.0, 60.0),)
    low = Volume("a", "hold", e, 100 - ALTITUDE_BAND_M, 100 + ALTITUDE_BAND_M, -math.inf, 0.0)
    high = Volume("b", "hold", e, 130 - ALTITUDE_BAND_M, 130 + ALTITUDE_BAND_M, -math.inf, 0.0)
    (hit,) = pair_separation(Occupancy("a", (), (low,)), Occupancy("b", (), (high,)))
    assert hit.min_m == pytest.approx(30.0 - 2 * ALTITUDE_BAND_M)
    # a hold moved onto the other's altitude (a stacked hold landing on another's layer)
    same = Volume("b", "hold", e, 95.0, 105.0, -math.inf, 0.0)
    (hit,) = pair_separation(Occupancy("a", (), (low,)), Occupancy("b", (), (same,)))
    assert hit.min_m == 0.0


def test_an_aircraft_still_arriving_is_checked_against_one_already_in_its_end_loiter():
    # a arrives at t = 50 s and circles round (1000, 100) with radius 100 m; b flies north along
    # e = 1150 m from t = 0 to 150 s, so it passes 50 - band m from a's circle while a circles
    a = _occ("a", [(0, 0), (1000, 0)], _item(CMD_NAV_LOITER_UNLIM, 1000, 100, param3=100.0))
    track = _straight(1150, -1500, 1150, 1500, 20.0)
    b = occupancy("b", _mission([(1150, -1500), (1150, 1500)], None), FRAME, track,
                  turn_radius_m=100.0, runin_speed_ms=20.0)
    hit = next(h for h in pair_separation(a, b) if h.phases == "end loiter/route")
    expected = math.hypot(1150 - 1000, 0.0) - (100 + loiter_band_m(100))
    assert hit.min_m == pytest.approx(expected, abs=0.5)
    assert hit.t_s == pytest.approx((1500 + 100) / 20.0, abs=0.5)  # abeam the centre, after a arrived


def test_the_end_loiter_is_not_checked_before_the_arrival():
    # b passes right over a's loiter, but before a gets there: no conflict
    a = _occ("a", [(0, 0), (4000, 0)], _item(CMD_NAV_LOITER_UNLIM, 4000, 100, param3=100.0))
    track = _straight(4000, -1000, 4000, 1000, 20.0)  # over a's loiter during t = 0..100 s
    b = occupancy("b", _mission([(4000, -1000), (4000, 1000)], None), FRAME, track,
                  turn_radius_m=100.0, runin_speed_ms=20.0)
    assert all(h.phases != "end loiter/route" for h in pair_separation(a, b))


def test_closest_approach_of_two_crossing_tracks_is_where_the_kinematics_put_it():
    a = _straight(0, 0, 2000, 0, 20.0)
    b = _straight(1000, -1000, 1000, 1000, 20.0, up=110.0)
    (hit,) = closest_approaches({"a": a, "b": b}, dt_s=0.01)
    assert hit.min_m == pytest.approx(10.0, abs=0.05) and hit.t_s == pytest.approx(50.0, abs=0.02)


def test_run_in_alternatives_all_pass_the_start_point_at_time_zero():
    hold = _item(CMD_NAV_LOITER_UNLIM, -800, 0, param3=250.0)
    items = [
        MissionItem(seq=0, frame=FRAME_MISSION, command=CMD_DO_CHANGE_SPEED, param2=18.0),
        hold,
        _item(CMD_NAV_WAYPOINT, 0, 0),
        _item(CMD_NAV_WAYPOINT, 1000, 0),
    ]
    items = [it.with_seq(i) for i, it in enumerate(items)]
    occ = occupancy("a", items, FRAME, _straight(0, 0, 1000, 0, 18.0), turn_radius_m=100.0,
                    runin_speed_ms=18.0)
    runin = next(p for p in occ.timed if p.phase == "run-in")
    assert runin.t_s[-1] == 0.0
    # every release point ends within a few metres of A, and starts on the hold circle
    assert np.max(np.hypot(runin.east_m[:, -1], runin.north_m[:, -1])) < 30.0
    for k in range(runin.east_m.shape[0]):
        first = int(np.argmax(runin.valid[k]))
        r = math.hypot(runin.east_m[k, first] + 800, runin.north_m[k, first])
        assert r == pytest.approx(250.0, abs=20.0)
    hold_volume = next(v for v in occ.volumes if v.phase == "hold")
    # the hold is occupied until the latest release, which is before A
    assert -60.0 < hold_volume.t_to_s < 0.0


@pytest.fixture(scope="module")
def case3_run():
    from clotho_mission.pipeline import run_pipeline
    from clotho_mission.scenario.loader import load_scenario

    return run_pipeline(load_scenario(ROOT / "missions" / "paper_case3.yaml"))


def _loiter_centres(run):
    out = {}
    for vid, m in run.missions.items():
        loiter = m.items[-1]
        assert loiter.command == CMD_NAV_LOITER_UNLIM
        e, n, _ = FRAME_OF(run).to_enu(loiter.lat_deg, loiter.lon_deg, 0.0)
        out[vid] = (float(e), float(n), abs(loiter.param3), loiter.z)
    return out


def FRAME_OF(run):  # noqa: N802 - a small accessor for the tests
    return run.plan.frame


def test_case3_end_loiters_no_longer_overlap_at_one_altitude(case3_run):
    centres = _loiter_centres(case3_run)
    ids = sorted(centres)
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            ea, na, ra, za = centres[a]
            eb, nb, rb, zb = centres[b]
            vertical = abs(za - zb) - 2 * ALTITUDE_BAND_M
            horizontal = math.hypot(ea - eb, na - nb) - (ra + loiter_band_m(ra)) - (rb + loiter_band_m(rb))
            assert math.hypot(max(horizontal, 0.0), max(vertical, 0.0)) >= 20.0, (a, b)


def test_case3_is_separated_in_every_phase_as_planned_and_as_commanded(case3_run):
    assert case3_run.ok, case3_run.plan.verification
    for report in case3_run.whole_flight:
        assert not report.losses, [h.message(20.0) for h in report.losses]
        assert {"hold/hold", "hold/run-in", "route/route", "run-in/run-in",
                "end loiter/end loiter"} <= set(report.per_phase)


def test_case3_stacked_holds_never_share_a_layer_when_their_circles_overlap(case3_run):
    holds = {}
    for vid, m in case3_run.missions.items():
        h = m.items[m.stats.hold_seq]
        e, n, _ = FRAME_OF(case3_run).to_enu(h.lat_deg, h.lon_deg, 0.0)
        holds[vid] = (float(e), float(n), abs(h.param3), h.z)
    ids = sorted(holds)
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            ea, na, ra, za = holds[a]
            eb, nb, rb, zb = holds[b]
            overlap = math.hypot(ea - eb, na - nb) < ra + rb + 2 * loiter_band_m(ra) + 20.0
            if overlap:
                assert abs(za - zb) >= 20.0 + 2 * ALTITUDE_BAND_M, (a, b)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


def test_plan_writes_no_missions_for_a_fleet_that_loses_separation_in_its_end_phase(tmp_path):
    # two aircraft fly parallel 60 m apart (separated on the route) and end in RTL: both return
    # to one home at one RTL altitude, which no placement can separate
    from clotho_mission.cli.main import main

    scenario = _write(
        tmp_path,
        """
version: 1
name: rtl pair
origin: {lat: 41.0, lon: 14.0, alt: 50}
aircraft:
  min_turn_radius: 200
  bank_rate_max_deg_s: 10
  speed: {min: 12, max: 25, cruise: 18}
  accel: {min: -1, max: 1}
deconfliction: {safety_distance: 20}
vehicles:
  - {id: a, start: {east: 0, north: 0}, start_heading: 90, goal: {east: 3000, north: 0}, goal_heading: 90, altitude: 100}
  - {id: b, start: {east: 0, north: 60}, start_heading: 90, goal: {east: 3000, north: 60}, goal_heading: 90, altitude: 100}
mission: {autopilot: ardupilot, start: immediate, end: rtl}
""",
    )
    out = tmp_path / "out"
    status = main(["plan", str(scenario), "-o", str(out), "--json"])
    assert status == 1
    assert not list(out.glob("*.waypoints")) and not list(out.glob("*.plan"))


def test_verify_fails_a_plan_whose_end_loiters_overlap(tmp_path, capsys):
    # the bundled case 3 as it was planned before the placement: loiters centred on the goals
    from clotho_mission.cli.main import main
    from clotho_mission.formats.fleet_plan import read_fleet_plan, write_fleet_plan
    from clotho_mission.pipeline import run_pipeline
    from clotho_mission.scenario.loader import load_scenario

    run = run_pipeline(load_scenario(ROOT / "missions" / "paper_case3.yaml"))
    plan = run.plan
    frame = plan.frame
    vehicles = []
    for v in plan.vehicles:
        items = list(v.mission.items)
        b = items[run.missions[v.id].stats.end_seq]
        loiter = items[-1]
        from dataclasses import replace

        items = items[: run.missions[v.id].stats.end_seq + 1] + [
            replace(loiter, x=b.x, y=b.y, z=100.0, param3=320.0, seq=run.missions[v.id].stats.end_seq + 1)
        ]
        vehicles.append(replace(v, mission=replace(v.mission, items=tuple(items))))
    write_fleet_plan(tmp_path / "fleet_plan.json", replace(plan, vehicles=tuple(vehicles)))
    capsys.readouterr()
    status = main(["verify", str(tmp_path / "fleet_plan.json"), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert status == 1
    assert any("end loiter" in v["message"] and v["kind"] == "whole-flight" for v in doc["violations"])
    assert read_fleet_plan(tmp_path / "fleet_plan.json").vehicles[0].id == "uav1"
    assert frame is not None


def test_a_takeoff_that_climbs_through_another_hold_is_advice_not_a_refusal(tmp_path):
    # case 3 launched from one home: the climbs to the holds cross the others' holds. When each
    # aircraft is launched is the operator's choice, so plan writes the missions and says so.
    import yaml

    from clotho_mission.pipeline import run_pipeline
    from clotho_mission.scenario.loader import load_scenario

    raw = yaml.safe_load((ROOT / "missions" / "paper_case3.yaml").read_text())
    raw["mission"]["takeoff"] = {"pitch_deg": 12, "altitude": 50}
    path = tmp_path / "case3_takeoff.yaml"
    path.write_text(yaml.safe_dump(raw))
    run = run_pipeline(load_scenario(path))
    assert run.ok, run.plan.verification
    planned = next(w for w in run.whole_flight if w.model == "planned")
    advice = planned.advice
    assert advice and all("takeoff" in (a.phase_a, a.phase_b) for a in advice)
    # and a takeoff phase is really modelled: a corridor from home, from the ground up
    assert any("takeoff" in a.phases for a in planned.approaches)
