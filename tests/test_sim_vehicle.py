"""The simulated fixed-wing vehicle against facts that do not come from it: coordinated-turn
kinematics, wind triangles, the airframe's acceleration limits, ArduPlane's waypoint rules and
what ArduPlane SITL did with micro-legs (shared/reference/autopilot-sitl.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    Home,
    MissionItem,
    deg_to_e7,
)
from clotho_mission.scenario.model import Origin
from clotho_mission.sim import vehicle as V
from clotho_mission.sim.airframe import G_MS2, Airframe
from clotho_mission.sim.executor import compile_missions
from clotho_mission.sim.wind import Wind, WindBand

ORIGIN = Origin(41.1155, 14.1781, 50.0)
FRAME = EnuFrame(ORIGIN)
AIRFRAME = Airframe()


class Mission:
    """Builds a mission from ENU positions (home is item 0, at the origin)."""

    def __init__(self) -> None:
        self.items: list[MissionItem] = [
            Home(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m).as_item()
        ]

    def _pos(self, east: float, north: float) -> tuple[int, int]:
        lat, lon, _ = FRAME.to_geodetic(east, north, 0.0)
        return deg_to_e7(float(lat)), deg_to_e7(float(lon))

    def wp(self, east: float, north: float, accept_m: float = 0.0, alt: float = 100.0) -> int:
        x, y = self._pos(east, north)
        seq = len(self.items)
        self.items.append(
            MissionItem(
                seq, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_WAYPOINT, param2=accept_m, x=x, y=y, z=alt
            )
        )
        return seq

    def speed(self, tas: float) -> int:
        seq = len(self.items)
        self.items.append(
            MissionItem(
                seq, FRAME_MISSION, CMD_DO_CHANGE_SPEED, param1=0.0, param2=tas, param3=-1.0
            )
        )
        return seq

    def loiter(self, east: float, north: float, radius: float, alt: float = 100.0) -> int:
        x, y = self._pos(east, north)
        seq = len(self.items)
        self.items.append(
            MissionItem(
                seq, FRAME_GLOBAL_RELATIVE_ALT, CMD_NAV_LOITER_UNLIM, param3=radius, x=x, y=y, z=alt
            )
        )
        return seq

    def rtl(self) -> int:
        seq = len(self.items)
        self.items.append(MissionItem(seq, FRAME_MISSION, CMD_NAV_RETURN_TO_LAUNCH))
        return seq


CALM = Wind()


def fly(mission, state, seconds, airframe=AIRFRAME, wind=CALM, rng=None, each=None):
    cm = compile_missions([mission.items], FRAME)
    rows = []
    for _ in range(int(round(seconds / airframe.dt_s))):
        state = V.step(state, cm, airframe, wind, rng)
        rows.append(
            (state.t_s, state.east_m[0], state.north_m[0], state.psi_rad[0], state.tas_ms[0],
             state.roll_rad[0], state.item[0])
        )  # fmt: skip
        if each is not None:
            state = each(state, cm)
    return state, np.array(rows)


def unwrap_turned(psi):
    return np.abs(np.unwrap(psi)[-1] - np.unwrap(psi)[0])


@pytest.mark.parametrize(("tas", "radius"), [(18.0, 150.0), (25.0, 320.0)])
def test_steady_loiter_has_the_radius_and_period_of_a_coordinated_turn(tas, radius):
    m = Mission()
    seq = m.loiter(0.0, 0.0, radius)
    start = V.initial_state(
        1, east_m=radius + 100, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=tas, item=seq
    )
    _, rows = fly(m, start, 400.0)
    steady = rows[rows[:, 0] > 250.0]
    r = np.hypot(steady[:, 1], steady[:, 2])
    assert np.max(np.abs(r - radius)) < 0.01 * radius
    # bank of a coordinated turn: tan(phi) = v^2 / (g r)
    phi = math.atan(tas * tas / (G_MS2 * radius))
    assert np.mean(np.abs(steady[:, 5])) == pytest.approx(phi, rel=0.01)
    # one revolution takes 2 pi r / v
    turned = unwrap_turned(steady[:, 3])
    period = (steady[-1, 0] - steady[0, 0]) * 2 * math.pi / turned
    assert period == pytest.approx(2 * math.pi * radius / tas, rel=0.01)
    # clockwise for a positive radius (ENU heading decreases)
    assert np.unwrap(steady[:, 3])[-1] < np.unwrap(steady[:, 3])[0]


@pytest.mark.parametrize("home_amsl_m", [50.0, 1500.0])
def test_a_loiter_is_circled_at_arduplanes_altitude_scaled_radius(home_amsl_m):
    """Where the missions' speeds are EAS, the loiter is circled at the radius times EAS2TAS^2
    (AP_L1_Control::loiter_radius with NAVL1_LIM_BANK 0): 320 m at 150 m AMSL is 324.6 m, at
    1600 m 374.2 m (ISA densities: 1.2075 and 1.0476 kg/m^3 against 1.225 at sea level)."""
    from clotho_mission.mission.airspeed import eas_to_tas

    m = Mission()
    seq = m.loiter(0.0, 0.0, 320.0)
    start = V.initial_state(
        1, east_m=420.0, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=20.0, item=seq
    )
    cm = compile_missions([m.items], FRAME)
    state = start
    rows = []
    for _ in range(int(round(400.0 / AIRFRAME.dt_s))):
        state = V.step(
            state, cm, AIRFRAME, CALM, None, lambda v, up: eas_to_tas(v, home_amsl_m + up)
        )
        rows.append((state.t_s, state.east_m[0], state.north_m[0]))
    steady = np.array(rows)[np.array(rows)[:, 0] > 250.0]
    want = 320.0 * 1.225 / {50.0: 1.2075, 1500.0: 1.0476}[home_amsl_m]
    assert np.mean(np.hypot(steady[:, 1], steady[:, 2])) == pytest.approx(want, abs=1.0)


def test_the_loiter_radius_follows_navl1_lim_bank():
    """ArduPlane's three cases (AP_L1_Control.cpp loiter_radius), worked by hand: 0 scales the
    radius; a bank limit whose sea-level radius is below the commanded one keeps the larger of
    that scaled and the commanded; one above it falls back to the plain scaling."""
    from clotho_mission.mission.loiter_radius import arduplane_loiter_radius_m as radius

    k = 1.1  # EAS2TAS
    assert radius(100.0, k) == pytest.approx(121.0)
    # 20 m/s at 45 deg: r0 = 400 / 9.80665 = 40.79 m; scaled 49.35 < 100 -> 100
    assert radius(100.0, k, 45.0, 20.0) == pytest.approx(100.0)
    # 20 m/s at 10 deg: r0 = 231.3 m > 100 -> 121
    assert radius(100.0, k, 10.0, 20.0) == pytest.approx(121.0)
    # 30 m/s at 45 deg: r0 = 91.77, scaled 111.0 > 100 -> 111.0
    assert radius(100.0, k, 45.0, 30.0) == pytest.approx(900.0 / 9.80665 * 1.21)
    np.testing.assert_allclose(radius(np.array([80.0, -80.0]), 1.0), [80.0, 80.0])


def test_negative_loiter_radius_circles_counter_clockwise():
    m = Mission()
    seq = m.loiter(0.0, 0.0, -150.0)
    start = V.initial_state(
        1, east_m=250, north_m=0, up_m=100, psi_rad=-math.pi / 2, tas_ms=18, item=seq
    )
    _, rows = fly(m, start, 300.0)
    steady = rows[rows[:, 0] > 200.0]
    assert np.unwrap(steady[:, 3])[-1] > np.unwrap(steady[:, 3])[0] + math.pi
    assert np.max(np.abs(np.hypot(steady[:, 1], steady[:, 2]) - 150.0)) < 2.0


def test_a_loiter_tighter_than_the_roll_limit_allows_is_flown_at_the_roll_limit():
    frame = Airframe(roll_limit_deg=30.0)
    tas = 20.0
    r_min = tas * tas / (G_MS2 * math.tan(math.radians(30.0)))  # 70.6 m
    m = Mission()
    seq = m.loiter(0.0, 0.0, 30.0)
    start = V.initial_state(
        1, east_m=200, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=tas, item=seq
    )
    _, rows = fly(m, start, 300.0, airframe=frame)
    assert np.max(np.abs(rows[:, 5])) <= math.radians(30.0) + 1e-9
    steady = rows[rows[:, 0] > 200.0]
    turned = unwrap_turned(steady[:, 3])
    rate = turned / (steady[-1, 0] - steady[0, 0])
    # the heading rate of a coordinated turn at the roll limit, g tan(phi) / v (never more)
    assert rate <= G_MS2 * math.tan(math.radians(30.0)) / tas * 1.001
    assert rate == pytest.approx(tas / r_min, rel=0.02)


@pytest.mark.parametrize("wind_from", [0.0, 90.0, 200.0])
def test_straight_leg_into_the_wind_flies_at_tas_minus_wind(wind_from):
    tas, w = 20.0, 7.0
    a = math.radians(wind_from)  # fly towards where the wind comes from
    far = 20000.0
    m = Mission()
    seq = m.wp(far * math.sin(a), far * math.cos(a))
    psi = math.pi / 2 - a
    start = V.initial_state(1, east_m=0, north_m=0, up_m=100, psi_rad=psi, tas_ms=tas, item=seq)
    _, rows = fly(m, start, 120.0, wind=Wind.constant(w, wind_from))
    late = rows[rows[:, 0] > 60.0]
    gs = np.hypot(np.diff(late[:, 1]), np.diff(late[:, 2])) / np.diff(late[:, 0])
    assert np.mean(gs) == pytest.approx(tas - w, abs=0.01)


def test_crosswind_leg_is_held_with_the_crab_angle_of_the_wind_triangle():
    tas, w = 20.0, 8.0
    m = Mission()
    seq = m.wp(0.0, 30000.0)  # due north, wind from the west
    start = V.initial_state(
        1, east_m=0, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=tas, item=seq
    )
    _, rows = fly(m, start, 200.0, wind=Wind.constant(w, 270.0))
    late = rows[rows[:, 0] > 120.0]
    assert np.max(np.abs(late[:, 1])) < 0.5  # on the line (east = 0)
    gs = np.diff(late[:, 2]) / np.diff(late[:, 0])
    assert np.mean(gs) == pytest.approx(math.sqrt(tas * tas - w * w), abs=0.02)
    crab = math.degrees(math.pi / 2 - np.mean(late[:, 3]))  # heading left of north, into the wind
    assert crab == pytest.approx(-math.degrees(math.asin(w / tas)), abs=0.1)


def test_wind_bands_apply_by_altitude():
    wind = Wind((WindBand(5.0, 270.0, below_m=150.0), WindBand(9.0, 0.0)))
    e, n = wind.mean_at(np.array([100.0, 200.0]))
    assert e[0] == pytest.approx(5.0) and n[0] == pytest.approx(0.0, abs=1e-12)
    assert e[1] == pytest.approx(0.0, abs=1e-12) and n[1] == pytest.approx(-9.0)


def _commanded_step(frame, start, command, seconds):
    m = Mission()
    seq = m.wp(0.0, 50000.0)
    state = V.initial_state(
        1, east_m=0, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=start, item=seq
    )
    state = V.command_airspeed(state, frame, command)
    _, rows = fly(m, state, seconds, airframe=frame)
    return rows


def test_airspeed_follows_a_command_within_the_airframe_acceleration_limits():
    """TECS's rate limits from the source (up 0.5 TECS_CLMB_MAX g / TAS, down 0.9 TECS_SINK_MIN
    g / TAS_cruise below cruise, plane.parm's 5 and 2 m/s), computed here by hand: the airspeed
    never moves faster than the limit at the slowest speed it flew, nothing moves before the link
    latency, and the distance a change loses against a step at the command is the latency plus
    the lead the missions issue their items by (mission.speed_lead.lead_s: the response's delay
    plus its ramp's centroid), within 1.5 m (0.1 s at 16 m/s: the lead's rates are taken on the
    ramp, TECS's, as here, at the airspeed, which lags it)."""
    from clotho_mission.mission.speed_lead import lead_s

    frame = Airframe(command_delay_s=0.3)
    for v0, v1, seconds in ((16.0, 24.0, 30.0), (22.0, 16.0, 40.0)):
        rows = _commanded_step(frame, v0, v1, seconds)
        rate = np.diff(rows[:, 4]) / frame.dt_s
        if v1 > v0:
            assert np.all(rate >= -1e-12)
            assert np.all(rate <= 0.5 * 5.0 * 9.80665 / v0 + 1e-9)
        else:
            assert np.all(rate <= 1e-12)
            assert np.all(rate >= -0.9 * 2.0 * 9.80665 / 22.0 - 1e-9)
        assert rows[rows[:, 0] <= 0.3 - 1e-9, 4] == pytest.approx(v0)
        assert rows[-1, 4] == pytest.approx(v1, abs=1e-3)
        t = np.concatenate([[0.0], rows[:, 0]])
        tas = np.concatenate([[v0], rows[:, 4]])
        lost_m = np.trapezoid(v1 - tas, t)
        expected_m = (0.3 + lead_s(frame.speed_response, v0, v1)) * (v1 - v0)
        assert lost_m == pytest.approx(expected_m, abs=1.5)


def test_a_keeper_resent_after_each_item_is_flown_as_tecs_flies_it():
    """A time keeper holding 12 m/s re-sends its command 0.5 s after each of a mission's items
    (every 2 s, 14 .. 21.5 m/s): ArduPlane's closed speed loop (mission/tecs_loop.py, within 0.8 s
    of SITL) keeps slowing (13.1 m/s after 18 s). The simulated vehicle must fly the same distance
    within 5 m over those 20 s; its former delay model (each blip up, with its shorter delay,
    superseding the slow-down still pending) sped up to 21.5 m/s and flew 60 m farther."""
    from clotho_mission.mission.airspeed import eas_to_tas_factor
    from clotho_mission.mission.tecs_loop import fly_speed_schedule

    e2t = eas_to_tas_factor(150.0)
    sched = [(0.0, 18.0), (2.0, 12.0)]
    for k in range(6):
        sched += [(4.0 + 2 * k, 14.0 + 1.5 * k), (4.5 + 2 * k, 12.0)]
    t, tas_loop, _ = fly_speed_schedule([(a, v / e2t) for a, v in sched], 20.0, 150.0)
    frame = Airframe(command_delay_s=0.0)
    m = Mission()
    seq = m.wp(0.0, 50000.0)
    state = V.initial_state(
        1, east_m=0, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=18.0, item=seq
    )
    cm = compile_missions([m.items], FRAME)
    north, k = [], 0
    for _ in range(int(round(20.0 / frame.dt_s))):
        while k + 1 < len(sched) and sched[k + 1][0] <= state.t_s + 1e-9:
            k += 1
            state = V.command_airspeed(state, frame, sched[k][1])
        state = V.step(state, cm, frame, CALM, None)
        north.append(state.north_m[0])
    flown_loop = np.trapezoid(tas_loop, t)
    assert north[-1] == pytest.approx(flown_loop, abs=5.0)


@pytest.mark.parametrize(
    ("v0", "v1"),
    [(18.0, 24.0), (24.0, 14.0), (14.0, 22.0), (22.0, 18.0), (25.0, 14.0), (14.0, 25.0)],
)
def test_a_speed_step_keeps_the_closed_tecs_loops_distance(v0, v1):
    """The simulated vehicle against ArduPlane's closed speed loop (TECS and the pitch controller
    ported from the source on SIM_Plane's airframe, mission/tecs_loop.py, which reaches SITL's
    measured speeds within 0.8 s): over 40 s after a DO_CHANGE_SPEED item the along-track
    distance stays within 10 m (half the bundled cases' safety distance) of the loop's, in
    still air at 150 m AMSL. The old constant-rate response (+1.2 / -0.5 m/s^2, 1.5 s lag, no
    delay) was 3.9-35.6 m off (25-36 m on the slow-downs to 14 m/s)."""
    from clotho_mission.mission.airspeed import eas_to_tas_factor
    from clotho_mission.mission.tecs_loop import fly_speed_schedule

    e2t = eas_to_tas_factor(150.0)
    t, tas, _ = fly_speed_schedule([(0.0, v0 / e2t), (10.0, v1 / e2t)], 50.0, 150.0)
    s_loop = np.concatenate([[0.0], np.cumsum(0.5 * (tas[1:] + tas[:-1]) * np.diff(t))])
    m = Mission()
    m.speed(v1)
    m.wp(0.0, 50000.0)
    state = V.initial_state(
        1, east_m=0, north_m=float(np.interp(10.0, t, s_loop)), up_m=100, psi_rad=math.pi / 2,
        tas_ms=v0, item=1, t_s=10.0,
    )  # fmt: skip
    _, rows = fly(m, state, 40.0)
    after = (t >= 10.0) & (t <= rows[-1, 0])
    s_sim = np.interp(t[after], rows[:, 0], rows[:, 2])
    assert np.max(np.abs(s_sim - s_loop[after])) <= 10.0


def test_commands_outside_the_airspeed_range_are_ignored_as_arduplane_does():
    frame = Airframe(airspeed_min_ms=10.0, airspeed_max_ms=25.0)
    rows = _commanded_step(frame, 18.0, 27.0, 10.0)
    assert np.allclose(rows[:, 4], 18.0)


def test_mission_speed_items_set_the_demand():
    m = Mission()
    first = m.speed(22.0)
    m.wp(0.0, 50000.0)
    state = V.initial_state(
        1, east_m=0, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=18.0, item=first
    )
    _, rows = fly(m, state, 30.0)
    assert rows[-1, 4] == pytest.approx(22.0, abs=0.05)


def test_waypoints_with_sane_spacing_are_flown_in_order_none_skipped():
    m = Mission()
    # a zig-zag of 12 waypoints 300 m apart with 60 deg turns, each with a speed item after it
    pts = []
    e = n = 0.0
    for i in range(12):
        e += 300.0 * math.cos(math.radians(60 if i % 2 else 120))
        n += 300.0 * math.sin(math.radians(60 if i % 2 else 120))
        pts.append((e, n))
    seqs = []
    for i, (e, n) in enumerate(pts):
        seqs.append(m.wp(e, n, accept_m=10.0))
        m.speed(18.0 + (i % 3))
    end = m.loiter(pts[-1][0] + 400, pts[-1][1], 150.0)
    state = V.initial_state(
        1, east_m=0, north_m=-100, up_m=100, psi_rad=math.pi / 2, tas_ms=18, item=seqs[0]
    )
    closest = {s: math.inf for s in seqs}

    def watch(st, cm):
        for k, (e, n) in zip(seqs, pts):
            closest[k] = min(closest[k], math.hypot(st.east_m[0] - e, st.north_m[0] - n))
        return st

    _, rows = fly(m, state, 300.0, each=watch)
    items = rows[:, 6].astype(int)
    assert np.all(np.diff(items) >= 0) and np.all(np.diff(items) <= 1)  # one item per tick at most
    assert set(range(seqs[0], end + 1)) <= set(items.tolist())  # every item was current
    assert items[-1] == end
    # each waypoint passed near it: L1 cuts a 60 deg corner by ~ L1 (1 - cos 30) / 2 -> tens of m
    assert max(closest.values()) < 40.0


def test_micro_legs_outrun_the_executor_and_loop_as_arduplane_sitl_did():
    """SITL: ~25 waypoints 1.5-2 m apart, each with a DO_CHANGE_SPEED, at 20 m/s: the aircraft
    advanced one item per tick, got ahead of its mission and flew a 360-degree loop back."""
    m = Mission()
    first = m.wp(0.0, 500.0, accept_m=1.0)
    rng = np.random.default_rng(3)
    n = 500.0
    for _ in range(25):
        n += float(rng.uniform(1.5, 2.0))
        m.wp(0.0, n, accept_m=1.0)
        m.speed(20.0)
    m.wp(0.0, n + 1500.0, accept_m=1.0)
    state = V.initial_state(
        1, east_m=0, north_m=0, up_m=100, psi_rad=math.pi / 2, tas_ms=20.0, item=first
    )
    _, rows = fly(m, state, 90.0)
    assert unwrap_turned(rows[:, 3]) > 1.8 * math.pi  # a full loop
    assert np.max(np.abs(rows[:, 1])) > 40.0  # far off the straight path
    # the same legs 40 m apart are flown straight
    m2 = Mission()
    first = m2.wp(0.0, 500.0, accept_m=1.0)
    for k in range(1, 26):
        m2.wp(0.0, 500.0 + 40.0 * k, accept_m=1.0)
        m2.speed(20.0)
    m2.wp(0.0, 500.0 + 40.0 * 26 + 1500.0, accept_m=1.0)
    _, rows2 = fly(m2, state, 90.0)
    assert np.max(np.abs(rows2[:, 1])) < 0.5


def test_release_from_the_hold_flies_the_line_from_the_hold_centre_to_a():
    m = Mission()
    hold = m.loiter(0.0, -1000.0, 200.0)
    a = m.wp(0.0, 0.0, accept_m=5.0)
    m.wp(0.0, 3000.0, accept_m=5.0)
    state = V.initial_state(
        1, east_m=200, north_m=-1000, up_m=100, psi_rad=-math.pi / 2, tas_ms=18, item=hold
    )
    cm = compile_missions([m.items], FRAME)
    for _ in range(int(120 / AIRFRAME.dt_s)):
        state = V.step(state, cm, AIRFRAME, Wind())
    assert state.item[0] == hold
    state = V.set_current(state, cm, a)
    assert state.prev_e_m[0] == pytest.approx(0.0, abs=0.01)
    assert state.prev_n_m[0] == pytest.approx(-1000.0, abs=0.01)
    _, rows = fly(m, state, 150.0)
    on_a = rows[rows[:, 6] > a]
    assert len(on_a) > 0  # A was passed
    # after A, on the route line
    assert np.max(np.abs(on_a[on_a[:, 0] > on_a[0, 0] + 30.0, 1])) < 2.0


def test_rtl_and_the_end_of_the_mission_circle_home():
    """Two missions flown as two runs of one vectorised step: one ends in NAV_RETURN_TO_LAUNCH,
    the other just ends (Plane switches to RTL); both circle home at WP_LOITER_RAD."""
    missions = []
    for with_rtl in (True, False):
        m = Mission()
        m.wp(500.0, 500.0, accept_m=10.0)
        if with_rtl:
            m.rtl()
        missions.append(m.items)
    cm = compile_missions(missions, FRAME)
    state = V.initial_state(2, east_m=0, north_m=0, up_m=100, psi_rad=math.pi / 4, tas_ms=18, item=1,
                            mission=[0, 1])  # fmt: skip
    radii = []
    for k in range(int(400 / AIRFRAME.dt_s)):
        state = V.step(state, cm, AIRFRAME, Wind())
        if k * AIRFRAME.dt_s > 300.0:
            radii.append(np.hypot(state.east_m, state.north_m))
    assert np.max(np.abs(np.array(radii) - AIRFRAME.loiter_radius_m)) < 3.0
    assert state.item.tolist() == [2, 2]


def test_runs_are_independent_and_a_seed_replays_bit_for_bit():
    m = Mission()
    seq = m.loiter(0.0, 0.0, 200.0)
    cm = compile_missions([m.items], FRAME)
    wind = Wind((WindBand(6.0, 250.0),), gust_sigma_ms=1.5, gust_tau_s=4.0)
    starts = dict(east_m=[300.0, 0.0, -400.0], north_m=[0.0, 300.0, 50.0], up_m=100.0,
                  psi_rad=[1.0, 0.0, -2.0], tas_ms=[17.0, 19.0, 21.0], item=seq)  # fmt: skip

    def run(seed, runs=3, **override):
        args = {**starts, **override}
        st = V.initial_state(runs, **args)
        rng = np.random.default_rng(seed)
        for _ in range(600):
            st = V.step(st, cm, AIRFRAME, wind, rng)
        return st

    a, b, c = run(7), run(7), run(8)
    assert np.array_equal(a.east_m, b.east_m) and np.array_equal(a.north_m, b.north_m)
    assert not np.array_equal(a.east_m, c.east_m)
    # without gusts each run of a vectorised step equals the same run flown alone
    calm = Wind((WindBand(6.0, 250.0),))
    st = V.initial_state(3, **starts)
    alone = V.initial_state(
        1, **{k: (v[1] if isinstance(v, list) else v) for k, v in starts.items()}
    )
    for _ in range(600):
        st = V.step(st, cm, AIRFRAME, calm)
        alone = V.step(alone, cm, AIRFRAME, calm)
    assert st.east_m[1] == pytest.approx(alone.east_m[0], abs=1e-9)
    assert st.north_m[1] == pytest.approx(alone.north_m[0], abs=1e-9)


def test_a_run_in_from_a_higher_hold_glides_to_the_route_altitude_at_a():
    """ArduPlane's glide slope: released from a hold at 160 m into A at 100 m, the altitude
    target moves in proportion to the progress along the leg, so the aircraft is at 130 m
    halfway and at 100 m only at A (the whole-flight check's run-in assumes the same:
    safety.occupancy.runin_phase). The climb rate never binds here (60 m over 1000 m)."""
    m = Mission()
    hold = m.loiter(0.0, -1000.0, 200.0, alt=160.0)
    a = m.wp(0.0, 0.0, accept_m=5.0, alt=100.0)
    m.wp(0.0, 3000.0, accept_m=5.0, alt=100.0)
    state = V.initial_state(
        1, east_m=200, north_m=-1000, up_m=160, psi_rad=-math.pi / 2, tas_ms=18, item=hold
    )
    cm = compile_missions([m.items], FRAME)
    for _ in range(int(90 / AIRFRAME.dt_s)):
        state = V.step(state, cm, AIRFRAME, Wind())
    assert state.up_m[0] == pytest.approx(160.0, abs=0.5)
    state = V.set_current(state, cm, a)
    rows = []
    for _ in range(int(120 / AIRFRAME.dt_s)):
        state = V.step(state, cm, AIRFRAME, Wind())
        rows.append((state.east_m[0], state.north_m[0], state.up_m[0]))
    east, north, up = np.array(rows).T
    on_line = (np.abs(east) < 5.0) & (north > -900.0) & (north < 0.0)
    assert on_line.sum() > 50
    # the proportion of the way from the centre (north -1000) to A
    expected = 160.0 + (100.0 - 160.0) * (north + 1000.0) / 1000.0
    assert np.max(np.abs(up[on_line] - expected[on_line])) < 2.0
    assert np.all(np.abs(up[north > 50.0] - 100.0) < 1.0)
