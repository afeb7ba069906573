"""The timed release's model: ArduPlane's pursuit of A from the hold circle, and the schedule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.flight.release_model import (
    G_MS2,
    ArrivalCurve,
    FlightState,
    Hold,
    PhaseTable,
    PursuitModel,
    arrival_curve,
    best_common_arrival,
    circle_states,
    earliest_common_arrival,
    loiter_period_s,
    retime_release,
    schedule_for,
    time_to_pass,
)

V = 20.0
#: the SITL crossing case's geometry: A at the origin, start heading east, the hold 400 m
#: upstream on the start route extended backwards, radius 120 m, clockwise (ArduPilot param3 > 0)
HOLD = Hold(-400.0, 0.0, 120.0, True, V)
A = (0.0, 0.0)


def on_circle(phase_rad: float, hold: Hold = HOLD, speed: float = V) -> FlightState:
    """An aircraft on the hold circle at ``phase_rad`` (ENU angle from the centre), tangent."""
    e = hold.east_m + hold.radius_m * math.cos(phase_rad)
    n = hold.north_m + hold.radius_m * math.sin(phase_rad)
    course = phase_rad + (-math.pi / 2 if hold.clockwise else math.pi / 2)
    return FlightState(e, n, speed * math.cos(course), speed * math.sin(course))


def scalar_pursuit(
    state: FlightState,
    target: tuple[float, float],
    model: PursuitModel,
    turn_rate0: float,
    track_from: tuple[float, float] | None = None,
) -> float:
    """An independent, plain per-step simulation of ArduPlane's L1 law at a fine step (1 ms,
    Euler), written from AP_L1_Control::update_waypoint in its own NED-style terms: pure pursuit,
    or (``track_from``) following the line from there to the target. The closest sampled
    approach to the target on the way in."""
    dt = 0.001
    e, n = state.east_m, state.north_m
    psi = math.atan2(state.vn_ms, state.ve_ms)
    v = state.speed_ms
    w = turn_rate0
    l1 = model.l1_damping * model.l1_period_s * v / math.pi  # L1 = zeta P V / pi
    k_l1 = 4 * model.l1_damping**2
    bank_max = math.radians(model.bank_max_deg)
    bank = math.atan(w * v / G_MS2)
    best = math.hypot(target[0] - e, target[1] - n)
    last_nu = 0.0
    t = 0.0
    while t < 300.0:
        if track_from is None:
            nu = math.atan2(target[1] - n, target[0] - e) - psi
        else:
            # north/east components, right-handed "turn right positive" as the autopilot has it
            ab_n, ab_e = target[1] - track_from[1], target[0] - track_from[0]
            ab_len = math.hypot(ab_n, ab_e)
            ab_n, ab_e = ab_n / ab_len, ab_e / ab_len
            air_n, air_e = n - track_from[1], e - track_from[0]
            wpa = math.hypot(air_n, air_e)
            v_n, v_e = v * math.sin(psi), v * math.cos(psi)
            if wpa > l1 and (air_n * ab_n + air_e * ab_e) / max(wpa, 1.0) < -0.7071:
                # fly to the leg's start: Nu from the inbound radial
                u_n, u_e = air_n / wpa, air_e / wpa
                nu_right = math.atan2(u_n * v_e - u_e * v_n, -(v_n * u_n + v_e * u_e))
            else:
                nu2 = math.atan2(v_n * ab_e - v_e * ab_n, v_n * ab_n + v_e * ab_e)
                xtrack = air_n * ab_e - air_e * ab_n
                nu1 = math.asin(max(-0.7071, min(0.7071, xtrack / l1)))
                nu_right = nu1 + nu2
            nu = -nu_right  # ENU: + = counter-clockwise (Nu1 + Nu2 is not wrapped)
        if track_from is None:
            nu = (nu + math.pi) % (2 * math.pi) - math.pi
        off = math.atan2(target[1] - n, target[0] - e) - psi  # bearing to the target - yaw
        off = (off + math.pi) % (2 * math.pi) - math.pi
        if (abs(nu) > 0.9 * math.pi and abs(last_nu) > 0.9 * math.pi and nu * last_nu < 0
                and abs(off) > math.radians(120.0)):  # fmt: skip
            nu = last_nu  # ArduPlane's _prevent_indecision
        last_nu = nu
        nu = max(-math.pi / 2, min(math.pi / 2, nu))
        lat_acc = k_l1 * v * v / l1 * math.sin(nu)  # ArduPlane's lateral acceleration demand
        bank_cmd = max(-bank_max, min(bank_max, math.atan(lat_acc / G_MS2)))
        bank += (bank_cmd - bank) * (dt / model.roll_tau_s)  # the roll controller's lag
        w = G_MS2 * math.tan(bank) / v  # a coordinated turn
        e += v * math.cos(psi) * dt
        n += v * math.sin(psi) * dt
        psi += w * dt
        t += dt
        d = math.hypot(target[0] - e, target[1] - n)
        if d < best:
            best = d
        elif best < v / model.max_pursuit_rate * (1 if track_from is None else 3):
            return t - dt + model.lag_s
    raise AssertionError("never reached the target")


def test_straight_in_takes_distance_over_speed_plus_the_lag():
    model = PursuitModel()
    t = time_to_pass(-300.0, 0.0, 0.0, V, A, model)
    assert t[0] == pytest.approx(300.0 / V + model.lag_s, abs=0.01)


# 262-278 deg: heading away from A, where the turn side is decided (and latched)
@pytest.mark.parametrize("phase_deg", [0, 45, 90, 135, 180, 225, 262, 266, 270, 274, 278, 315])
@pytest.mark.parametrize("track", [False, True], ids=["pursuit", "track"])
def test_model_matches_a_fine_step_simulation_at_every_phase_of_the_hold(
    phase_deg: float, track: bool
):
    # the vectorised 50 ms midpoint integration with a parabolic closest approach against a
    # 1 ms Euler simulation of the same law: within 0.1 s (2 m at 20 m/s)
    model = PursuitModel()
    state = on_circle(math.radians(phase_deg))
    loiter_rate = -V / HOLD.radius_m  # clockwise
    centre = (HOLD.east_m, HOLD.north_m) if track else None
    expected = scalar_pursuit(state, A, model, loiter_rate, centre)
    psi = math.atan2(state.vn_ms, state.ve_ms)
    got = time_to_pass(
        state.east_m, state.north_m, psi, V, A, model, turn_rate0=loiter_rate, track_from=centre
    )[0]
    assert got == pytest.approx(expected, abs=0.1)


def dubins_to_point(state: FlightState, target: tuple[float, float], radius: float) -> float:
    """Shortest time to reach a point turning at most at ``radius`` (turn towards it, then
    straight): a lower bound for any pursuit with that turn radius."""
    best = math.inf
    psi = math.atan2(state.vn_ms, state.ve_ms)
    for side in (1.0, -1.0):  # +1 counter-clockwise
        ce = state.east_m - side * radius * math.sin(psi)
        cn = state.north_m + side * radius * math.cos(psi)
        d = math.hypot(target[0] - ce, target[1] - cn)
        straight = math.sqrt(d * d - radius * radius)
        final = math.atan2(target[1] - cn, target[0] - ce) + side * math.atan2(radius, straight)
        turn = (side * (final - psi)) % (2 * math.pi)
        best = min(best, (radius * turn + straight) / state.speed_ms)
    return best


@pytest.mark.parametrize("phase_deg", range(0, 360, 30))
def test_pursuit_is_a_turn_at_most_a_few_seconds_slower_than_the_ideal(phase_deg: float):
    # a lag-free instant-roll pursuit can never beat a max-rate turn then straight line, and the
    # sine law loses little on 280-520 m to A
    model = PursuitModel(roll_tau_s=1e-3, lag_s=0.0)
    state = on_circle(math.radians(phase_deg))
    psi = math.atan2(state.vn_ms, state.ve_ms)
    t = time_to_pass(state.east_m, state.north_m, psi, V, A, model)[0]
    ideal = dubins_to_point(state, A, V / model.max_pursuit_rate)
    assert ideal - 0.1 <= t <= ideal + 3.0


def test_release_time_spread_over_the_circle_is_what_sitl_measured():
    # releasing at one moment from random phases: 17-25 s measured; the model spans that range
    model = PursuitModel()
    phases = np.radians(np.arange(0, 360, 5))
    e = HOLD.east_m + HOLD.radius_m * np.cos(phases)
    n = HOLD.north_m + HOLD.radius_m * np.sin(phases)
    t = time_to_pass(
        e, n, phases - math.pi / 2, V, A, model, -V / HOLD.radius_m, (HOLD.east_m, HOLD.north_m)
    )
    assert np.all(np.isfinite(t))
    assert 14.0 < t.min() < 18.0 and 24.0 < t.max() < 32.0


def test_circle_states_turn_with_the_observed_sense():
    state = on_circle(0.0)  # clockwise: heading south at the east point
    period = loiter_period_s(state, HOLD)
    assert period == pytest.approx(2 * math.pi * 120.0 / V)
    e, n, course, speed, rate = circle_states(state, HOLD, np.array([0.0, period / 4, period]))
    assert rate == pytest.approx(-V / 120.0) and speed == pytest.approx(V)
    assert (e[1], n[1]) == pytest.approx((-400.0, -120.0), abs=1e-6)  # a quarter turn clockwise
    assert (e[2], n[2]) == pytest.approx((e[0], n[0]), abs=1e-6)
    assert course[1] == pytest.approx(-math.pi, abs=1e-9)
    # counter-clockwise motion observed on a hold planned clockwise: the motion wins
    ccw = FlightState(state.east_m, state.north_m, 0.0, V)
    assert circle_states(ccw, HOLD, np.array([1.0]))[4] > 0


def test_roots_skip_the_jump_where_the_turn_flips_side():
    curve = ArrivalCurve(np.array([0.0, 0.1, 0.2, 0.3]), np.array([20.0, 20.1, 26.0, 26.1]), 0.1)
    assert len(curve.roots(23.0)) == 0
    assert curve.roots(20.05) == pytest.approx([0.05])


def three_vehicles() -> list[tuple[FlightState, Hold, tuple[float, float]]]:
    """Three aircraft at different phases of their own holds (and different distances to A)."""
    out = []
    for k, (phase, distance) in enumerate([(10.0, 400.0), (140.0, 350.0), (260.0, 450.0)]):
        heading = math.radians(40.0 * k)
        a = (1000.0 * k, -500.0 * k)
        hold = Hold(
            a[0] - distance * math.cos(heading), a[1] - distance * math.sin(heading), 120, True, V
        )
        out.append((on_circle(math.radians(phase), hold), hold, a))
    return out


def test_schedule_puts_every_vehicle_over_a_at_the_same_instant():
    model = PursuitModel()
    fleet = three_vehicles()
    curves = [
        arrival_curve(s, h, a, earliest_s=1.0, latest_s=90.0, model=model) for s, h, a in fleet
    ]
    t0 = earliest_common_arrival(curves)
    assert not all(len(c.roots(t0 - 0.3)) for c in curves)  # none earlier within the grid
    releases = []
    for (state, hold, a), curve in zip(fleet, curves, strict=True):
        plan = schedule_for(curve, t0)
        assert plan.arrival_s == t0 and plan.release_s >= 1.0
        # re-predict from the state the aircraft will have at its release
        e, n, course, speed, rate = circle_states(state, hold, np.array([plan.release_s]))
        t_a = time_to_pass(e, n, course, speed, a, model, rate, (hold.east_m, hold.north_m))[0]
        assert plan.release_s + t_a == pytest.approx(t0, abs=0.05)
        releases.append(plan.release_s)
    assert max(releases) - min(releases) > 1.0  # different phases: different release times


def test_a_later_common_instant_is_met_too():
    model = PursuitModel()
    fleet = three_vehicles()
    curves = [
        arrival_curve(s, h, a, earliest_s=1.0, latest_s=120.0, model=model) for s, h, a in fleet
    ]
    t0 = earliest_common_arrival(curves, not_before=95.0)
    assert t0 == 95.0
    for (state, hold, a), curve in zip(fleet, curves, strict=True):
        plan = schedule_for(curve, t0)
        e, n, course, speed, rate = circle_states(state, hold, np.array([plan.release_s]))
        t_a = time_to_pass(e, n, course, speed, a, model, rate, (hold.east_m, hold.north_m))[0]
        assert plan.release_s + t_a == pytest.approx(95.0, abs=0.05)


def test_best_common_instant_spares_the_fleet_a_turn_round():
    fleet = three_vehicles()
    curves = [arrival_curve(s, h, a, earliest_s=1.0, latest_s=150.0) for s, h, a in fleet]
    first = earliest_common_arrival(curves)
    best = best_common_arrival(curves, first, loiter_period_s(*fleet[0][:2]))

    def worst(t0: float) -> float:
        return max(abs(c.slope_at(float(c.roots(t0)[0]))) for c in curves)

    assert first <= best <= first + loiter_period_s(*fleet[0][:2]) + 0.2
    assert worst(best) <= worst(first)


def test_a_fresh_position_is_retimed_to_the_same_passage_of_a():
    # the schedule predicted from one observation; 20 s later the aircraft is 3 s (of circle)
    # behind that prediction: the re-timed release still passes A at T0
    state = on_circle(0.0)
    curve = arrival_curve(state, HOLD, A, earliest_s=0.0, latest_s=80.0)
    table = PhaseTable.from_curve(state, HOLD, curve)
    t0 = float(curve.arrival_s[400])  # the release planned at 40 s
    e, n, course, _, _ = circle_states(state, HOLD, np.array([17.0]))
    late = FlightState(float(e[0]), float(n[0]), V * math.cos(course[0]), V * math.sin(course[0]))
    r = retime_release(table, late, HOLD, t0 - 20.0, 20.0, window_s=30.0)
    assert r is not None
    e, n, course, speed, rate = circle_states(late, HOLD, np.array([r]))
    t_a = time_to_pass(e, n, course, speed, A, PursuitModel(), rate, (HOLD.east_m, HOLD.north_m))
    assert 20.0 + r + float(t_a[0]) == pytest.approx(t0, abs=0.1)
    # the table is the direct prediction at any point of the circle
    assert float(table.time_to_a(np.array([0.0]))[0]) == pytest.approx(
        float(curve.arrival_s[0] - curve.release_s[0]), abs=1e-9
    )


def test_no_common_instant_beyond_the_horizon_is_an_error():
    fleet = three_vehicles()
    curves = [arrival_curve(s, h, a, earliest_s=1.0, latest_s=10.0) for s, h, a in fleet]
    with pytest.raises(ValueError, match="prediction horizon"):
        earliest_common_arrival(curves, not_before=500.0)


def test_of_several_releases_for_one_instant_the_least_sensitive_is_scheduled():
    """Where the arrival curve folds back, one instant over A is made by several releases: the
    one a release-time error moves least is taken (the first was, whatever its slope: in SITL two
    of ten aircraft in 10 m/s passed A 10-11 s late)."""
    step = 0.01
    release = np.arange(0.0, 10.0 + step / 2, step)
    arrival = np.where(
        release <= 2.0, 20.0 + 3.0 * release,
        np.where(release <= 4.0, 26.0 - 2.0 * (release - 2.0), 22.0 + (release - 4.0)),
    )  # fmt: skip
    curve = ArrivalCurve(release, arrival, step)
    assert np.allclose(curve.roots(24.0), [4.0 / 3.0, 3.0, 6.0], atol=0.02)
    assert curve.gentlest_root(24.0) == pytest.approx(6.0, abs=0.02)
    plan = schedule_for(curve, 24.0, offset=100.0)
    assert plan.release_s == pytest.approx(106.0, abs=0.02) and plan.arrival_s == 124.0
    assert plan.slope == pytest.approx(1.0, abs=0.01)
    assert curve.gentlest_root(40.0) is None
    with pytest.raises(ValueError, match="no release"):
        schedule_for(curve, 40.0)


def test_a_release_next_to_a_flip_is_not_scheduled_when_a_safer_one_makes_the_instant():
    """Two releases make A at 30 s: one at slope 1 but 0.3 s before the turn flips side (a
    release 0.3 s late passes A a whole turn, 60 s, later), one at slope 1.5 far from any flip.
    Judged by the slope at the release alone the first is gentler; with release-time errors up
    to 0.5 s the second is (simulated corridor in 10 m/s: a release chosen next to a flip passed
    A 25.5 s late)."""
    step = 0.05
    release = np.arange(0.0, 20.0 + step / 2, step)
    arrival = np.where(
        release < 5.3, 25.0 + release,  # 30 at 5.0, then the flip at 5.3
        np.where(release < 10.0, 90.0 + (release - 5.3), 60.0 + 1.5 * (release - 10.0) - 37.5),
    )  # fmt: skip
    curve = ArrivalCurve(release, arrival, step)
    roots = curve.roots(30.0)
    assert np.any(np.abs(roots - 5.0) < 0.03) and np.any(np.abs(roots - 15.0) < 0.03)
    assert curve.gentlest_root(30.0) == pytest.approx(5.0, abs=0.03)  # the slope alone
    assert curve.sensitivity_at(5.0, 0.5) > 50.0  # the flip within reach
    assert curve.sensitivity_at(15.0, 0.5) == pytest.approx(1.5, abs=0.01)
    assert curve.gentlest_root(30.0, within_s=0.5) == pytest.approx(15.0, abs=0.03)
    plan = schedule_for(curve, 30.0, within_s=0.5)
    assert plan.release_s == pytest.approx(15.0, abs=0.03) and plan.slope == pytest.approx(1.5, abs=0.01)
    # the common instant: the one whose worst release is safest
    other = ArrivalCurve(release, 10.0 + release, step)  # any instant in 10..30, slope 1
    assert best_common_arrival([curve, other], 29.0, 1.5, step_s=0.05, within_s=0.5) == pytest.approx(
        29.0, abs=0.06
    )
