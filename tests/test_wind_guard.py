"""The release's wind guard (issue 9): before releasing a fleet to keep time, predict from the wind
the vehicles measure whether the shared clock can still hold the plan's separation, and refuse,
by pair, where it cannot. The prediction (control/wind_check.py, kinematic) is checked against the
plan in still air and against the closed-loop simulated vehicle (sim/fleet_flight.py: guidance,
speed response, keeper and clock) in winds where the plan does and does not survive; the guard
through `simulate`, where the flight it refused is then flown anyway and loses separation."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from clotho_mission.control.wind_check import predict
from clotho_mission.fleet.release_wind import wind_vector
from clotho_mission.fleet.wind_guard import wind_guard
from clotho_mission.formats.fleet_plan import write_fleet_plan
from clotho_mission.mission.airspeed import eas_to_tas
from clotho_mission.pipeline import plan_scenario, run_pipeline
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.fleet_flight import FlightSpec, KeepTime, fly
from clotho_mission.sim.wind import Wind

ROOT = Path(__file__).resolve().parents[1]
R_SAFE_M = 20.0
SITL_LIKE = dict(l1_period_s=15.0, roll_limit_deg=65.0, wp_radius_m=50.0, loiter_radius_m=80.0)
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), PYTHONFAULTHANDLER="1")

#: two aircraft crossing at right angles, deconflicted 45 m apart, in a narrow airspeed range
CROSSING = """version: 1
name: crossing in wind
origin: {lat: 41.1155, lon: 14.1781, alt: 50}
aircraft:
  min_turn_radius: 200
  bank_rate_max_deg_s: 10
  speed: {min: 12, max: 20, cruise: 16}
  accel: {min: -0.35, max: 0.9}
deconfliction: {safety_distance: 20}
vehicles:
  - {id: uav1, start: {east: 0, north: 0}, start_heading: 90, goal: {east: 1600, north: 0},
     goal_heading: 90, altitude: 100}
  - {id: uav2, start: {east: 800, north: -800}, start_heading: 0, goal: {east: 800, north: 800},
     goal_heading: 0, altitude: 100}
mission: {autopilot: ardupilot, end: loiter}
"""


def _predict(plan, speed_ms, from_deg):
    vs = plan.vehicles
    return predict(
        [v.id for v in vs], [v.path for v in vs], [v.trajectory for v in vs],
        [v.altitude_m for v in vs],
        [(v.aircraft.speed.min_ms, v.aircraft.speed.max_ms) for v in vs], wind_vector(speed_ms, from_deg),
    )  # fmt: skip


def _fly(plan, speed_ms, from_deg):
    specs = [FlightSpec.of(v) for v in plan.vehicles]
    lo, hi = specs[0].tas_min_ms, specs[0].tas_max_ms
    frame = Airframe(airspeed_min_ms=lo, airspeed_max_ms=hi, **SITL_LIKE)
    return fly(
        specs, plan.frame, frame, Wind.constant(speed_ms, from_deg), KeepTime(shared_clock=True),
        eas_to_tas=lambda eas, up: eas_to_tas(eas, plan.origin.alt_m + up),
    )  # fmt: skip


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    path = tmp_path_factory.mktemp("crossing") / "crossing.yaml"
    path.write_text(CROSSING, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def ten():
    """The 10-aircraft corridor as the SITL tests fly it (airspeed from 10 m/s, SITL's minimum)."""
    raw = yaml.safe_load((ROOT / "missions" / "paper_case4_10uav.yaml").read_text())
    raw["aircraft"]["speed"]["min"] = max(raw["aircraft"]["speed"]["min"], 10.0)
    raw["no_fly_zones"] = [
        {**z, "geojson": str(ROOT / "missions" / z["geojson"])} if "geojson" in z else z
        for z in raw.get("no_fly_zones", [])
    ]
    return raw


def test_in_still_air_the_prediction_is_the_plan(crossing):
    """No wind, no drift: the predicted closest pair is the deconfliction's within 1 m (the
    prediction's 0.5 s steps, and the clock's few per cent where a vehicle is planned at the
    edge of its range)."""
    for plan in (plan_scenario(load_scenario(crossing)),
                 plan_scenario(load_scenario(ROOT / "missions" / "paper_case3.yaml"))):  # fmt: skip
        p = _predict(plan, 0.0, 0.0)
        assert abs(p.closest_m - plan.separation.min_m) <= 1.0
        assert p.infeasible_s == 0.0 and p.arrival_spread_s < 0.1


@pytest.mark.parametrize(
    ("speed_ms", "from_deg"),
    [(5.0, 180.0), (6.0, 180.0), (7.0, 200.0), (6.0, 200.0), (10.0, 90.0), (0.0, 0.0)],
)
def test_wherever_the_closed_loop_loses_separation_the_guard_refuses(crossing, speed_ms, from_deg):
    """The crossing flown by the closed-loop simulated vehicle on the shared clock: in 5 and 6
    m/s from 180 and 7 m/s from 200 it loses R_safe (13.3, 16.9, 8.5 m), and the prediction,
    swept to twice its drift, is below R_safe there (8.4, 1.1, 10.1 m); the unswept one had 26.2
    and 27.3 m in the first and third, a release that would have gone. Where the closed loop
    keeps it (6 m/s from 200: 22.5 m; 10 m/s from 90: 30.0 m; still air) the guard lets it go
    (23.6, 22.5, 44.7 m). It also refuses some winds the closed loop survives (7 m/s from 180,
    6 m/s from 160): it is conservative, by the sweep."""
    plan = plan_scenario(load_scenario(crossing))
    predicted = _predict(plan, speed_ms, from_deg).closest_m
    flown = _fly(plan, speed_ms, from_deg).closest_pair[2]
    if flown < R_SAFE_M:
        assert predicted < R_SAFE_M, (predicted, flown)
    else:
        assert predicted >= R_SAFE_M, (predicted, flown)


def test_the_prediction_and_the_closed_loop_agree_on_the_10_aircraft_corridor(ten, tmp_path):
    """10 m/s from 0, not in the scenario: the flight that lost separation in SITL (6.9, 4.5 and
    2.1 m); the simulated vehicle flies uav8 and uav10 9.8 m apart; the guard refuses it."""
    path = tmp_path / "ten.yaml"
    path.write_text(yaml.safe_dump(ten), encoding="utf-8")
    plan = plan_scenario(load_scenario(path))
    p = _predict(plan, 10.0, 0.0)
    flown = _fly(plan, 10.0, 0.0).closest_pair
    assert p.closest_m < R_SAFE_M and flown[2] < R_SAFE_M


def test_the_guard_names_the_pair_and_the_way_out(crossing):
    plan = plan_scenario(load_scenario(crossing))
    check = wind_guard(plan)
    assert check({}) is None  # no vehicle reported a wind: nothing to predict
    assert check({"uav1": wind_vector(10.0, 90.0), "uav2": wind_vector(10.0, 90.0)}) is None
    reason = check({"uav1": wind_vector(6.0, 180.0), "uav2": wind_vector(6.0, 180.0)})
    assert reason is not None
    assert "uav1 and uav2" in reason and "6.0 m/s from 180 deg" in reason
    assert "wind: {speed: 6.0, from_deg: 180}" in reason and "--accept-wind" in reason


def test_simulate_refuses_the_release_and_the_forced_flight_loses_separation(crossing, tmp_path):
    """`simulate --keep-time` in 7 m/s from 200 the plan does not know: nothing is released, exit
    1, the refusal by pair. Released anyway (--accept-wind), the flown truth confirms it: the pair
    comes within R_safe (the pure simulated vehicle: 8.5 m)."""
    run = run_pipeline(load_scenario(crossing))
    assert run.ok
    write_fleet_plan(tmp_path / "fleet_plan.json", run.plan)
    base = [sys.executable, "-m", "clotho_mission", "simulate", str(tmp_path), "--keep-time",
            "--wind-speed", "7", "--wind-from", "200", "--speedup", "10"]  # fmt: skip
    refused = subprocess.run(base, capture_output=True, text=True, env=ENV, timeout=600)
    assert refused.returncode == 1, refused.stderr[-2000:]
    text = " ".join(refused.stdout.split())
    assert "breaks the plan's relative timing" in text and "uav1 and uav2" in text, text[-3000:]
    forced = subprocess.run(
        [*base, "--accept-wind", "--json"], capture_output=True, text=True, env=ENV, timeout=900
    )
    assert forced.stdout.strip(), forced.stderr[-3000:]
    flown = json.loads(forced.stdout)["flown"]
    assert flown["closest"]["m"] < R_SAFE_M, flown["closest"]
