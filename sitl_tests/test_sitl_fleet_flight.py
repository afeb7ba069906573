"""A planned, deconflicted fleet flown by ArduPlane SITL instances, measured against the plan.

The whole product chain on real autopilots: the bundled scenario (data/sitl_crossing.yaml, three
aircraft whose 2 km routes cross at one altitude) is planned by ``pipeline.plan_scenario``; a fleet
file names one SITL instance per aircraft; ``fleet.runner.upload_fleet`` uploads and verifies every
mission; the harness arms the aircraft in AUTO (NAV_TAKEOFF, then the hold loiter), waits until
every one circles its hold, and ``fleet.release.release_fleet`` (the logic of ``clotho-mission
start``) releases them: timed (the default), each vehicle at its own instant so that the fleet
passes its start points A at one predicted instant T0; or all at one moment when
ARDUPILOT_SITL_RELEASE=simultaneous (the old behaviour, for comparison). Positions come from a
second port (SERIAL2, GLOBAL_POSITION_INT at 10 Hz of sim time) and are compared with the plan:

* cross-track error: distance of the flown track between A and B from the planned path;
* arrival-time error: flown time from A to B minus the planned trajectory's duration;
* A passage: each vehicle's closest approach to A on the common clock (below), its spread over
  the fleet, and (timed) its error against the predicted T0;
* minimum pairwise distance: on the common clock, each vehicle's sim time since one wall instant
  (the predicted T0, or the common release moment); the instances run their own sim clocks.

With ARDUPILOT_SITL_POST_ARRIVAL_S (sim seconds, default 5) the recording goes on that long
after the last aircraft has made its final item current (its end loiter); the closest approach of
every pair is reported per pair of phases (hold, run-in, route, end loiter; with the project's one
separation check, through sitl_tests/flight_phases.py).

The bundled cases (the paper's case 3; the 10-aircraft corridor missions/paper_case4_10uav.yaml,
flown only with ARDUPILOT_SITL_TEN=1, at ARDUPILOT_SITL_SPEEDUP 3) are held to issue 8's goals:
no aircraft more than 10 m from its planned path between A and B and, released on time, every
pair of phases at least R_safe apart as flown.

Other assertions are loose where the airframe's own L1/TECS controllers set the figure; the figures
are printed, and written as JSON (flight_<case>.json, with the flown tracks) into the folder
ARDUPILOT_SITL_REPORT when that is set.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from clotho_mission.fleet.config import load_fleet
from clotho_mission.fleet.missions import resolve_missions
from clotho_mission.fleet.release import release_fleet
from clotho_mission.fleet.runner import upload_fleet
from clotho_mission.formats.fleet_plan import FleetPlan, VehiclePlan
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.items import CMD_NAV_LOITER_UNLIM
from clotho_mission.pipeline import plan_scenario
from clotho_mission.scenario.loader import load_scenario
from flight_phases import phase_minima
from sitl_harness import (
    MSG_GLOBAL_POSITION_INT,
    MSG_MISSION_CURRENT,
    PLANE_MODE_AUTO,
    HomeLocation,
    PositionRecorder,
    SitlError,
    SitlInstance,
    closest_approach,
    first_passage,
    min_pairwise_distance,
    mission_current,
    polyline_distance,
    sitl_fleet,
    speedup,
    summary,
    write_fleet_file,
)

SCENARIO = Path(__file__).parent / "data" / "sitl_crossing.yaml"
MISSIONS = Path(__file__).parent.parent / "missions"
#: the bundled cases flown with a takeoff added: the paper's case 3 and the 10-aircraft corridor
PAPER_CASES = {
    "paper_case3": MISSIONS / "paper_case3.yaml",
    "paper_case4_10uav": MISSIONS / "paper_case4_10uav.yaml",
}
#: what the paper's case needs to be flown from the ground: a NAV_TAKEOFF (its file has none)
TAKEOFF = {"pitch_deg": 12, "altitude": 50}

#: wall-clock bounds of the phases (at speedup 10 the sim covers 10x as much)
BOOT_AND_HOLD_WALL_S = 240.0
ROUTE_WALL_S = 240.0
#: timed release, bounds with margin over what was measured at speedup 10 (seconds of sim time,
#: sitl runs v7-v9 of 2026-12-14): the spread of the fleet's passages of A and any passage's
#: distance from the predicted T0. paper_case3: spread 0.50-1.13 s, error <= 1.4 s over 6 flights
#: (released together: 23.1-24.4 s). crossing: uav1 and uav3 within 0.9 s, but uav2 passes A
#: 6-9.6 s late in 5 of 8 flights (spread 1.2-9.9 s; together: 6.4-8.7 s), a prediction error
#: of its position round the hold circle not yet understood: the bound says so.
TIMED_A_SPREAD_S = {"paper_case3": 3.0, "paper_case4_10uav": 3.0, "crossing": 12.0}
TIMED_A_ERROR_S = {"paper_case3": 3.0, "paper_case4_10uav": 3.0, "crossing": 12.0}
#: the slowest true airspeed the 10-aircraft case may plan: the SITL plane's AIRSPEED_MIN
#: (10 m/s EAS, Tools/autotest/models/plane.parm) is 10.07 m/s TAS at 150 m AMSL, and a plan at
#: 10.0 m/s TAS commands 9.94 m/s EAS, which `upload` refuses (measured); with a margin
SITL_AIRSPEED_MIN = 10.5
#: B's passage is the closest approach of the first visit within this distance of B (the
#: cross-track bound below)
B_CAPTURE_M = 80.0
#: issue 8: no aircraft more than this from its planned path between A and B (the bundled cases)
PATH_GOAL_M = 10.0
#: how close the aircraft must be to its hold circle (and altitude) before the release
HOLD_TOLERANCE_M = 40.0


def _wall_scale() -> float:
    """The wall-clock bounds are for speedup 10; a slower sim (10 instances at 3-5) needs more."""
    return max(1.0, 10.0 / speedup())


def post_arrival_s() -> float:
    """Sim seconds recorded after the last arrival (ARDUPILOT_SITL_POST_ARRIVAL_S, default 5)."""
    return float(os.environ.get("ARDUPILOT_SITL_POST_ARRIVAL_S", "5"))


def _hold_item(vp: VehiclePlan) -> tuple[int, Any]:
    assert vp.mission is not None
    for item in vp.mission.items:
        if item.command == CMD_NAV_LOITER_UNLIM:
            return item.seq, item
    raise AssertionError(f"{vp.id}: the planned mission has no hold")


def _wait_for_holds(
    plan: FleetPlan,
    fleet: list[SitlInstance],
    recorders: list[PositionRecorder],
    frame: EnuFrame,
) -> dict[str, float]:
    """Until every aircraft circles its hold at its altitude; returns wall seconds per vehicle."""
    start = time.monotonic()
    settled: dict[str, float] = {}
    current: dict[str, int | None] = {}
    while len(settled) < len(fleet):
        if time.monotonic() - start > BOOT_AND_HOLD_WALL_S * _wall_scale():
            raise SitlError(
                f"not every aircraft reached its hold in {BOOT_AND_HOLD_WALL_S * _wall_scale()} s "
                "wall: "
                f"settled {sorted(settled)}, mission current {current}"
            )
        for vp, instance, recorder in zip(plan.vehicles, fleet, recorders, strict=True):
            if vp.id in settled:
                continue
            assert instance.control is not None
            seq = mission_current(instance.control, instance.sysid, 0.05)
            if seq is not None:
                current[vp.id] = seq
            hold_seq, hold = _hold_item(vp)
            latest = recorder.latest()
            if current.get(vp.id) != hold_seq or latest is None:
                continue
            _, lat, lon, alt = latest
            e, n, _ = frame.to_enu(lat, lon)
            he, hn, _ = frame.to_enu(hold.lat_deg, hold.lon_deg)
            radius = abs(hold.param3)
            off_circle = abs(math.hypot(float(e - he), float(n - hn)) - radius)
            if off_circle < max(HOLD_TOLERANCE_M, 0.25 * radius) and abs(alt - hold.z) < 10.0:
                settled[vp.id] = time.monotonic() - start
        time.sleep(0.1)  # polling real processes; the sim runs on its own clock
    return settled


def _wait_for_ends(plan: FleetPlan, fleet: list[SitlInstance]) -> dict[str, float]:
    """Until every aircraft has made its final item (the loiter at B) current."""
    start = time.monotonic()
    done: dict[str, float] = {}
    while len(done) < len(fleet):
        if time.monotonic() - start > ROUTE_WALL_S * _wall_scale():
            raise SitlError(
                f"not every aircraft finished its route in {ROUTE_WALL_S * _wall_scale()} s "
                f"wall: {done}"
            )
        for vp, instance in zip(plan.vehicles, fleet, strict=True):
            assert vp.mission is not None and instance.control is not None
            seq = mission_current(instance.control, instance.sysid, 0.05)
            if vp.id not in done and seq is not None and seq >= len(vp.mission.items) - 1:
                done[vp.id] = time.monotonic() - start
        time.sleep(0.1)
    return done


def _record_on(recorders: list[PositionRecorder], sim_s: float, timeout_s: float = 30.0) -> None:
    """Keep recording until every vehicle's sim clock has advanced ``sim_s`` more seconds
    (the closest approach to B can come just after the final item became current)."""
    targets = [(r, (r.latest() or (0.0,))[0] + sim_s) for r in recorders]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all((r.latest() or (0.0,))[0] >= target for r, target in targets):
            return
        time.sleep(0.1)
    raise SitlError(f"the simulators stopped advancing ({sim_s} s of sim time in {timeout_s} s)")


def _measure(
    plan: FleetPlan,
    recorders: list[PositionRecorder],
    released_at: dict[str, float],
    frame: EnuFrame,
    common_wall_s: float,
) -> dict[str, Any]:
    """Cross-track, arrival-time and pairwise figures of the flown tracks against the plan.

    ``common_wall_s`` is the wall instant that is t = 0 of the common clock (the predicted T0 of
    a timed release, the release moment of a simultaneous one)."""
    per_vehicle: dict[str, Any] = {}
    timelines = []  # time since the common instant
    aligned = []  # time since each vehicle's own passage of A (the plan's t = 0)
    for vp, recorder in zip(plan.vehicles, recorders, strict=True):
        track = recorder.snapshot()
        a = track.arrays()
        own = track.sim_at_wall(released_at[vp.id])
        t_rel = a["sim_s"] - own
        common_shift = own - track.sim_at_wall(common_wall_s)  # common clock = t_rel + shift
        e, n, _ = frame.to_enu(a["lat_deg"], a["lon_deg"])
        xy = np.column_stack([e, n])
        after = t_rel >= 0.0
        t_a, d_a = closest_approach(t_rel[after], xy[after], (vp.start.east_m, vp.start.north_m))
        assert vp.trajectory is not None
        # B's passage: the closest approach of the first visit, not a later pass of the end
        # loiter's circle, which is tangent at B, when the recording goes on after the arrival
        # (ARDUPILOT_SITL_POST_ARRIVAL_S)
        later = t_rel >= t_a
        t_b, d_b = first_passage(
            t_rel[later], xy[later], (vp.goal.east_m, vp.goal.north_m), B_CAPTURE_M
        )
        samples = vp.path.sample_spacing(2.0)
        polyline = np.column_stack([samples.east_m, samples.north_m])
        on_route = (t_rel >= t_a) & (t_rel <= t_b)
        xte = polyline_distance(xy[on_route], polyline)
        assert vp.trajectory is not None
        planned_s = float(vp.trajectory.t_s[-1])
        per_vehicle[vp.id] = {
            "samples": int(len(t_rel)),
            "pass_A_m": d_a,
            "pass_B_m": d_b,
            "release_to_A_s": t_a,
            "A_passage_common_s": t_a + common_shift,
            # sim seconds per wall second from the release to A: the release schedule assumes
            # the nominal speed-up, and a loaded host runs slower (it shifts the passage)
            "sim_rate_release_to_A": _sim_rate(track, released_at[vp.id], own + t_a),
            # and over the whole recording (hold, route, end loiter)
            "sim_rate_recording": float(
                (track.sim_s[-1] - track.sim_s[0]) / max(track.wall_s[-1] - track.wall_s[0], 1e-9)
            ),
            "A_to_B_flown_s": t_b - t_a,
            "A_to_B_planned_s": planned_s,
            "arrival_error_s": (t_b - t_a) - planned_s,
            "cross_track_m": summary(xte),
            "altitude_error_m": summary(np.abs(a["alt_rel_m"][on_route] - vp.altitude_m)),
            # the flown track from the release on, about 1 Hz of sim time: [t, east, north, alt]
            "track": [
                [round(float(v), 2) for v in row]
                for row in np.column_stack([t_rel, e, n, a["alt_rel_m"]])[after][::10]
            ],
            # and before it (the takeoff, the climb and the hold; t < 0): how the autopilot
            # flies a hold circle (its radius, its period in the wind) against the models
            "track_before_release": [
                [round(float(v), 2) for v in row]
                for row in np.column_stack([t_rel, e, n, a["alt_rel_m"]])[~after][::10]
            ],
        }
        xyz = np.column_stack([e, n, a["alt_rel_m"]])
        window = (t_rel >= t_a - 5.0) & (t_rel <= t_b + 5.0)
        timelines.append((t_rel[window] + common_shift, xyz[window]))
        aligned.append((t_rel[window] - t_a, xyz[window]))
    d_min, t_min, (i, j) = min_pairwise_distance(timelines)
    d_aligned, t_aligned, (ia, ja) = min_pairwise_distance(aligned)
    ids = [v.id for v in plan.vehicles]
    arrivals = [
        per_vehicle[v]["A_passage_common_s"] + per_vehicle[v]["A_to_B_flown_s"] for v in ids
    ]
    passages = [per_vehicle[v]["A_passage_common_s"] for v in ids]
    return {
        "speedup": speedup(),
        "vehicles": per_vehicle,
        "min_pairwise_m": d_min,
        "min_pairwise_pair": [ids[i], ids[j]],
        "min_pairwise_t_common_s": t_min,
        "min_pairwise_aligned_at_A_m": d_aligned,
        "min_pairwise_aligned_pair": [ids[ia], ids[ja]],
        "min_pairwise_aligned_t_s": t_aligned,
        "planned_min_separation_m": plan.separation.min_m if plan.separation else None,
        "safety_distance_m": plan.deconfliction.safety_distance_m,
        "arrival_spread_s": max(arrivals) - min(arrivals),
        "A_passage_spread_s": max(passages) - min(passages),
        "A_passage_max_error_s": max(abs(p) for p in passages),
    }


def _phases(
    plan: FleetPlan,
    recorders: list[PositionRecorder],
    released_at: dict[str, float],
    settled_at: dict[str, float],
    frame: EnuFrame,
    common_wall_s: float,
    report: dict[str, Any],
) -> dict[str, Any]:
    """Closest approach per pair of phases on the common clock, over the whole recording."""
    tracks, phases = [], []
    for vp, recorder in zip(plan.vehicles, recorders, strict=True):
        track = recorder.snapshot()
        a = track.arrays()
        zero = track.sim_at_wall(common_wall_s)
        e, n, _ = frame.to_enu(a["lat_deg"], a["lon_deg"])
        tracks.append((a["sim_s"] - zero, np.column_stack([e, n, a["alt_rel_m"]])))
        m = report["vehicles"][vp.id]
        release = track.sim_at_wall(released_at[vp.id]) - zero
        at_a = m["A_passage_common_s"]
        at_b = at_a + m["A_to_B_flown_s"]
        phases.append(
            {
                "hold": (track.sim_at_wall(settled_at[vp.id]) - zero, release),
                "run-in": (release, at_a),
                "route": (at_a, at_b),
                "end loiter": (at_b, float(a["sim_s"][-1] - zero)),
            }
        )
    last_arrival = max(p["route"][1] for p in phases)
    return {
        "post_arrival_recorded_s": min(float(t[-1]) for t, _ in tracks) - last_arrival,
        "by_phase": phase_minima([v.id for v in plan.vehicles], tracks, phases),
    }


def _sim_rate(track: Any, wall_from: float, sim_to: float) -> float:
    """Mean sim seconds per wall second from a wall instant to a sim instant."""
    wall_to = float(np.interp(sim_to, track.sim_s, track.wall_s))
    return (sim_to - track.sim_at_wall(wall_from)) / max(wall_to - wall_from, 1e-9)


def _print_report(report: dict[str, Any]) -> None:
    print("\nSITL fleet flight, {case} (speedup x{speedup}):".format(**report))
    for vid, m in report["vehicles"].items():
        print(
            f"  {vid}: A {m['pass_A_m']:.1f} m, B {m['pass_B_m']:.1f} m, "
            f"A->B {m['A_to_B_flown_s']:.1f} s flown vs {m['A_to_B_planned_s']:.1f} s planned "
            f"(error {m['arrival_error_s']:+.1f} s), cross-track max {m['cross_track_m']['max']:.1f} "
            f"/ p95 {m['cross_track_m']['p95']:.1f} / mean {m['cross_track_m']['mean']:.1f} m, "
            f"release->A {m['release_to_A_s']:.1f} s, over A at {m['A_passage_common_s']:+.2f} s "
            f"(sim rate x{m['sim_rate_release_to_A']:.2f}, x{m['sim_rate_recording']:.2f} over "
            "the recording)"
        )
    print(
        "  min pairwise distance {min_pairwise_m:.1f} m ({min_pairwise_pair}, "
        "t = {min_pairwise_t_common_s:.1f} s on the common clock); planned min "
        "{planned_min_separation_m:.1f} m, R_safe {safety_distance_m:.0f} m; arrival spread "
        "{arrival_spread_s:.1f} s, A-passage spread {A_passage_spread_s:.2f} s (max "
        "{A_passage_max_error_s:.2f} s from the common instant), release "
        "{release}".format(**report)
    )
    print(
        "  min pairwise distance with each track timed from its own passage of A: "
        "{min_pairwise_aligned_at_A_m:.1f} m ({min_pairwise_aligned_pair}, "
        "t = {min_pairwise_aligned_t_s:.1f} s)".format(**report)
    )
    phases = report["phases"]
    print(
        f"  closest approach by phases (recorded {phases['post_arrival_recorded_s']:.0f} s "
        "after the last arrival): "
        + ", ".join(
            f"{label} {m['min_m']:.1f} m {m['pair']} t = {m['t_s']:.1f} s"
            for label, m in phases["by_phase"].items()
        )
    )
    target = os.environ.get("ARDUPILOT_SITL_REPORT")
    if target:
        folder = Path(target)
        folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps(report, indent=2) + "\n"
        label = "".join(c if c.isalnum() or c in "-_." else "_" for c in report["release"])
        name = f"flight_{report['case']}_{label}.json"  # "m/s" in a label is no folder
        (folder / name).write_text(text, encoding="utf-8")


def _scenario_file(case: str, tmp_path: Path) -> Path:
    """The bundled crossing scenario, or a bundled case (the paper's case 3: 2.3-2.6 km per
    aircraft, two zones; the 10-aircraft corridor) with a takeoff added."""
    if case == "crossing":
        return SCENARIO
    source = PAPER_CASES[case]
    raw = yaml.safe_load(source.read_text(encoding="utf-8"))
    raw.setdefault("mission", {})["takeoff"] = TAKEOFF
    if case == "paper_case4_10uav":
        # the file allows 5 m/s and its plan commands uav6 down to 8.87 m/s: below the SITL
        # plane's AIRSPEED_MIN (10, plane.parm), so `upload` refuses it (measured): fly what
        # a user of these airframes would plan, the vehicle's range
        raw["aircraft"]["speed"]["min"] = max(raw["aircraft"]["speed"]["min"], SITL_AIRSPEED_MIN)
    path = tmp_path / source.name
    path.write_text(yaml.safe_dump(raw, sort_keys=False), encoding="utf-8")
    return path


#: the release of a flown fleet: (config, missions, fleet file) -> (wall instant of each
#: vehicle's release, the common clock's t = 0 (wall), more report fields)
Release = Callable[[Any, Any, Path], tuple[dict[str, float], float, dict[str, Any]]]


def fly_fleet(
    arduplane: Path,
    tmp_path: Path,
    scenario_file: Path,
    release: Release,
    prepare: Callable[[list[SitlInstance]], None] | None = None,
) -> tuple[FleetPlan, dict[str, Any]]:
    """Plan ``scenario_file``, start one SITL instance per aircraft at its home, upload and
    verify, ``prepare`` the instances (e.g. set SIM_WIND), arm in AUTO, wait until every one
    circles its hold, ``release`` them, record until every one is in its end loiter and
    ARDUPILOT_SITL_POST_ARRIVAL_S more; the plan and the report (:func:`_measure`, phases)."""
    scenario = load_scenario(scenario_file)
    plan = plan_scenario(scenario)
    assert plan.verification == (), plan.verification
    frame = EnuFrame(scenario.origin)
    origin = scenario.origin
    homes = [HomeLocation(origin.lat_deg, origin.lon_deg, origin.alt_m, 90.0)] * len(plan.vehicles)

    with sitl_fleet(arduplane, homes, tmp_path) as fleet:
        ids = [v.id for v in plan.vehicles]
        fleet_file = write_fleet_file(tmp_path / "fleet.yaml", ids, fleet, scenario_file)
        config = load_fleet(fleet_file)
        missions = resolve_missions(config, plan)
        t0 = time.monotonic()
        uploads = upload_fleet(config, missions)
        upload_s = time.monotonic() - t0
        assert all(r.verified for r in uploads), [
            (r.id, r.error) for r in uploads if not r.verified
        ]
        print(
            f"\nSITL fleet upload+verify: {upload_s:.2f} s for {[r.items for r in uploads]} items"
        )
        if prepare is not None:
            prepare(fleet)

        recorders = []
        try:
            for instance in fleet:
                link = instance.open_extra(2)
                instance.set_message_interval(MSG_GLOBAL_POSITION_INT, 10.0, link=link)
                instance.set_message_interval(MSG_MISSION_CURRENT, 2.0)
                recorders.append(PositionRecorder(link, instance.sysid).start())
            for instance in fleet:
                instance.set_mode(PLANE_MODE_AUTO)
                instance.arm()
            waiting_since = time.time()
            holds = _wait_for_holds(plan, fleet, recorders, frame)
            settled_at = {vid: waiting_since + s for vid, s in holds.items()}
            print(f"SITL holds reached after {holds} s wall")
            released_at, common, extra = release(config, missions, fleet_file)
            ends = _wait_for_ends(plan, fleet)
            post_s = post_arrival_s()
            _record_on(recorders, post_s, timeout_s=30.0 + 3.0 * post_s / speedup())
            print(f"SITL routes finished after {ends} s wall")
        finally:
            for recorder in recorders:
                recorder.stop()

        report = _measure(plan, recorders, released_at, frame, common)
        report["phases"] = _phases(plan, recorders, released_at, settled_at, frame, common, report)
    report["upload_verify_s"] = upload_s
    report.update(extra)
    return plan, report


#: ten instances load a host far more than three: flown only when asked for
TEN_AIRCRAFT = pytest.mark.skipif(
    os.environ.get("ARDUPILOT_SITL_TEN", "") != "1",
    reason="10 SITL instances: set ARDUPILOT_SITL_TEN=1 (and ARDUPILOT_SITL_SPEEDUP 3-5)",
)


@pytest.mark.parametrize(
    "case",
    [
        "crossing",
        "paper_case3",
        pytest.param(
            "paper_case4_10uav",
            marks=[
                TEN_AIRCRAFT,
                pytest.mark.xfail(
                    strict=True,
                    reason="issue 8: the timed release of 10 SITL aircraft (speedup 3) misses "
                    "T0 by up to 1.8-3.7 s (A spread 3.1-6.0 s in 2 flights, beyond the plan's "
                    "2 s start-time tolerance); two came 13.0 m apart on their routes (R_safe "
                    "20 m); 2 of 4 releases found no common passage time",
                ),
            ],
        ),
    ],
)
def test_planned_fleet_flies_its_paths_on_time(arduplane: Path, tmp_path: Path, case: str) -> None:
    simultaneous = os.environ.get("ARDUPILOT_SITL_RELEASE", "timed") == "simultaneous"

    def release(config: Any, missions: Any, _fleet_file: Path) -> Any:
        released = release_fleet(
            config, missions, simultaneous=simultaneous, time_scale=float(speedup())
        )
        assert all(r.acknowledged for r in released), [
            (r.id, r.error) for r in released if not r.acknowledged
        ]
        released_at = {r.id: float(r.sent_at_utc_s or 0.0) for r in released}
        if simultaneous:
            common = min(released_at.values())
        else:
            predicted = {float(r.predicted_a_utc_s or 0.0) for r in released}
            assert len(predicted) == 1, released  # one T0 for the fleet
            common = predicted.pop()
        return released_at, common, {"released": [r.to_dict() for r in released]}

    plan, report = fly_fleet(arduplane, tmp_path, _scenario_file(case, tmp_path), release)
    report["case"] = case
    report["release"] = "simultaneous" if simultaneous else "timed"
    _print_report(report)

    safety = plan.deconfliction.safety_distance_m
    for vid, m in report["vehicles"].items():
        assert m["pass_A_m"] < 40.0 and m["pass_B_m"] < 40.0, (vid, m)
        assert m["cross_track_m"]["p95"] < 30.0, (vid, m["cross_track_m"])
        assert m["cross_track_m"]["max"] < 80.0, (vid, m["cross_track_m"])
        if case in PAPER_CASES:
            # issue 8's goal: no aircraft more than 10 m from its planned path between A and B
            assert m["cross_track_m"]["max"] <= PATH_GOAL_M, (vid, m["cross_track_m"])
        # ArduPlane holds airspeed (no wind), so A->B takes about the planned time
        assert abs(m["arrival_error_s"]) < 0.15 * m["A_to_B_planned_s"] + 5.0, (vid, m)
        assert m["altitude_error_m"]["p95"] < 15.0, (vid, m["altitude_error_m"])
    radius = max(abs(_hold_item(vp)[1].param3) for vp in plan.vehicles)
    slowest = min(float(np.min(vp.trajectory.v_ms)) for vp in plan.vehicles if vp.trajectory)
    if simultaneous:
        # Released together, the fleet passes A up to where on its hold circle each aircraft
        # is: paths from a circle of radius R to A differ by at most 2R plus a half turn.
        assert report["A_passage_spread_s"] < (2.0 + math.pi) * radius / slowest, report
    else:
        # Timed: every aircraft over A at the predicted T0 (bound measured in SITL, with margin)
        assert report["A_passage_max_error_s"] < TIMED_A_ERROR_S[case], report
        assert report["A_passage_spread_s"] < TIMED_A_SPREAD_S[case], report
        if case == "crossing":
            # as flown on the common clock the crossing kept its separation in every timed
            # flight (101-118 m over 8 flights, planned 92.5 m; released together: 5.5-26 m)
            assert report["min_pairwise_m"] > 0.5 * safety, report
    # Flown as planned (paths, speeds) the fleet keeps its separation once each track is timed
    # from its own passage of A. The as-flown distance on the common release clock is reported,
    # not asserted: where on its hold circle the release finds an aircraft shifts its passage of
    # A by seconds (A_passage_spread_s), more than the plan's deconfliction margins.
    assert report["min_pairwise_aligned_at_A_m"] > 0.5 * safety, report
    if case in PAPER_CASES and not simultaneous:
        # issue 8's goal: released on time, every pair keeps R_safe in every pair of phases as
        # flown on the common clock, the end loiters included (ARDUPILOT_SITL_POST_ARRIVAL_S=600)
        closest = report["phases"]["by_phase"]
        assert all(m["min_m"] >= safety for m in closest.values()), closest
