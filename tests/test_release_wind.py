"""The timed release in wind (issue 9 item 2): the release model's passage of A against an
independent simulation of the hold and the run-in.

Peer: the simulated vehicle (src/clotho_mission/sim, written after AP_L1_Control: its loiter is a
PD law on the radial error, its legs L1 with the roll lag, the wind added to the air velocity),
flying paper case 3's uav1 mission: settled on its hold in a steady wind, released
(DO_SET_MISSION_CURRENT to A) at instants spread over one turn, each run timed to its closest
approach to A. The model predicts the same passages from one observation of the simulated
aircraft on its hold (position, ground velocity) and the wind.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.flight.release_model import FlightState, Hold, PursuitModel, arrival_curve
from clotho_mission.pipeline import plan_scenario
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.sim import vehicle
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.executor import compile_missions
from clotho_mission.sim.fleet_flight import start_item
from clotho_mission.sim.wind import Wind

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
AIRFRAME = Airframe(l1_period_s=15.0, l1_damping=0.75, roll_limit_deg=65.0, wp_radius_m=50.0,
                    loiter_radius_m=80.0)  # fmt: skip
MODEL = PursuitModel(l1_period_s=15.0, l1_damping=0.75, bank_max_deg=65.0)
RELEASES = 12  # over one turn of the hold


@pytest.fixture(scope="module")
def uav1():
    plan = plan_scenario(load_scenario(MISSIONS / "paper_case3.yaml"))
    return plan, plan.vehicles[0]


def fly_releases(plan, v, wind: Wind, settle_s=150.0):
    """Simulated passages of A: (observation state, hold, release offsets after it, times
    from each release to A)."""
    cm = compile_missions([v.mission.items], plan.frame)
    a_seq, hold_seq = start_item(v.mission.items)
    he, hn = float(cm.east_m[0, hold_seq]), float(cm.north_m[0, hold_seq])
    radius = abs(float(v.mission.items[hold_seq].param3))
    tas = float(v.mission.items[1].param2)  # the hold's DO_CHANGE_SPEED (still air: TAS)
    state = vehicle.initial_state(
        RELEASES, east_m=he + radius, north_m=hn, up_m=v.altitude_m, psi_rad=math.pi / 2,
        tas_ms=tas, item=hold_seq,
    )  # fmt: skip
    dt = AIRFRAME.dt_s
    while state.t_s < settle_s:
        state = vehicle.step(state, cm, AIRFRAME, wind, None)
    ge, gn = state.ground_velocity
    seen = FlightState(float(state.east_m[0]), float(state.north_m[0]), float(ge[0]), float(gn[0]))
    t_obs = state.t_s
    period = 2 * math.pi * radius / tas
    release = 12.0 + np.arange(RELEASES) * period / RELEASES
    released = np.zeros(RELEASES, bool)
    best = np.full(RELEASES, np.inf)
    passage = np.full(RELEASES, np.nan)
    ae, an = float(cm.east_m[0, a_seq]), float(cm.north_m[0, a_seq])
    while state.t_s < t_obs + release[-1] + 400.0 and np.isnan(passage).any():
        go = ~released & (state.t_s - t_obs >= release - 0.5 * dt)
        if go.any():
            state = vehicle.set_current(state, cm, np.where(go, a_seq, -1))
            released |= go
        state = vehicle.step(state, cm, AIRFRAME, wind, None)
        d = np.hypot(state.east_m - ae, state.north_m - an)
        closer = released & np.isnan(passage) & (d < best)
        best = np.where(closer, d, best)
        # the closest approach: the distance grows again after coming within 100 m
        done = released & np.isnan(passage) & ~closer & (best < 100.0)
        passage = np.where(done, state.t_s - dt - t_obs - release, passage)
    hold = Hold(he - ae, hn - an, radius, v.mission.items[hold_seq].param3 > 0, tas)
    return replace(seen, east_m=seen.east_m - ae, north_m=seen.north_m - an), hold, release, passage


def predicted(seen, hold, release, wind_vector):
    held = replace(hold, wind_e_ms=wind_vector[0], wind_n_ms=wind_vector[1])
    curve = arrival_curve(seen, held, (0.0, 0.0), earliest_s=0.0, latest_s=release[-1] + 1.0,
                          model=MODEL, step_s=0.1)  # fmt: skip
    arrival = np.interp(release, curve.release_s, curve.arrival_s)
    return arrival - release


@pytest.mark.parametrize("from_deg", [0.0, 90.0, 180.0, 270.0])
def test_release_to_a_in_a_10ms_wind_is_predicted_within_a_second(uav1, from_deg):
    """In 10 m/s from each quarter, releases over a turn: the model with the wind predicts the
    simulated release-to-A time within 1 s (the A-passage spread goal) for at least 9 of 12
    releases, and within 0.5 s at the median; without the wind it is off by more than 3 s (the
    timed release's spread in SITL came from there)."""
    plan, v = uav1
    wind = Wind.constant(10.0, from_deg)
    seen, hold, release, flown = fly_releases(plan, v, wind)
    assert np.isfinite(flown).all()
    with_wind = np.abs(predicted(seen, hold, release, wind.bands[0].vector_ms) - flown)
    blind = np.abs(predicted(seen, hold, release, (0.0, 0.0)) - flown)
    assert np.sum(with_wind <= 1.0) >= 9 and np.median(with_wind) <= 0.5, with_wind
    assert np.max(blind) > 3.0 and np.median(blind) > 3.0, blind


@pytest.mark.parametrize("from_deg", [0.0, 90.0, 180.0, 270.0])
def test_every_release_over_a_turn_in_a_10ms_wind_within_a_second(uav1, from_deg):
    """Every release, also those turning back towards A (3-8 s off while the model wrapped
    Nu1 + Nu2, which AP_L1_Control does not, and lagged the turn rate instead of the bank)."""
    plan, v = uav1
    wind = Wind.constant(10.0, from_deg)
    seen, hold, release, flown = fly_releases(plan, v, wind)
    err = np.abs(predicted(seen, hold, release, wind.bands[0].vector_ms) - flown)
    assert np.max(err) <= 1.0, err


def test_still_air_is_unchanged(uav1):
    plan, v = uav1
    seen, hold, release, flown = fly_releases(plan, v, Wind())
    err = predicted(seen, hold, release, (0.0, 0.0)) - flown
    assert np.max(np.abs(err)) <= 1.5, err


def test_the_release_takes_the_scenarios_wind_unless_the_vehicle_reports_its_own(tmp_path):
    """The scenario's `wind:` reaches the timed release at each vehicle's altitude (a west wind:
    the air moves east); a vehicle's own WIND estimate, measured now where it flies, wins."""
    from clotho_mission.cli.start_cmd import expected_winds
    from clotho_mission.fleet.config import load_fleet
    from clotho_mission.fleet.release_core import Observation, hold_wind

    text = (MISSIONS / "paper_case3.yaml").read_text(encoding="utf-8")
    (tmp_path / "case.yaml").write_text(
        text + "\nwind:\n  - {below_m: 80, speed: 3, from_deg: 0}\n  - {speed: 8, from_deg: 270}\n"
    )
    (tmp_path / "fleet.yaml").write_text(
        "scenario: case.yaml\nvehicles:\n"
        + "".join(
            f"  uav{i}: {{connection: 'udpout:127.0.0.1:9', sysid: {i}}}\n" for i in (1, 2, 3)
        )
    )
    winds = expected_winds(load_fleet(tmp_path / "fleet.yaml"), None)
    assert set(winds) == {"uav1", "uav2", "uav3"}
    assert winds["uav1"] == pytest.approx((8.0, 0.0), abs=1e-9)  # at 100 m: the upper band
    obs = Observation(0.0, 41.0, 14.0, 0.0, 18.0)
    assert hold_wind(obs, winds["uav1"]) == winds["uav1"]
    own = replace(obs, wind=(1.0, -2.0))
    assert hold_wind(own, winds["uav1"]) == (1.0, -2.0)
    assert hold_wind(obs, None) == (0.0, 0.0)


def test_an_observation_whose_wind_came_late_keeps_the_vehicles_last_one():
    """Ten SITL instances at x2 under load: a WIND answer can miss its 0.3 s, and a release then
    predicted in still air passed A 11.5 s late in 10 m/s. A reading without WIND is asked once
    more when none came yet, and otherwise carries the vehicle's last WIND of this release."""
    from types import SimpleNamespace

    from clotho_mission.fleet.clock import ManualClock
    from clotho_mission.fleet.release import _Timed
    from clotho_mission.fleet.release_core import Observation
    from clotho_mission.flight.release_model import PursuitModel

    answers = [None, (3.0, -4.0), None, None]  # the winds the vehicle's readings bring, in turn
    calls = []

    def read(link, sysid, compid, clock):
        calls.append(sysid)
        return Observation(0.0, 41.0, 14.0, 0.0, 18.0, wind=answers[len(calls) - 1])

    timed = _Timed(ManualClock(), PursuitModel(), read, 1.0)
    p = SimpleNamespace(link=None, sysid=1, vehicle=SimpleNamespace(id="uav1", compid=1))
    first = timed._read("uav1", p)  # no wind in the first answer: asked again, and it came
    assert first.wind == (3.0, -4.0) and len(calls) == 2
    later = timed._read("uav1", p)  # late again: the last one, no second request
    assert later.wind == (3.0, -4.0) and len(calls) == 3



def test_pooled_winds_take_the_median_of_a_band_and_need_three_estimates():
    from clotho_mission.flight.air_mass import pooled_winds

    low, high = (10.0, 0.0), (3.0, 4.0)  # two scenario bands
    estimates = {"a": (9.9, 0.2), "b": (10.1, -0.1), "c": (8.1, 0.0), "d": None,
                 "e": (3.0, 4.2), "f": (2.8, 3.9)}  # fmt: skip
    expected = {"a": low, "b": low, "c": low, "d": low, "e": high, "f": high}
    pooled = pooled_winds(estimates, expected)
    assert set(pooled) == {"a", "b", "c", "d"}  # the upper band has two estimates: its own each
    for v in "abcd":
        assert pooled[v] == pytest.approx((9.9, 0.0))
    assert pooled_winds({"a": (1.0, 1.0), "b": (2.0, 2.0)}) == {}
    assert pooled_winds({"a": (1.0, 1.0), "b": (float("nan"), 0.0), "c": (3.0, 3.0)}) == {}
    everyone = pooled_winds({"a": (1.0, 0.0), "b": (2.0, 0.0), "c": (9.0, 0.0)})
    assert everyone == {v: pytest.approx((2.0, 0.0)) for v in "abc"}  # no scenario wind: one band


def test_only_aircraft_circling_at_one_altitude_share_their_wind():
    """ArduPlane SITL's wind grows as sqrt(height) up to 60 m: holds at 40 m circle in 8.2 m/s of
    a 10 m/s wind, and their estimates are right. Layers 30 m apart are pooled apart; within one,
    altitudes a few metres apart are one layer; a vehicle with no altitude keeps its own."""
    from clotho_mission.flight.air_mass import pooled_winds

    estimates = {"low1": (8.1, 0.0), "low2": (8.3, 0.1), "low3": (8.2, -0.1),
                 "up1": (10.0, 0.0), "up2": (9.9, 0.2), "up3": (10.1, 0.0), "up4": (7.0, 0.0),
                 "none": (5.0, 0.0)}  # fmt: skip
    alts = {"low1": 40.0, "low2": 42.0, "low3": 38.5, "up1": 100.0, "up2": 103.0, "up3": 97.0,
            "up4": 101.0, "none": None}  # fmt: skip
    pooled = pooled_winds(estimates, None, alts)
    assert "none" not in pooled
    assert all(pooled[v] == pytest.approx((8.2, 0.0)) for v in ("low1", "low2", "low3"))
    assert all(pooled[v] == pytest.approx((9.95, 0.0)) for v in ("up1", "up2", "up3", "up4"))


def test_a_release_is_predicted_in_the_fleets_wind_not_one_aircrafts_stray_estimate(uav1):
    """SITL, the 10-aircraft corridor in 10 m/s from 270: ArduPlane's estimates read 8.1-10.1
    m/s while circling, and releases predicted in them passed A up to 8 s off. Three aircraft
    circling the same hold in the simulated 10 m/s, one reporting 8 m/s: the release core
    predicts all three in the fleet's median, and that prediction meets the simulated flight."""
    from clotho_mission.fleet import release_core as core
    from clotho_mission.geo.frame import EnuFrame
    from clotho_mission.scenario.model import Origin

    plan, v = uav1
    wind = Wind.constant(10.0, 270.0)
    seen, hold, release, flown = fly_releases(plan, v, wind)
    frame = EnuFrame(Origin(41.1155, 14.1781, 0.0))  # centred on A, as ReleaseGeometry.local()
    hold_lat, hold_lon, _ = frame.to_geodetic(hold.east_m, hold.north_m)
    a_lat, a_lon, _ = frame.to_geodetic(0.0, 0.0)
    geometry = core.ReleaseGeometry(float(hold_lat), float(hold_lon), hold.radius_m,
                                    hold.clockwise, hold.airspeed_ms, float(a_lat), float(a_lon))  # fmt: skip
    lat, lon, _ = frame.to_geodetic(seen.east_m, seen.north_m)
    estimates = {"uav1": (10.1, 0.1), "uav2": (9.8, -0.2), "uav3": (8.0, 0.0)}
    observed = {
        vid: core.Observation(0.0, float(lat), float(lon), seen.vn_ms, seen.ve_ms, 150.0, w)
        for vid, w in estimates.items()
    }
    prediction = core.predict(
        dict.fromkeys(observed, geometry), dict.fromkeys(observed, MODEL), observed, 0.0, None,
        1.0,
    )  # fmt: skip
    used = prediction.local["uav3"][1].wind
    assert used == pytest.approx((9.8, 0.0))
    pooled = np.abs(predicted(seen, hold, release, used) - flown)
    stray = np.abs(predicted(seen, hold, release, estimates["uav3"]) - flown)
    assert np.sum(pooled <= 1.0) >= 9 and np.median(pooled) <= 0.5, pooled
    # in its own 8 m/s the same releases miss the 1 s goal in most of the turn (400 m run-in)
    assert np.sum(stray > 1.0) >= 6 and np.max(stray) > 2.0, stray
