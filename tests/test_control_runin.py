"""Keeping the time to A on the run-in (issue 9): the keeper acts on the straight line from the hold
centre to A once a released aircraft flies it, and nowhere else before A.

Independent peers: positions are placed on the line by hand (A and the hold centre read from the
mission's items, not from the keeper), airspeeds compared with the textbook ISA equivalent
airspeed of test_control_keeper, and the closed loop's passage of A is the simulated aircraft's
crossing of the line through A normal to its run-in.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.control.runin import RunInLine
from clotho_mission.daemon.timekeeper import KeepPlannedSpeeds, Telemetry
from clotho_mission.fleet.keeper import keeper_for
from clotho_mission.formats.fleet_plan import fleet_plan_from_dict
from clotho_mission.mission.items import CMD_NAV_LOITER_UNLIM
from clotho_mission.sim import vehicle
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.executor import compile_missions
from clotho_mission.sim.fleet_flight import start_item
from clotho_mission.sim.wind import Wind
from daemon_support import case1_plan
from test_control_keeper import SITL_LIKE, V_MAX, V_MIN, isa_eas, sim_telemetry

HOLD_TAS_MS = 18.0


@pytest.fixture(scope="module")
def plan():
    return fleet_plan_from_dict(case1_plan())


def line_of(plan):
    """A and the hold centre (ENU m) from the mission's own items, and the unit vector to A."""
    v = plan.vehicles[0]
    hold = next(it for it in v.mission.items if it.command == CMD_NAV_LOITER_UNLIM)
    a = v.mission.items[list(v.mission.items).index(hold) + 1]
    home = plan.origin.alt_m
    ce, cn, _ = plan.frame.to_enu(hold.lat_deg, hold.lon_deg, home + hold.z)
    ae, an, _ = plan.frame.to_enu(a.lat_deg, a.lon_deg, home + a.z)
    d = math.hypot(ae - ce, an - cn)
    return (float(ae), float(an)), (float(ce), float(cn)), ((ae - ce) / d, (an - cn) / d)


def on_line(plan, before_a_m, seq, speed_ms=HOLD_TAS_MS, off_m=0.0, course_off_deg=0.0, t=0.0):
    """Telemetry of an aircraft ``before_a_m`` short of A on the run-in line (``off_m`` to its
    left), its ground course ``course_off_deg`` off the line's, in still air."""
    (ae, an), _, (ue, un) = line_of(plan)
    e, n = ae - before_a_m * ue - off_m * un, an - before_a_m * un + off_m * ue
    c = math.atan2(un, ue) + math.radians(course_off_deg)
    lat, lon, _ = plan.frame.to_geodetic(e, n, plan.vehicles[0].altitude_m)
    alt_amsl = plan.origin.alt_m + plan.vehicles[0].altitude_m
    return Telemetry(
        t_utc_s=1e9 + t, mission_seq=seq, lat_deg=float(lat), lon_deg=float(lon),
        alt_rel_m=plan.vehicles[0].altitude_m, vn_ms=speed_ms * math.sin(c),
        ve_ms=speed_ms * math.cos(c), airspeed_ms=isa_eas(speed_ms, alt_amsl),
        groundspeed_ms=speed_ms, wind_speed_ms=None,
    )  # fmt: skip


def test_the_line_is_the_straight_from_the_hold_centre_to_a_and_only_that():
    line = RunInLine(1000.0, 0.0, 0.0, 0.0)  # centre at the origin, A 1 km east
    assert line.locate(400.0, 5.0, 18.0, 0.0) == pytest.approx((-600.0, 18.0))
    assert line.locate(400.0, 31.0, 18.0, 0.0) is None  # 31 m off it
    assert line.locate(400.0, 0.0, 18.0 * math.cos(0.5), 18.0 * math.sin(0.5)) is None  # 29 deg
    assert line.locate(-10.0, 0.0, 18.0, 0.0) is None  # behind the centre
    assert line.locate(1001.0, 0.0, 18.0, 0.0) is None  # past A: the route's keeper
    assert line.locate(400.0, 0.0, -18.0, 0.0) is None  # flying away from A
    with pytest.raises(ValueError):
        RunInLine(5.0, 5.0, 5.0, 5.0)


def test_behind_on_the_run_in_is_commanded_faster_and_ahead_slower(plan):
    """Joined on time (600 m short of A, 600 / 18 s before T0), then 40 m behind or ahead of
    that pace: the command is faster or slower than the hold's airspeed, in EAS."""
    keeper = keeper_for(plan, "uav1")
    a_seq = keeper.route.seqs[0]
    alt_amsl = plan.origin.alt_m + plan.vehicles[0].altitude_m
    t_join = -600.0 / HOLD_TAS_MS
    commands = {}
    for lead_m in (-40.0, 40.0):
        state, _ = keeper.step(keeper.initial(), on_line(plan, 600.0, a_seq, t=t_join), t_join)
        assert state.error_m == pytest.approx(0.0, abs=0.5)
        sent = []
        for k in range(1, 15):
            t = t_join + k
            before = 600.0 - HOLD_TAS_MS * k - lead_m
            state, value = keeper.step(state, on_line(plan, before, a_seq, t=t), t)
            sent += [] if value is None else [value]
        assert state.error_m == pytest.approx(-lead_m, abs=0.5)
        commands[lead_m] = sent[-1]
    hold_eas = isa_eas(HOLD_TAS_MS, alt_amsl)
    assert commands[-40.0] > hold_eas + 1.0
    assert commands[40.0] < hold_eas - 1.0
    assert isa_eas(V_MIN, alt_amsl) - 0.01 <= min(commands.values())
    assert max(commands.values()) <= isa_eas(V_MAX, alt_amsl) + 0.01


def test_nothing_in_the_hold_or_turning_out_of_it(plan):
    """Before the release (the hold's item current) nothing, even on the line and late; after
    it, nothing while the aircraft turns out of the hold (off the line, or its course across
    it), where a speed change would move its ground track."""
    keeper = keeper_for(plan, "uav1")
    a_seq = keeper.route.seqs[0]
    for tel in (
        on_line(plan, 600.0, a_seq - 1, t=-5.0),  # still in the hold
        on_line(plan, 600.0, a_seq, off_m=60.0, t=-5.0),  # turning out, 60 m off the line
        on_line(plan, 600.0, a_seq, course_off_deg=45.0, t=-5.0),  # on it, still turning
    ):
        state, value = keeper.step(keeper.initial(), tel, -5.0)
        assert value is None and not math.isfinite(state.error_m) and not state.done


def fly_run_in(
    plan, keeper, wind: Wind, before_a_m: float, period_s: float = 1.0, tas0_ms: float = HOLD_TAS_MS,
    t0_s: float | None = None,
) -> float:  # fmt: skip
    """Released on the run-in line ``before_a_m`` short of A at the hold's airspeed (or joining
    it at ``tas0_ms``, the hold's airspeed demanded), with T0 predicted in still air
    (``before_a_m / HOLD_TAS_MS`` from now, or ``t0_s``), flown by the simulated vehicle in
    ``wind``; the passage of A against T0 (s, + = late)."""
    v = plan.vehicles[0]
    home = plan.origin.alt_m
    cm = compile_missions([v.mission.items], plan.frame)
    a_seq, hold = start_item(v.mission.items)
    (ae, an), _, (ue, un) = line_of(plan)
    state = vehicle.initial_state(
        1, east_m=ae - before_a_m * ue, north_m=an - before_a_m * un, up_m=v.altitude_m,
        psi_rad=math.atan2(un, ue), tas_ms=tas0_ms, item=a_seq,
        prev_e_m=cm.east_m[0, hold], prev_n_m=cm.north_m[0, hold],
    )  # fmt: skip
    airframe = Airframe(airspeed_min_ms=V_MIN, airspeed_max_ms=V_MAX, **SITL_LIKE)
    if tas0_ms != HOLD_TAS_MS:
        state = vehicle.command_airspeed(state, airframe, HOLD_TAS_MS)

    def eas_to_tas(eas, up):
        return np.asarray(eas) / np.vectorize(lambda h: isa_eas(1.0, h))(home + np.asarray(up))

    t0 = before_a_m / HOLD_TAS_MS if t0_s is None else t0_s
    k_state, next_t, f_prev = keeper.initial(), 0.0, None
    while state.t_s < 3.0 * t0 + 60.0:
        t = state.t_s
        e, n, up = float(state.east_m[0]), float(state.north_m[0]), float(state.up_m[0])
        if t + 1e-9 >= next_t:
            next_t = t + period_s
            k_state, eas = keeper.step(k_state, sim_telemetry(plan, state), t - t0)
            if eas is not None:
                state = vehicle.command_airspeed(state, airframe, eas / isa_eas(1.0, home + up))
        f = (e - ae) * ue + (n - an) * un
        if f_prev is not None and f_prev < 0 <= f:
            return t - airframe.dt_s * f / (f - f_prev) - t0
        f_prev = f
        state = vehicle.step(state, cm, airframe, wind, None, eas_to_tas)
    return math.inf


@pytest.mark.parametrize("from_deg", [225.0, 45.0], ids=["tailwind", "headwind"])
def test_a_run_in_released_for_still_air_passes_a_within_1s_in_a_5ms_wind(plan, from_deg):
    """Case 1's line runs north-east: 5 m/s along it (from 225 or 45) moves the passage of A of
    a 900 m run-in by 10-20 s when nothing is kept; kept from the line on, within 1 s."""
    wind = Wind.constant(5.0, from_deg)
    open_loop = fly_run_in(plan, KeepPlannedSpeeds(), wind, 900.0)
    kept = fly_run_in(plan, keeper_for(plan, "uav1"), wind, 900.0)
    assert abs(open_loop) > 10.0
    assert abs(kept) <= 1.0, (open_loop, kept)


def test_the_fleet_clock_sees_the_run_ins_reference_speed_on_the_line_and_the_plans_after(plan):
    """The shared clock judges whether a vehicle can keep up from its reference speed: on the
    run-in the speed that takes it from where it joined (500 m short of A, 30 s before T0) to A
    at T0 (16.7 m/s; it flew 14, the plan's at A is 18), on the route the plan's."""
    keeper = keeper_for(plan, "uav1")
    a_seq = keeper.route.seqs[0]
    state, _ = keeper.step(keeper.initial(), on_line(plan, 500.0, a_seq, speed_ms=14.0), -30.0)
    assert keeper.reference_speed_ms(state, -30.0) == pytest.approx(500.0 / 30.0, abs=0.01)
    planned = float(plan.vehicles[0].trajectory.v_at(5.0))
    assert keeper.reference_speed_ms(keeper.initial(), 5.0) == pytest.approx(planned)


@pytest.mark.parametrize("early_s", [3.0, 0.0, -3.0])
def test_joining_the_line_still_gaining_speed_passes_a_within_1s(plan, early_s):
    """Out of the turn an aircraft joins the line below its steady speed (SITL: 22 m/s at the
    join, 27 steady). Joined at 12 m/s TAS, gaining 18, with T0 when the uncorrected flight
    passes A plus or minus 3 s: kept, within 1 s of T0 (a reference at the join's own speed
    missed by 1.0-3.0 s)."""
    wind = Wind.constant(0.0, 0.0)
    open_loop = fly_run_in(plan, KeepPlannedSpeeds(), wind, 900.0, tas0_ms=12.0)
    t0 = open_loop + 900.0 / HOLD_TAS_MS + early_s
    kept = fly_run_in(plan, keeper_for(plan, "uav1"), wind, 900.0, tas0_ms=12.0, t0_s=t0)
    assert abs(kept) <= 1.0, kept
