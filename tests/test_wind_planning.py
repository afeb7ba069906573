"""Planning in a known wind (issue 9, item 1), checked against peers that share none of its code:

* still air reproduces the wind-blind plans of commit 4f73f80 (tests/data: recorded by that commit's own code, before
  planning in wind was merged), byte for byte;
* the planned missions, flown open-loop in the simulated vehicle (its own L1 guidance, airspeed
  response and wind, :mod:`clotho_mission.sim`) in the planned wind, pass B when the ground-time
  schedule says and keep R_safe; the as-commanded model's arrival agrees with the sim's;
* turns flown at the top airspeed on every heading stay within the bank limit, the bank computed
  from the ground curvature, the ground speed and the crab angle by complex arithmetic;
* the commanded airspeed of a stretch is the wind triangle's (hand-computed);
* a wind that leaves no ground speed for a path is a clear scenario error (exit 2);
* the simulated L1 loiter's excursion in wind stays inside the widened ring.
"""

from __future__ import annotations

import cmath
import functools
import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.geometry.limits import G0
from clotho_mission.geometry.wind import ground_turn_limits
from clotho_mission.mission.as_flown import as_commanded_trajectory
from clotho_mission.pipeline import run_pipeline
from clotho_mission.safety.occupancy import loiter_band_m
from clotho_mission.scenario.loader import load_scenario
from wind_table import fly_plan, with_wind

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
GOLDEN = Path(__file__).parent / "data" / "still_air_plans_4f73f80.json"


def _items(plan_vehicle) -> list[list[float]]:
    return [
        [i.seq, i.frame, i.command, i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z]
        for i in plan_vehicle.mission.items
    ]


#: items changed on purpose since the golden plans were recorded, each (case, vehicle, index of
#: the item, index of the field) -> (recorded value, value now, why); everything else must match
#: (paper case 3's uav2 hold went from the recorded 160 m to 130 m when the run-in model's L1 was
#: corrected, issue 9, and back to 160 m when placement began to keep R_safe + both missions'
#: deviation tolerances where it can, issue 12: at 130 m it clears uav1's run-in by less)
_RING = (
    "placement keeps the loiters' rings out to ArduPlane's circled radius (x EAS2TAS^2: 324.6 m "
    "for 320 at 150 m AMSL), issue 9: uav3's hold steps back, its run-out and end loiter move on"
)
CHANGED_SINCE_RECORDING: dict[tuple[str, str, int, int], tuple[float, float, str]] = {
    ("paper_case3", "uav3", 2, 7): (411047539, 411046355, _RING),
    ("paper_case3", "uav3", 2, 8): (141567531, 141565966, _RING),
    ("paper_case3", "uav3", 38, 7): (411344183, 411344503, _RING),
    ("paper_case3", "uav3", 38, 8): (142105895, 142106919, _RING),
    ("paper_case3", "uav3", 39, 7): (411317559, 411317879, _RING),
    ("paper_case3", "uav3", 39, 8): (142120466, 142121489, _RING),
}

#: vehicles whose DO_CHANGE_SPEED items moved on purpose since the recording: issue 9, each
#: change is issued its ArduPlane response's lead (delay + ramp centroid, mission.speed_lead)
#: before its stretch, so the waypoint each one follows (position and acceptance radius) moved
#: back along the path; the speeds, the item count and order and everything else must match
SPEED_CHANGES_LEAD = {("paper_case3", "uav3")}


def _moved_back(plan, v, new: list[float], old: list[float]) -> bool:
    """Whether waypoint item ``new`` lies on the path no later than ``old`` (both E7 lat/lon)."""
    samples = v.path.sample_spacing(2.0)

    def station(item: list[float]) -> float:
        e, n, _ = plan.frame.to_enu(item[7] * 1e-7, item[8] * 1e-7, plan.origin.alt_m + item[9])
        d = np.hypot(samples.east_m - float(e), samples.north_m - float(n))
        return float(samples.s_m[int(np.argmin(d))])

    return station(new) <= station(old) + 2.0


@pytest.mark.parametrize("case", ["paper_case1", "paper_case2", "paper_case3"])
def test_still_air_reproduces_the_wind_blind_plans(case):
    golden = json.loads(GOLDEN.read_text())[case]
    for (c, vid, item, field), (was, now, _why) in CHANGED_SINCE_RECORDING.items():
        if c == case:
            assert golden[vid]["items"][item][field] == was
            golden[vid]["items"][item][field] = now
    plan = run_pipeline(load_scenario(MISSIONS / f"{case}.yaml")).plan
    assert [v.id for v in plan.vehicles] == list(golden)
    for v in plan.vehicles:
        assert v.path.length_m == golden[v.id]["length_m"]
        assert v.trajectory.arrival_s == golden[v.id]["arrival_s"]
        items, recorded = _items(v), golden[v.id]["items"]
        if (case, v.id) in SPEED_CHANGES_LEAD:
            assert len(items) == len(recorded)
            moved = 0
            for k, (new, old) in enumerate(zip(items, recorded)):
                if k + 1 < len(items) and items[k + 1][2] == 178 and new[2] == 16 and new != old:
                    assert new[:4] + new[5:7] + new[9:] == old[:4] + old[5:7] + old[9:]
                    assert _moved_back(plan, v, new, old)
                    moved += 1
                else:
                    assert new == old
            assert moved > 0
        else:
            assert items == recorded


def test_a_zero_wind_is_still_air():
    base = load_scenario(MISSIONS / "paper_case1.yaml")
    golden = json.loads(GOLDEN.read_text())["paper_case1"]
    from clotho_mission.scenario.model import Wind, WindBand

    plan = run_pipeline(replace(base, wind=Wind((WindBand(0.0, 90.0),)))).plan
    assert _items(plan.vehicles[0]) == golden["uav1"]["items"]


#: winds of the case-3 measurement (tests/wind_table.py has all eight) flown here: 6 m/s head-
#: and tailwind, 10 m/s head-, cross- and tailwind (the case's tracks run north-east)
WINDS = [(6.0, 0.0), (6.0, 180.0), (10.0, 0.0), (10.0, 90.0), (10.0, 270.0)]


@pytest.fixture(scope="module")
def case3():
    return load_scenario(MISSIONS / "paper_case3.yaml")


@functools.cache
def planned(speed_ms: float, from_deg: float):
    """Paper case 3 planned in one wind (shared by the tests of this module)."""
    return run_pipeline(with_wind(load_scenario(MISSIONS / "paper_case3.yaml"), speed_ms, from_deg))


@functools.cache
def flown_open_loop(speed_ms: float, from_deg: float):
    """That plan flown in the simulated vehicle in the same wind, no time-keeping."""
    return fly_plan(planned(speed_ms, from_deg).plan, speed_ms, from_deg)


def _wind_id(w) -> str:
    return f"{w[0]:g}ms_from{w[1]:g}"


#: still air too: uav3's 16 speed steps passed B 0.95 s early in the sim before each change was
#: issued its response's lead (mission.speed_lead); in 6 and 10 m/s from 0, 1.20 / 1.09 s early
OPEN_LOOP_WINDS = [(0.0, 0.0), *WINDS]


@pytest.mark.parametrize("wind", OPEN_LOOP_WINDS, ids=_wind_id)
def test_missions_planned_in_the_wind_keep_the_ground_schedule_in_the_sim(wind):
    run = planned(*wind)
    assert run.ok, run.plan.verification
    flown = flown_open_loop(*wind)
    # goal (issue 9): A->B within 1 s of the plan, open-loop, every pair >= R_safe
    assert np.all(np.isfinite(flown.arrival_s))
    assert np.max(np.abs(flown.arrival_error_s)) <= 1.0
    assert flown.closest_pair[2] >= run.plan.deconfliction.safety_distance_m


@pytest.mark.parametrize("wind", WINDS, ids=_wind_id)
def test_the_as_commanded_flight_in_wind_passes_b_when_the_sim_does(case3, wind):
    """The whole-flight check's as-commanded model flies the same wind: within 1 s of the sim.

    Both fly one airspeed response (mission.autopilot_speed.ARDUPLANE, checked against the
    closed TECS loop in tests/test_tecs_loop.py and tests/test_sim_vehicle.py); what is compared
    is the rest: the as-commanded model's legs at the wind triangle's ground speed against the
    sim's L1 guidance, turns, waypoint sequencing and wind. With two response models (the sim's
    constant rates) they were 1.07-1.50 s apart in 6 m/s from 0 and 10 m/s from 0 and 90."""
    plan = planned(*wind).plan
    flown = flown_open_loop(*wind)
    planned_wind = with_wind(case3, *wind).wind
    for k, v in enumerate(plan.vehicles):
        c = as_commanded_trajectory(
            v.mission.items, plan.frame, wind_en_ms=planned_wind.vector_at(v.altitude_m)
        )
        goal = np.hypot(c.east_m - v.path.end_pose[0], c.north_m - v.path.end_pose[1])
        t_goal = float(c.t_s[int(np.argmin(goal))])
        assert abs(t_goal - flown.arrival_s[k]) <= 1.0


def test_the_wind_blind_plan_misses_its_schedule_in_the_same_wind(case3):
    """The peer can fail: the still-air plan flown in 6 m/s from 0 deg is tens of seconds late."""
    plan = planned(0.0, 0.0).plan
    flown = fly_plan(plan, 6.0, 0.0)
    assert np.max(np.abs(flown.arrival_error_s)) > 10.0


def _bank_deg(kappa: np.ndarray, heading: np.ndarray, airspeed: float, wind: complex) -> np.ndarray:
    """Bank of a coordinated turn holding ground curvature ``kappa`` on track ``heading`` at
    ``airspeed`` in ``wind`` (east + i north): the ground velocity g t solves |g t - w| = V_a,
    the air velocity is g t - w, and the normal acceleration kappa g^2 is g tan(phi) cos(crab)."""
    out = []
    for k, chi in zip(kappa, heading):
        t = cmath.exp(1j * chi)
        # |g t - w|^2 = V^2  ->  g^2 - 2 g Re(w conj t) + |w|^2 - V^2 = 0, the positive root
        b = (wind * t.conjugate()).real
        g = b + math.sqrt(b * b - abs(wind) ** 2 + airspeed**2)
        air = g * t - wind
        crab = cmath.phase(air / t)
        out.append(math.degrees(math.atan(abs(k) * g * g / (G0 * math.cos(crab)))))
    return np.array(out)


@pytest.mark.parametrize(("speed", "from_deg"), [(10.0, 270.0), (6.0, 180.0)])
def test_planned_turns_stay_within_the_bank_limit_on_every_heading(case3, speed, from_deg):
    scenario = with_wind(case3, speed, from_deg)
    plan = planned(speed, from_deg).plan
    for v in plan.vehicles:
        samples = v.path.sample_spacing(2.0)
        w = complex(*scenario.wind.vector_at(v.altitude_m))
        vmax = v.aircraft.speed.max_ms
        bank = _bank_deg(samples.curvature_per_m, samples.heading_rad, vmax, w)
        assert np.max(bank) <= v.aircraft.bank_max_deg + 1e-6
        # and the limit itself: the tightest allowed curvature, flown downwind, is the bank limit
        limits = ground_turn_limits(
            v.aircraft.kappa_max_per_m, v.aircraft.sigma_max_per_m2, vmax, speed
        )
        headings = np.linspace(-math.pi, math.pi, 721)
        worst = _bank_deg(np.full(721, limits.kappa_max), headings, vmax, w)
        assert np.max(worst) == pytest.approx(v.aircraft.bank_max_deg, abs=0.01)
        slower = _bank_deg(np.full(721, limits.kappa_max), headings, 0.5 * vmax, w)
        assert np.max(slower) < v.aircraft.bank_max_deg


def test_the_still_air_turn_limit_would_bank_too_far_downwind(case3):
    """The independent bank computation can fail: a still-air minimum-radius turn at V_max,
    downwind in 10 m/s (track east, air moving east), needs more bank than the limit."""
    a = case3.vehicles[0].aircraft
    bank = _bank_deg(np.array([a.kappa_max_per_m]), np.array([0.0]), a.speed.max_ms, 10 + 0j)
    assert bank[0] > a.bank_max_deg + 1.0


def test_a_stretch_commands_the_airspeed_of_the_wind_triangle():
    from clotho_mission.geometry.path import Path as GPath
    from clotho_mission.geometry.segments import Segment
    from clotho_mission.mission.wind_speeds import WindTrack

    path = GPath((Segment.line(0.0, 0.0, 0.0, 1000.0),))  # east
    track = WindTrack(path, (3.0, -6.0))  # air moving east-south-east
    # 1000 m in 50 s: 20 m/s over the ground, needs |20 - (3 - 6i)| = |17 + 6i|
    va = track.stretch_airspeeds(np.array([0.0, 1000.0]), np.array([50.0]), 5.0, 25.0, "uav1")
    assert va[0] == pytest.approx(abs(17 + 6j), abs=1e-6)


def test_a_stretch_no_airspeed_can_fly_is_refused_naming_vehicle_wind_and_airspeed():
    from clotho_mission.errors import WindError
    from clotho_mission.geometry.path import Path as GPath
    from clotho_mission.geometry.segments import Segment
    from clotho_mission.mission.wind_speeds import WindTrack

    path = GPath((Segment.line(0.0, 0.0, 0.0, 1000.0),))
    track = WindTrack(path, (-10.0, 0.0))  # 10 m/s headwind
    with pytest.raises(WindError) as caught:  # 20 m/s over the ground needs 30 m/s airspeed
        track.stretch_airspeeds(np.array([0.0, 1000.0]), np.array([50.0]), 5.0, 25.0, "uav7")
    text = str(caught.value)
    assert "uav7" in text and "10 m/s from 90 deg" in text and "30.00 m/s airspeed" in text


U_TURN = """\
version: 1
name: out and back
origin: {lat: 41.1155, lon: 14.1781, alt: 50}
aircraft:
  min_turn_radius: 260
  bank_rate_max_deg_s: 10
  speed: {min: 5, max: 25, cruise: 18}
  accel: {min: -0.35, max: 0.9}
wind: {speed: 12, from_deg: 90}
vehicles:
  - id: shuttle
    start: {east: 0, north: 0}
    start_heading: 90
    goal: {east: 0, north: 1500}
    goal_heading: 270
    altitude: 100
"""


def test_a_wind_that_leaves_no_ground_speed_for_the_path_is_a_scenario_error(tmp_path):
    """Out east into 12 m/s and back west with it: 5..25 m/s airspeed gives at most 13 m/s over
    the ground on the way out and at least 17 on the way back."""
    scenario = tmp_path / "u.yaml"
    scenario.write_text(U_TURN)
    done = subprocess.run(
        [sys.executable, "-m", "clotho_mission", "plan", str(scenario), "-o", str(tmp_path / "o")],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
        env={**os.environ, "COLUMNS": "200"},
    )  # fmt: skip
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    text = " ".join((done.stderr + done.stdout).split())
    assert "u.yaml: wind: shuttle" in text
    assert "12 m/s from 90 deg" in text and "5..25 m/s" in text
    assert not (tmp_path / "o" / "fleet_plan.json").exists()


@pytest.mark.parametrize(
    ("radius", "tas", "wind"), [(120.0, 20.0, 8.0), (200.0, 25.0, 10.0), (80.0, 22.0, 4.0)]
)
def test_the_simulated_l1_loiter_in_wind_stays_inside_the_widened_ring(radius, tas, wind):
    from clotho_mission.sim import vehicle as V
    from clotho_mission.sim.airframe import Airframe
    from clotho_mission.sim.wind import Wind as SimWind
    from test_sim_vehicle import Mission, fly

    airframe = Airframe(airspeed_min_ms=5.0, airspeed_max_ms=25.0, l1_period_s=15.0,
                        roll_limit_deg=65.0, wp_radius_m=50.0, loiter_radius_m=80.0)  # fmt: skip
    m = Mission()
    seq = m.loiter(0.0, 0.0, radius)
    start = V.initial_state(
        1, east_m=radius + 50, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=tas, item=seq
    )
    _, rows = fly(m, start, 500.0, airframe=airframe, wind=SimWind.constant(wind, 200.0))
    steady = rows[rows[:, 0] > 250.0]
    r = np.hypot(steady[:, 1], steady[:, 2])
    widening = loiter_band_m(radius, wind, tas) - loiter_band_m(radius)
    assert np.max(np.abs(r - radius)) <= widening
    assert np.max(np.abs(r - radius)) > 0.5  # the wind does move it: the peer is not trivial


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "clotho_mission", *args],
        capture_output=True, text=True, cwd=ROOT, timeout=600,
        env={**os.environ, "COLUMNS": "200"},
    )  # fmt: skip


def test_verify_checks_a_plan_in_the_wind_it_was_planned_for(tmp_path):
    """A plan made in 6 m/s from 270 verifies; the same plan claimed for 10 m/s from 45 (a
    headwind on its north-east track) needs more airspeed than the range has, and verify says so."""
    scenario = tmp_path / "case3_wind.yaml"
    text = (MISSIONS / "paper_case3.yaml").read_text()
    scenario.write_text(text.replace("\nvehicles:", "\nwind: {speed: 6, from_deg: 270}\nvehicles:", 1))
    out = tmp_path / "out"
    done = _cli("plan", str(scenario), "-o", str(out), "--no-plots")
    assert done.returncode == 0, done.stderr
    plan_file = out / "fleet_plan.json"
    assert _cli("verify", str(plan_file)).returncode == 0
    doc = json.loads(plan_file.read_text())
    assert doc["scenario"]["wind"] == [{"speed": 6.0, "from_deg": 270.0}]
    doc["scenario"]["wind"] = [{"speed": 10.0, "from_deg": 45.0}]
    claimed = tmp_path / "claimed.json"
    claimed.write_text(json.dumps(doc))
    done = _cli("verify", str(claimed))
    assert done.returncode == 1
    assert "airspeed" in done.stdout + done.stderr


def _needed_airspeed(ground_ms: float, heading: np.ndarray, wind: complex) -> np.ndarray:
    """|g t - w| on every heading (complex arithmetic, not the planner's components)."""
    return np.array([abs(ground_ms * cmath.exp(1j * h) - wind) for h in heading])


def test_the_ground_speed_band_is_flyable_on_every_heading_of_the_path_and_no_wider():
    from clotho_mission.geometry.path import Path as GPath
    from clotho_mission.geometry.segments import Segment
    from clotho_mission.scenario.model import SpeedLimits
    from clotho_mission.timing.ground_speed import WIND_FLOOR_MS, ground_speed_limits

    r = 600.0  # east 500 m, a left half-turn, back west 500 m
    path = GPath.from_segments(
        [
            Segment.line(0.0, 0.0, 0.0, 500.0),
            Segment.arc(500.0, 0.0, 0.0, 1.0 / r, math.pi * r),
            Segment.line(500.0, 2 * r, math.pi, 500.0),
        ]
    )
    speed = SpeedLimits(min_ms=5.0, max_ms=25.0, cruise_ms=18.0)
    wind = complex(-3.0, -4.0)  # 5 m/s from 037 deg
    band = ground_speed_limits("uav1", path, speed, [(wind.real, wind.imag)])
    floor = max(speed.min_ms, abs(wind) + WIND_FLOOR_MS)
    heading = path.sample_spacing(1.0).heading_rad
    for g in (band.min_ms, band.cruise_ms, band.max_ms):
        need = _needed_airspeed(g, heading, wind)
        assert np.all(need >= floor - 1e-6) and np.all(need <= speed.max_ms + 1e-6)
    # the band's ends are where some heading needs exactly the floor or the top airspeed
    assert np.max(_needed_airspeed(band.max_ms, heading, wind)) == pytest.approx(25.0, abs=0.05)
    assert np.min(_needed_airspeed(band.min_ms, heading, wind)) == pytest.approx(floor, abs=0.05)
    # still air: the airspeed range itself
    assert ground_speed_limits("uav1", path, speed, [(0.0, 0.0)]) is speed
