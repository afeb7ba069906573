"""A hold flown at a wind-safe airspeed, and the release that slows its run-in (issue 9).

The rule (mission.hold_speed), the missions it writes, the run-in's speed ramp in the L1 release
integration against a closed-form integral of the same profile, and the release model's passage
of A against the simulated vehicle flying the mission's own items in a 10 m/s tailwind.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.errors import WindError
from clotho_mission.fleet.release_core import ReleaseGeometry, runin_ramp
from clotho_mission.fleet.release_items import release_geometry, release_item, release_target
from clotho_mission.flight.l1_batch import SpeedRamp
from clotho_mission.flight.release_model import (
    FlightState,
    Hold,
    PursuitModel,
    arrival_curve,
    time_to_pass,
)
from clotho_mission.mission.autopilot_speed import ARDUPLANE
from clotho_mission.mission.hold_speed import (
    HOLD_GROUND_FRACTION,
    hold_airspeed_ms,
    hold_is_safe,
    hold_speed_change,
    wind_safe_airspeed_ms,
)
from clotho_mission.sim import vehicle as V
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.executor import compile_missions
from clotho_mission.sim.wind import Wind, WindBand
from test_sim_vehicle import FRAME, Mission  # missions written by hand, in its frame

# -- the rule ------------------------------------------------------------------------------------


def test_still_air_and_light_winds_keep_the_first_stretchs_speed():
    assert hold_airspeed_ms(14.0, 0.0, 30.0) == 14.0
    assert hold_airspeed_ms(14.0, 5.0, 30.0) == 14.0  # 1.5 x 5 = 7.5 < 14
    assert hold_speed_change("uav1", 14.0, 5.0, 30.0) is None


def test_a_tailwind_hold_flies_fast_enough_to_keep_a_third_of_its_airspeed_upwind():
    v = hold_airspeed_ms(11.6, 10.0, 30.0)
    assert v == pytest.approx(15.0)
    # upwind the ground speed is V - W: the fraction the rule keeps
    assert (v - 10.0) / v == pytest.approx(HOLD_GROUND_FRACTION)
    assert hold_speed_change("uav1", 11.6, 10.0, 30.0) == pytest.approx(15.0)
    assert hold_airspeed_ms(16.0, 10.0, 30.0) == 16.0  # already faster: kept
    assert hold_is_safe(15.0, 10.0) and not hold_is_safe(14.0, 10.0)


def test_a_wind_the_top_airspeed_cannot_hold_against_is_refused_by_name():
    assert wind_safe_airspeed_ms(25.0) == pytest.approx(37.5)
    with pytest.raises(WindError, match=r"uav3.*hold cannot be flown.*25\.0 m/s.*aircraft\.speed\.max"):
        hold_speed_change("uav3", 20.0, 25.0, 30.0)


# -- the mission and the release's items ---------------------------------------------------------


def test_the_release_runs_the_speed_item_between_the_hold_and_a():
    m = Mission()
    m.speed(15.0)
    m.loiter(-600.0, 0.0, 150.0)
    runin = m.speed(11.5)
    a = m.wp(0.0, 0.0, accept_m=5.0)
    m.wp(2000.0, 0.0, accept_m=5.0)
    assert release_item(m.items) == a
    assert release_target(m.items, a) == runin
    geometry = release_geometry(m.items, a)
    assert geometry.airspeed_ms == 15.0 and geometry.runin_airspeed_ms == 11.5
    ramp = runin_ramp(geometry, 15.0)
    assert ramp is not None and ramp.to_ms == pytest.approx(11.5)
    # a mission without the second item releases to A, as before, with no ramp
    plain = Mission()
    plain.speed(15.0)
    plain.loiter(-600.0, 0.0, 150.0)
    a2 = plain.wp(0.0, 0.0, accept_m=5.0)
    plain.wp(2000.0, 0.0, accept_m=5.0)
    assert release_target(plain.items, a2) == a2
    assert release_geometry(plain.items, a2).runin_airspeed_ms is None


def test_runin_ramp_of_equal_commands_is_none():
    g = ReleaseGeometry(0.0, 0.0, 100.0, True, 15.0, 0.0, 0.01, 15.0)
    assert runin_ramp(g, 15.2) is None


# -- the ramp in the L1 integration, against a closed form ---------------------------------------


def _closed_form_time_s(distance_m: float, v0: float, ramp: SpeedRamp, wind_along: float) -> float:
    """When the ground distance flown (v(t) + wind along) reaches ``distance_m``: hold ``v0`` for
    the delay, a linear ramp, then ``to_ms`` (piecewise integrals, solved per piece)."""
    t_ramp = abs(ramp.to_ms - v0) / ramp.rate_ms2
    a = math.copysign(ramp.rate_ms2, ramp.to_ms - v0)
    d1 = (v0 + wind_along) * ramp.delay_s
    if distance_m <= d1:
        return distance_m / (v0 + wind_along)
    d2 = (v0 + wind_along) * t_ramp + 0.5 * a * t_ramp**2
    if distance_m <= d1 + d2:
        rest = distance_m - d1  # (v0 + w) t + a t^2 / 2 = rest
        b = v0 + wind_along
        return ramp.delay_s + (-b + math.sqrt(b * b + 2 * a * rest)) / a
    return ramp.delay_s + t_ramp + (distance_m - d1 - d2) / (ramp.to_ms + wind_along)


@pytest.mark.parametrize("wind_e", [0.0, 10.0, -6.0])
@pytest.mark.parametrize(("v0", "v1"), [(15.0, 11.5), (12.0, 18.0)])
def test_a_straight_run_in_with_the_ramp_takes_the_integral_of_its_speed(v0, v1, wind_e):
    ramp = SpeedRamp(v1, *ARDUPLANE.step_timing(v0, v1))
    model = PursuitModel(roll_tau_s=0.0, dt_s=0.01)
    t = time_to_pass(-800.0, 0.0, 0.0, v0, (0.0, 0.0), model, track_from=(-1200.0, 0.0),
                     wind=(wind_e, 0.0), ramp=ramp)  # fmt: skip
    expected = _closed_form_time_s(800.0, v0, ramp, wind_e)
    # the integration takes each step's speed at its start: within one step of the truth
    assert float(t[0]) == pytest.approx(expected, abs=0.02)
    held = time_to_pass(-800.0, 0.0, 0.0, v0, (0.0, 0.0), model, track_from=(-1200.0, 0.0),
                        wind=(wind_e, 0.0))  # fmt: skip
    assert float(held[0]) == pytest.approx(800.0 / (v0 + wind_e), abs=0.02)


# -- the release model against the simulated vehicle ---------------------------------------------

#: ArduPlane SITL's tuning (plane.parm): the release model's defaults
SITL_AIRFRAME = Airframe(l1_period_s=15.0, roll_limit_deg=65.0, wp_radius_m=50.0,
                         loiter_radius_m=80.0)  # fmt: skip


@pytest.mark.parametrize("wait_s", [0.0, 9.0, 21.0, 33.0, 47.0])
def test_a_release_from_a_fast_hold_in_a_tailwind_passes_a_when_the_model_says(wait_s):
    """The corridor's failing case: 10 m/s from 270 (blowing east), the route east from A; the
    hold at 15 m/s (the rule), the run-in commanded 11.5 m/s. Each release, from where the
    simulated aircraft is on its circle, is predicted from that one observation (as `start`
    does) and flown by the simulated vehicle through the mission's own items. The goal is A
    within 0.5 s of the prediction (a fleet spread of 1 s)."""
    m = Mission()
    m.speed(15.0)
    hold = m.loiter(-1000.0, 0.0, 150.0)
    runin = m.speed(11.5)
    a = m.wp(0.0, 0.0, accept_m=5.0)
    m.wp(3000.0, 0.0, accept_m=5.0)
    wind = Wind((WindBand(10.0, 270.0),))
    cm = compile_missions([m.items], FRAME)
    state = V.initial_state(1, east_m=-1000.0, north_m=150.0, up_m=100.0, psi_rad=0.0,
                            tas_ms=15.0, item=hold)  # fmt: skip
    dt = SITL_AIRFRAME.dt_s
    for _ in range(int(round((240.0 + wait_s) / dt))):  # two turns and more: settled
        state = V.step(state, cm, SITL_AIRFRAME, wind)
    ve, vn = state.ground_velocity
    observed = FlightState(float(state.east_m[0]), float(state.north_m[0]), float(ve[0]),
                           float(vn[0]))  # fmt: skip
    geometry = release_geometry(m.items, a)
    ramp = runin_ramp(geometry, 15.0)
    hold_model = Hold(-1000.0, 0.0, 150.0, True, 15.0, wind_e_ms=10.0, wind_n_ms=0.0, ramp=ramp)
    curve = arrival_curve(observed, hold_model, (0.0, 0.0), earliest_s=0.0, latest_s=0.2)
    predicted = float(curve.arrival_s[0] - curve.release_s[0])
    state = V.set_current(state, cm, release_target(m.items, a))
    assert int(state.item[0]) == runin
    released_at = state.t_s
    best, when = math.inf, math.nan
    for _ in range(int(round(200.0 / dt))):
        state = V.step(state, cm, SITL_AIRFRAME, wind)
        d = math.hypot(float(state.east_m[0]), float(state.north_m[0]))
        if d < best:
            best, when = d, state.t_s - released_at
        elif best < 30.0 and d > best + 50.0:
            break
    assert best < 30.0  # it flew through A
    assert float(state.tas_ms[0]) == pytest.approx(11.5, abs=0.3)  # the run-in item took effect
    assert when == pytest.approx(predicted, abs=0.5)
    # the same release predicted at the hold's speed all the way (no ramp) is seconds off
    held = arrival_curve(observed, Hold(-1000.0, 0.0, 150.0, True, 15.0, 10.0, 0.0), (0.0, 0.0),
                         earliest_s=0.0, latest_s=0.2)  # fmt: skip
    assert abs(float(held.arrival_s[0] - held.release_s[0]) - when) > 1.5
    assert np.isfinite(predicted)


# -- the keeper on a run-in that is still slowing down -------------------------------------------


def test_the_keeper_joins_the_run_in_only_once_the_release_speed_change_took_effect():
    """Released from a hold flown at 18 m/s into a run-in commanded 14: while the aircraft still
    flies 18 nothing is sent and no error counted (a reference from there would count the
    slow-down, which the release's T0 allowed for, as being ahead); at 14.3 it joins with no
    error. Positions placed on the line by hand (test_control_runin's peer)."""
    from dataclasses import replace as dc_replace

    from clotho_mission.fleet.keeper import keeper_for
    from clotho_mission.formats.fleet_plan import fleet_plan_from_dict
    from daemon_support import case1_plan
    from test_control_keeper import isa_eas
    from test_control_runin import on_line

    plan = fleet_plan_from_dict(case1_plan())
    keeper = keeper_for(plan, "uav1")
    alt_amsl = plan.origin.alt_m + plan.vehicles[0].altitude_m
    assert keeper.runin is not None and keeper.runin.airspeed_ms is None  # still air: none
    slowed = dc_replace(keeper, runin=dc_replace(keeper.runin, airspeed_ms=isa_eas(14.0, alt_amsl)))
    a_seq = keeper.route.seqs[0]
    state, value = slowed.step(slowed.initial(), on_line(plan, 700.0, a_seq, speed_ms=18.0), -40.0)
    assert value is None and not math.isfinite(state.error_m)
    assert not math.isfinite(state.runin_ms)
    state, value = slowed.step(state, on_line(plan, 520.0, a_seq, speed_ms=14.3), -30.0)
    assert math.isfinite(state.runin_ms) and state.error_m == pytest.approx(0.0, abs=0.5)
    # the keeper without the item joins at once, at 18 m/s
    plain, _ = keeper.step(keeper.initial(), on_line(plan, 700.0, a_seq, speed_ms=18.0), -40.0)
    assert math.isfinite(plain.runin_ms)
