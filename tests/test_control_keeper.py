"""The vehicle's time keeper (issue 9) against hand-built telemetry, and in a closed loop through the
simulated vehicle.

Independent peers: the commanded airspeed is checked against an ISA equivalent airspeed computed
here from the textbook formula (not the project's airspeed module); the telemetry positions are
placed on the planned path by the path's own sampling, ahead or behind the schedule by a stated
distance; the closed loop's arrival is the crossing of B's finish line by the simulated aircraft.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.daemon.config import load_daemon_config
from clotho_mission.daemon.plans import accept_plan
from clotho_mission.daemon.timekeeper import KeepPlannedSpeeds, Telemetry
from clotho_mission.errors import MissionError
from clotho_mission.fleet.keeper import keeper_factory, keeper_for
from clotho_mission.formats.fleet_plan import fleet_plan_from_dict
from clotho_mission.sim import vehicle
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.executor import compile_missions
from clotho_mission.sim.fleet_flight import start_item
from clotho_mission.sim.wind import Wind
from daemon_support import case1_plan, write_config

V_MIN, V_MAX = 5.0, 25.0  # paper case 1's aircraft speed range (TAS)


def isa_eas(tas_ms, alt_amsl_m):
    """EAS = TAS sqrt(rho / rho0), ISA troposphere (ICAO Doc 7488), written out independently."""
    t = 288.15 - 0.0065 * alt_amsl_m
    sigma = (t / 288.15) ** (9.80665 / (287.05287 * 0.0065) - 1.0)
    return tas_ms * math.sqrt(sigma)


@pytest.fixture(scope="module")
def plan():
    return fleet_plan_from_dict(case1_plan())


def alt_amsl(plan):
    return plan.origin.alt_m + plan.vehicles[0].altitude_m


def telemetry(plan, t_s, lead_m, tas_ms=None, seq=None, wind_ms=None):
    """The vehicle ``lead_m`` ahead of its schedule (negative: behind) at plan time ``t_s``,
    flying along the path at ``tas_ms`` (default: the planned speed) in still air."""
    v = plan.vehicles[0]
    s = float(v.trajectory.s_at(t_s)) + lead_m
    p = v.path.sample(s)
    speed = float(v.trajectory.v_at(t_s)) if tas_ms is None else tas_ms
    lat, lon, _ = plan.frame.to_geodetic(p.east_m[0], p.north_m[0], v.altitude_m)
    h = float(p.heading_rad[0])
    return Telemetry(
        t_utc_s=1e9 + t_s,
        mission_seq=seq,
        lat_deg=float(lat),
        lon_deg=float(lon),
        alt_rel_m=v.altitude_m,
        vn_ms=speed * math.sin(h),
        ve_ms=speed * math.cos(h),
        airspeed_ms=isa_eas(speed, alt_amsl(plan)),  # ArduPlane reports EAS
        groundspeed_ms=speed,
        wind_speed_ms=wind_ms,
    )


def hold_lead(plan, keeper, lead_m, t0_s=40.0, steps=40, period_s=1.0):
    """The keeper fed a vehicle that stays ``lead_m`` off its schedule; every value sent."""
    state = keeper.initial()
    sent = []
    for k in range(steps):
        t = t0_s + k * period_s
        state, value = keeper.step(state, telemetry(plan, t, lead_m), t)
        if value is not None:
            sent.append(value)
    return state, sent


def test_behind_schedule_is_commanded_faster_and_ahead_slower(plan):
    keeper = keeper_for(plan, "uav1")
    v_plan = float(plan.vehicles[0].trajectory.v_at(60.0))
    planned_eas = isa_eas(v_plan, alt_amsl(plan))
    behind_state, behind = hold_lead(plan, keeper, -40.0)
    ahead_state, ahead = hold_lead(plan, keeper, +40.0)
    _, on_time = hold_lead(plan, keeper, 0.0)
    assert behind_state.error_m == pytest.approx(40.0, abs=1.0)  # + = behind
    assert ahead_state.error_m == pytest.approx(-40.0, abs=1.0)
    # 40 m at ~18 m/s is 2.2 s: worth more than 1 m/s either way
    assert behind[-1] > planned_eas + 1.0
    assert ahead[-1] < planned_eas - 1.0
    assert on_time[-1] == pytest.approx(planned_eas, abs=0.3)


@pytest.mark.parametrize("lead_m", [-300.0, 300.0], ids=["far_behind", "far_ahead"])
def test_commands_saturate_at_the_range_in_eas_and_never_leave_it(plan, lead_m):
    keeper = keeper_for(plan, "uav1")
    _, sent = hold_lead(plan, keeper, lead_m, steps=80)
    lo, hi = isa_eas(V_MIN, alt_amsl(plan)), isa_eas(V_MAX, alt_amsl(plan))
    assert sent and all(lo <= x <= hi for x in sent)
    bound = hi if lead_m < 0 else lo
    # the bound is reached, as EAS at 150 m AMSL (0.7 % below the TAS 25 / 5 m/s: told apart)
    assert sent[-1] == pytest.approx(bound, abs=0.01)
    assert abs(sent[-1] - (V_MAX if lead_m < 0 else V_MIN)) > 0.02


def test_no_windup_after_a_long_saturation(plan):
    """Held at the top for a minute, 300 m behind; then it catches up at 10 m/s and stays on
    schedule: within half a minute the command is back at the planned speed, without a stored
    integral driving it on (within 1 m/s)."""
    keeper = keeper_for(plan, "uav1")
    state = keeper.initial()
    leads = [-300.0] * 60 + [-300.0 + 10.0 * k for k in range(1, 31)] + [0.0] * 30
    sent = []
    for k, lead in enumerate(leads):
        t = 20.0 + k
        state, value = keeper.step(state, telemetry(plan, t, lead), t)
        if k == 59:
            assert state.saturated
        if value is not None:
            sent.append((t, value))
    planned_eas = isa_eas(float(plan.vehicles[0].trajectory.v_at(139.0)), alt_amsl(plan))
    assert state.error_m == pytest.approx(0.0, abs=1.0)
    assert sent[-1][1] == pytest.approx(planned_eas, abs=1.0)


def test_nothing_before_a_or_after_b(plan):
    keeper = keeper_for(plan, "uav1")
    state = keeper.initial()
    for t in (-30.0, -1.0, -0.01):
        state, value = keeper.step(state, telemetry(plan, 0.0, -40.0), t)
        assert value is None
    arrival = plan.vehicles[0].trajectory.arrival_s
    state, value = keeper.step(state, telemetry(plan, arrival, 0.0), arrival)
    assert value is None and state.done
    # once past B, nothing more, even for a sample that looks behind
    for t in (arrival + 1.0, arrival + 30.0):
        state, value = keeper.step(state, telemetry(plan, arrival - 20.0, -40.0), t)
        assert value is None


def test_a_sample_without_airspeed_or_far_off_the_path_gives_no_command(plan):
    keeper = keeper_for(plan, "uav1")
    state, value = keeper.step(
        keeper.initial(), Telemetry(1e9, lat_deg=41.1, lon_deg=14.2, vn_ms=1.0, ve_ms=1.0), 10.0
    )
    assert value is None
    far = telemetry(plan, 30.0, 0.0)
    lat, lon, _ = plan.frame.to_geodetic(-2000.0, 3000.0, 100.0)
    far = Telemetry(**{**far.__dict__, "lat_deg": float(lat), "lon_deg": float(lon)})
    state, value = keeper.step(keeper.initial(), far, 30.0)
    assert value is None


# -- the closed loop through the simulated vehicle ---------------------------------------------

SITL_LIKE = dict(l1_period_s=15.0, roll_limit_deg=65.0, wp_radius_m=50.0, loiter_radius_m=80.0)


def sim_telemetry(plan, state) -> Telemetry:
    """What ArduPlane would report of the simulated vehicle's (one-element) state: position,
    ground velocity, EAS airspeed, wind speed and current item (``t_utc_s`` = 1e9 + sim time)."""
    home = plan.origin.alt_m
    e, n, up = float(state.east_m[0]), float(state.north_m[0]), float(state.up_m[0])
    ge, gn = state.ground_velocity
    lat, lon, _ = plan.frame.to_geodetic(e, n, up)
    return Telemetry(
        t_utc_s=1e9 + state.t_s,
        mission_seq=int(state.item[0]),
        lat_deg=float(lat),
        lon_deg=float(lon),
        alt_rel_m=up,
        vn_ms=float(gn[0]),
        ve_ms=float(ge[0]),
        airspeed_ms=isa_eas(float(state.tas_ms[0]), home + up),
        groundspeed_ms=float(math.hypot(ge[0], gn[0])),
        wind_speed_ms=float(math.hypot(state.wind_e_ms[0], state.wind_n_ms[0])),
    )


def fly_case1(plan, keeper, wind: Wind, period_s: float = 1.0, early_s: float = 0.0) -> float:
    """Fly case 1 from A at t = 0 in ``wind``; every ``period_s`` the sim's state becomes a
    Telemetry (EAS airspeed, as ArduPlane reports), the keeper steps, and its command (EAS, as
    ArduPlane takes it) reaches the sim as the TAS ArduPlane would fly. Returns the arrival error
    (s; the crossing of B's finish line against the planned arrival). ``early_s``: the vehicle
    passes A that long before the plan's T0 (a release that came too early)."""
    v = plan.vehicles[0]
    home = plan.origin.alt_m
    items = v.mission.items
    cm = compile_missions([items], plan.frame)
    a_seq, hold = start_item(items)
    e0, n0, h0 = v.path.start_pose
    state = vehicle.initial_state(
        1, east_m=e0, north_m=n0, up_m=v.altitude_m, psi_rad=h0,
        tas_ms=float(v.trajectory.v_at(0.0)), item=a_seq,
        prev_e_m=cm.east_m[0, hold], prev_n_m=cm.north_m[0, hold],
    )  # fmt: skip
    airframe = Airframe(airspeed_min_ms=V_MIN, airspeed_max_ms=V_MAX, **SITL_LIKE)

    def eas_to_tas(eas, up):
        return np.asarray(eas) / np.vectorize(lambda h: isa_eas(1.0, h))(home + np.asarray(up))

    end_e, end_n, end_h = v.path.end_pose
    planned = v.trajectory.arrival_s
    k_state = keeper.initial()
    next_t = 0.0
    f_prev = None
    while state.t_s < planned + 200.0:
        t = state.t_s
        e, n, up = float(state.east_m[0]), float(state.north_m[0]), float(state.up_m[0])
        if t + 1e-9 >= next_t:
            next_t = t + period_s
            k_state, eas = keeper.step(k_state, sim_telemetry(plan, state), t - early_s)
            if eas is not None:
                state = vehicle.command_airspeed(state, airframe, eas / isa_eas(1.0, home + up))
        f = (e - end_e) * math.cos(end_h) + (n - end_n) * math.sin(end_h)
        if math.hypot(e - end_e, n - end_n) < 150.0:
            if f_prev is not None and f_prev < 0 <= f:
                crossing = t - airframe.dt_s + airframe.dt_s * (-f_prev / (f - f_prev))
                return crossing - early_s - planned
            f_prev = f
        else:
            f_prev = None
        state = vehicle.step(state, cm, airframe, wind, None, eas_to_tas)
    return math.inf


@pytest.mark.parametrize("from_deg", [270.0, 45.0], ids=["from270", "from45_headwind"])
def test_closed_loop_in_a_6ms_wind_arrives_within_1s_where_the_planned_speeds_do_not(
    plan, from_deg
):
    wind = Wind.constant(6.0, from_deg)
    open_loop = fly_case1(plan, KeepPlannedSpeeds(), wind)
    kept = fly_case1(plan, keeper_for(plan, "uav1"), wind)
    assert abs(open_loop) > 10.0
    assert abs(kept) <= 1.0, (open_loop, kept)


def test_the_daemons_factory_keeps_time_on_the_accepted_plan(tmp_path):
    """What `clotho-mission daemon` plugs in: the keeper made from the plan the daemon accepted
    (its vehicle's part of the fleet plan) commands a vehicle behind schedule faster."""
    config = load_daemon_config(write_config(tmp_path, "udpout:127.0.0.1:9", 7))
    accepted = accept_plan(case1_plan(), config.fleet(), "inbox/plan.json")
    keeper = keeper_factory(lambda: accepted.document)(accepted.vehicle, 1e9)
    plan = fleet_plan_from_dict(accepted.document)
    _, sent = hold_lead(plan, keeper, -40.0)
    assert sent[-1] > isa_eas(float(plan.vehicles[0].trajectory.v_at(60.0)), alt_amsl(plan)) + 1.0
    with pytest.raises(MissionError, match="no plan"):
        keeper_factory(lambda: None)(accepted.vehicle, 1e9)


# -- where the vehicle is: its mission item against the route (issue 9) ------------------------


def route_seq(keeper, s_m):
    """The item a vehicle at arc length ``s_m`` flies to: the first route waypoint beyond it."""
    route = keeper.route
    return next(q for q, s in zip(route.seqs, route.s_m, strict=True) if s > s_m)


def test_a_vehicle_far_ahead_at_t0_is_located_from_its_mission_item(plan):
    """A release far too early: 700 m ahead at T0 (beyond any window round the planned
    position). Found from its current item, it is told to slow down."""
    keeper = keeper_for(plan, "uav1")
    state, sent = keeper.initial(), []
    for t in np.arange(0.0, 10.0):
        s = float(plan.vehicles[0].trajectory.s_at(t)) + 700.0
        state, value = keeper.step(state, telemetry(plan, t, 700.0, seq=route_seq(keeper, s)), t)
        sent += [] if value is None else [value]
    assert state.error_m == pytest.approx(-700.0, abs=2.0)
    assert (
        sent
        and sent[-1] < isa_eas(float(plan.vehicles[0].trajectory.v_at(0.0)), alt_amsl(plan)) - 3.0
    )


def test_a_vehicle_past_a_before_t0_is_kept_and_arrives_on_time(plan):
    """The closed loop when the vehicle passed A 30 s before the plan's T0 (540 m ahead): the
    keeper acts from A on (not from T0, when the vehicle is long out of any window round its
    planned position), so it arrives within 1 s of the plan; the planned speeds arrive 30 s early."""
    wind = Wind.constant(0.0, 0.0)
    assert fly_case1(plan, KeepPlannedSpeeds(), wind, early_s=30.0) < -25.0
    assert abs(fly_case1(plan, keeper_for(plan, "uav1"), wind, early_s=30.0)) <= 1.0


def test_a_vehicle_in_its_end_loiter_or_still_flying_to_a_is_left_alone(plan):
    """Only the route is kept: a vehicle first seen circling its end loiter (its item past B) is
    not driven to full speed however late the clock says it is, and the keeper stops for good;
    one still flying to A (its item A) gets nothing either, even after T0."""
    keeper = keeper_for(plan, "uav1")
    end_seq = keeper.route.seqs[-1] + 1
    t_mid = 0.5 * plan.vehicles[0].trajectory.arrival_s
    # over the path near B (so a window round the last estimate would take it for the route)
    near_b = telemetry(plan, t_mid, -1.0 * float(plan.vehicles[0].trajectory.s_at(t_mid)) + 2800.0)
    near_b = Telemetry(**{**near_b.__dict__, "mission_seq": end_seq})
    state, value = keeper.step(keeper.initial(), near_b, t_mid)
    assert value is None and state.done
    later = telemetry(plan, t_mid + 5.0, -300.0, seq=keeper.route.seqs[1])
    assert keeper.step(state, later, t_mid + 5.0)[1] is None
    to_a = telemetry(plan, 0.0, -200.0, seq=keeper.route.seqs[0])
    for t in (0.0, 5.0, 20.0):
        state, value = keeper.step(keeper.initial(), to_a, t)
        assert value is None and not state.done


def test_the_mission_item_is_remembered_when_a_sample_has_none(plan):
    """MISSION_CURRENT is slower than the position stream: a sample without it keeps the last
    item seen, so a vehicle past B stays done and one on the route is still located."""
    keeper = keeper_for(plan, "uav1")
    s0 = float(plan.vehicles[0].trajectory.s_at(0.0))
    state, _ = keeper.step(
        keeper.initial(), telemetry(plan, -5.0, 700.0, seq=route_seq(keeper, s0 + 700)), -5.0
    )
    state, value = keeper.step(state, telemetry(plan, -4.0, 700.0), -4.0)
    assert state.error_m < -600.0


def test_a_speed_item_that_just_ran_is_answered_with_the_last_command(plan):
    """MISSION_ITEM_REACHED of a waypoint followed by a DO_CHANGE_SPEED (the autopilot's demand
    just became the mission's): the keeper's last command again, at once, and the state moves
    to the next waypoint so that the next step's item check does not send it a third time.
    Nothing before any command, at a waypoint without a speed item after it, before A or at B."""
    from dataclasses import replace

    from clotho_mission.control.keeper import RouteItems

    base = keeper_for(plan, "uav1")
    # A = 3, waypoints 5, 7 and B = 9; speed items 4 (after A) and 6; none after 7
    keeper = replace(base, route=RouteItems((3, 5, 7, 9), (0.0, 500.0, 1000.0, 1500.0)),
                     speed_item_seqs=frozenset({2, 4, 6, 10}))  # fmt: skip
    state = keeper.initial()
    assert keeper.on_item_reached(state, 3) == (state, None)  # no command sent yet
    state = replace(state, seq=5, command_ms=14.5)
    # the waypoint before a speed item, or (as ArduPlane reports it) the speed item itself
    for reached, following in ((3, 5), (4, 5), (5, 7), (6, 7)):
        after, value = keeper.on_item_reached(replace(state, seq=reached), reached)
        assert value == 14.5 and after.seq == following
    for reached in (7, 8, 9, 1, 2):  # no speed item after it, B (the end), the hold, before A
        assert keeper.on_item_reached(state, reached) == (state, None)
    done = replace(state, done=True)
    assert keeper.on_item_reached(done, 5) == (done, None)
    # a step that returns a value remembers it as the command to repeat
    s, value = base.step(base.initial(), telemetry(plan, 60.0, -40.0), 60.0)
    assert value is not None and s.command_ms == value


def test_a_sample_without_wind_keeps_the_last_reported_wind_for_a_few_seconds(plan):
    """ArduPlane's WIND and its position come on separate streams: a sample with a position but
    no WIND keeps the wind floor (wind + 1 m/s) of the last WIND up to WIND_HOLD_S, then drops
    it (the floor back to the range's)."""
    from clotho_mission.control.keeper import WIND_HOLD_S

    keeper = keeper_for(plan, "uav1")
    # far ahead of schedule: the law wants its floor, which a 12 m/s wind raises to 13 m/s
    state, _ = keeper.step(keeper.initial(), telemetry(plan, 40.0, 300.0, wind_ms=12.0), 40.0)
    assert state.floor_ms == pytest.approx(13.0)
    held, _ = keeper.step(state, telemetry(plan, 42.0, 300.0), 42.0)  # 2 s later, no WIND
    assert held.floor_ms == pytest.approx(13.0)
    later = 40.0 + WIND_HOLD_S + 1.0
    gone, _ = keeper.step(held, telemetry(plan, later, 300.0), later)
    assert gone.floor_ms == pytest.approx(V_MIN)
