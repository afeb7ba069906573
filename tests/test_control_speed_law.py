"""The time-keeping speed law on its own, in a loop with a plant written here (a point moving
along its path at TAS minus a headwind, the airspeed following the command with a lag and the
airframe's acceleration limits): behind speeds up, ahead slows down, the command never leaves the
airspeed range, saturation does not wind up, the rate limit holds, the link is not flooded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.control import speed_law as law

TAS_MIN, TAS_MAX = 12.0, 25.0


def params(**kw):
    return law.SpeedLawParams(TAS_MIN, TAS_MAX, **kw)


def run_loop(
    p,
    seconds,
    *,
    s0=0.0,
    v_plan=18.0,
    headwind=lambda t: 0.0,
    ref_jump=None,
    tas0=18.0,
    period=0.5,
    noise=0.0,
    seed=1,
):
    """Plant: s' = tas - w(t); the last command sent is ramped at +1.2/-0.5 m/s^2 and tas
    follows the ramp with a 1.5 s lag. The reference moves at v_plan. Returns per-update rows."""
    rng = np.random.default_rng(seed)
    st = law.SpeedLawState.initial()
    s, tas, cmd, ramp = s0, tas0, tas0, tas0
    dt = 0.05
    rows = []
    t = 0.0
    next_update = 0.0
    offset = 0.0
    while t < seconds:
        if ref_jump is not None and t >= ref_jump[0] and offset == 0.0:
            offset = ref_jump[1]
        if t + 1e-9 >= next_update:
            next_update += period
            g = tas - headwind(t) + noise * rng.standard_normal()
            out = law.step(
                p, st, law.Measurement(s, g, tas), law.Reference(v_plan * t + offset, v_plan), t
            )
            st = out.state
            sent = float(out.send_ms[0])
            if math.isfinite(sent):
                cmd = sent
            rows.append((t, float(out.error_m[0]), float(st.command_ms[0]), sent, tas, s))
        ramp = min(max(cmd, ramp - 0.5 * dt), ramp + 1.2 * dt)  # the autopilot's demand ramp
        tas += (ramp - tas) * (1 - math.exp(-dt / 1.5))  # and the airframe's lag behind it
        tas = min(max(tas, 0.0), 40.0)
        s += (tas - headwind(t)) * dt
        t += dt
    return np.array(rows)


def test_a_vehicle_behind_schedule_speeds_up_and_catches_up():
    rows = run_loop(params(), 160.0, s0=-40.0)
    assert rows[0, 1] == pytest.approx(40.0)
    early = rows[(rows[:, 0] > 0.0) & (rows[:, 0] <= 5.0)]
    assert np.all(np.diff(early[:, 2]) > 0) and np.all(early[:, 2] > 18.0)  # rising from the start
    assert np.max(rows[:, 2]) > 19.0
    # within 1 s of the schedule (18 m) after 30 s, within 1 m after 150 s, never overshooting
    # by more than a fifth of the initial error
    assert np.max(np.abs(rows[rows[:, 0] > 30.0, 1])) < 18.0
    assert np.max(np.abs(rows[rows[:, 0] > 150.0, 1])) < 1.0
    assert np.min(rows[:, 1]) > -8.0


def test_a_vehicle_ahead_of_schedule_slows_down():
    rows = run_loop(params(), 160.0, s0=40.0)
    early = rows[(rows[:, 0] > 0.0) & (rows[:, 0] <= 5.0)]
    assert np.all(np.diff(early[:, 2]) < 0) and np.all(early[:, 2] < 18.0)
    assert np.min(rows[:, 2]) < 17.0
    assert np.max(np.abs(rows[rows[:, 0] > 30.0, 1])) < 18.0
    assert np.max(np.abs(rows[rows[:, 0] > 150.0, 1])) < 1.0
    assert np.max(rows[:, 1]) < 8.0


def test_a_steady_headwind_is_taken_out_by_the_feed_forward():
    # 5 m/s of headwind: the plan's 18 m/s ground speed needs 23 m/s of airspeed
    rows = run_loop(params(), 200.0, headwind=lambda t: 5.0)
    late = rows[rows[:, 0] > 100.0]
    assert np.max(np.abs(late[:, 1])) < 0.5
    assert np.mean(late[:, 4]) == pytest.approx(23.0, abs=0.1)


def test_saturation_holds_the_range_and_does_not_wind_up():
    """A headwind the range cannot beat for two minutes (the error grows to ~160 m), then the
    schedule jumps so that the vehicle is ahead: the command leaves the maximum at once."""
    wind = lambda t: 9.0 if t < 120.0 else 0.0  # noqa: E731  needs 27 m/s > 25
    rows = run_loop(params(), 200.0, headwind=wind, ref_jump=(120.0, -400.0))
    before = rows[rows[:, 0] < 120.0]
    assert before[-1, 1] > 100.0  # far behind, still growing
    assert np.max(rows[:, 2]) <= TAS_MAX + 1e-12 and np.min(rows[:, 2]) >= TAS_MIN - 1e-12
    sent = rows[np.isfinite(rows[:, 3]), 3]
    assert np.max(sent) <= TAS_MAX + 1e-12 and np.min(sent) >= TAS_MIN - 1e-12
    after = rows[rows[:, 0] >= 120.0]
    # with a wound-up integral (2 min x 100+ m) the command would stay at the maximum for
    # minutes; clamped, it falls at the airframe's -0.5 m/s^2 from the first update
    assert after[4, 2] < TAS_MAX - 0.5
    assert after[20, 2] < TAS_MAX - 4.0
    # and the integral stayed bounded while saturated (the law sits at the limit, not past it)
    st = law.SpeedLawState.initial()
    p = params()
    for k in range(240):
        out = law.step(
            p, st, law.Measurement(0.0, 16.0, 25.0), law.Reference(200.0 + k, 18.0), 0.5 * k
        )
        st = out.state
    assert abs(p.ki_per_s2 * float(st.integral_ms[0])) < 1.0


def test_the_command_never_leaves_the_range_for_any_input():
    rng = np.random.default_rng(5)
    p = params()
    st = law.SpeedLawState.initial(64)
    for k in range(400):
        meas = law.Measurement(
            rng.normal(0, 300, 64), rng.uniform(-5, 40, 64), rng.uniform(5, 35, 64)
        )
        ref = law.Reference(rng.normal(0, 300, 64), rng.uniform(0, 30, 64))
        out = law.step(p, st, meas, ref, 0.3 * k)
        st = out.state
        assert np.all(st.command_ms >= TAS_MIN - 1e-12) and np.all(st.command_ms <= TAS_MAX + 1e-12)
        sent = out.send_ms[np.isfinite(out.send_ms)]
        assert np.all(sent >= TAS_MIN - 1e-12) and np.all(sent <= TAS_MAX + 1e-12)


@pytest.mark.parametrize(("up", "down"), [(1.2, 0.5), (0.6, 0.3)])
def test_commands_change_no_faster_than_the_airframe_can(up, down):
    p = params(accel_up_ms2=up, accel_down_ms2=down)
    for s0 in (-300.0, 300.0):
        rows = run_loop(p, 60.0, s0=s0)
        rate = np.diff(rows[:, 2]) / np.diff(rows[:, 0])
        assert np.max(rate) <= up + 1e-9 and np.min(rate) >= -down - 1e-9
        assert np.max(np.abs(rate)) > 0.9 * min(up, down)  # the limit was reached, not idle


def test_a_steady_flight_does_not_flood_the_link():
    p = params()
    rows = run_loop(p, 600.0, headwind=lambda t: 3.0 + 0.5 * math.sin(t / 20.0), noise=0.3)
    sent = rows[np.isfinite(rows[:, 3])]
    # at most one per refresh period, plus one per min_change of real movement of the command
    travel = float(np.sum(np.abs(np.diff(rows[:, 2]))))
    assert len(sent) <= 600.0 / p.refresh_s + travel / p.min_change_ms + 1
    assert len(sent) < 0.25 * len(rows)  # the law runs at 2 Hz; sends average under 1 per 2 s
    assert np.min(np.diff(sent[:, 0])) >= p.min_interval_s - 1e-9
    # every value sent differs from the previous one by >= min_change, or after refresh_s
    for (t0, _, _, v0, _, _), (t1, _, _, v1, _, _) in zip(sent[:-1], sent[1:]):
        assert abs(v1 - v0) >= p.min_change_ms - 1e-9 or t1 - t0 >= p.refresh_s - 1e-9


def test_a_known_wind_raises_the_floor_above_the_wind_speed():
    p = params()
    st = law.SpeedLawState.initial()
    # far ahead of schedule in a 14 m/s tailwind: the law wants the minimum
    for k in range(200):
        out = law.step(
            p,
            st,
            law.Measurement(300.0, 30.0, 16.0, wind_speed_ms=14.0),
            law.Reference(0.0, 18.0),
            0.5 * k,
        )
        st = out.state
    assert float(st.command_ms[0]) == pytest.approx(14.0 + p.wind_floor_margin_ms)
    assert float(out.floor_ms[0]) == pytest.approx(15.0)


def test_gains_from_the_closed_loop_bandwidth():
    p = law.SpeedLawParams.for_bandwidth(TAS_MIN, TAS_MAX, omega_rad_s=0.1, zeta=0.9)
    assert p.kp_per_s == pytest.approx(0.18) and p.ki_per_s2 == pytest.approx(0.01)
    # the linear loop e'' + kp e' + ki e = 0 has these roots: damped, ~11 s time constant
    roots = np.roots([1.0, p.kp_per_s, p.ki_per_s2])
    assert np.all(roots.real < 0) and 1 / -max(roots.real) == pytest.approx(
        1 / (0.9 * 0.1), rel=0.5
    )


def test_the_single_vehicle_form_returns_none_when_nothing_is_to_be_sent():
    p = params()
    st = law.SpeedLawState.initial()
    st, first = law.update(p, st, 0.0, 18.0, 18.0, 0.0, 18.0, 0.0)
    assert first == pytest.approx(18.0)
    st, again = law.update(p, st, 9.0, 18.0, 18.0, 9.0, 18.0, 0.5)
    assert again is None
    st = law.forget_sent(st, True)
    st, forced = law.update(p, st, 18.0, 18.0, 18.0, 18.0, 18.0, 1.0)
    assert forced == pytest.approx(18.0)


def test_bad_limits_are_refused():
    with pytest.raises(ValueError):
        law.SpeedLawParams(20.0, 15.0)
    with pytest.raises(ValueError):
        law.SpeedLawParams(10.0, 20.0, accel_down_ms2=0.0)


def test_the_ground_speed_at_another_airspeed_is_the_wind_triangles():
    """From what the keeper measures (TAS, its along-path ground speed, the wind's speed only),
    the ground speed another airspeed gives agrees with the wind triangle worked out from the
    track and the wind vector (geometry.wind), in crosswinds too, where the deficit's line is
    metres per second off."""
    from clotho_mission.geometry.wind import ground_speed_ms

    rng = np.random.default_rng(3)
    n = 400
    wind_ms = rng.uniform(0.5, 12.0, n)
    wind_dir = rng.uniform(0, 2 * math.pi, n)
    chi = rng.uniform(0, 2 * math.pi, n)
    wind_en = (wind_ms * np.cos(wind_dir), wind_ms * np.sin(wind_dir))
    tas = wind_ms + rng.uniform(1.5, 12.0, n)
    other = wind_ms + rng.uniform(1.0, 14.0, n)
    vg = ground_speed_ms(tas, chi, wind_en)
    want = ground_speed_ms(other, chi, wind_en)
    fits = vg > 1.0
    got = law.ground_speed_at_ms(other, tas, tas - vg, wind_ms)
    np.testing.assert_allclose(got[fits], want[fits], atol=1e-6)
    # 10 m/s straight across the path at 14 m/s: 9.8 over the ground; the floor 11 m/s gives
    # 4.6, where the deficit's line says 6.8
    vg14 = math.sqrt(14.0**2 - 10.0**2)
    assert float(law.ground_speed_at_ms(11.0, 14.0, 14.0 - vg14, 10.0)) == pytest.approx(
        math.sqrt(21.0)
    )
    # no wind speed: the deficit's line
    assert float(law.ground_speed_at_ms(11.0, 14.0, 3.0, None)) == pytest.approx(8.0)


def test_ground_speed_bounds_use_the_wind_floor_and_the_top():
    p = law.SpeedLawParams(10.5, 25.0)
    lo, hi = law.ground_speed_bounds_ms(p, 18.0, 18.0 - math.sqrt(18.0**2 - 100.0), 10.0)
    assert float(lo) == pytest.approx(math.sqrt(11.0**2 - 100.0))  # floor 11 = wind + 1
    assert float(hi) == pytest.approx(math.sqrt(25.0**2 - 100.0))


# ---------------------------------------------------------------------------------------------
# the predictor, against a plant that answers like ArduPlane: a command takes effect 0.5 s later
# speeding up and 2.7 s later slowing down (mission.autopilot_speed's fit to SITL), then TECS's
# demand ramp (+1.2 / -0.45 m/s^2) and a 0.7 s airframe lag; the plan speeds up at 0.9 m/s^2 and
# slows down at 0.35 m/s^2 (the corridor's limits), and the feed-forward leads each change by
# the response, as the mission's led speed items do (control.keeper feeds those forward)


def _plan_speed_ms(t):
    if t < 20.0:
        return 12.0
    if t < 30.0:
        return 12.0 + 0.9 * (t - 20.0)
    if t < 40.0:
        return 21.0
    if t < 60.0:
        return 21.0 - 0.35 * (t - 40.0)
    return 14.0


def _fly_delayed_plant(p, s0, predictor, seconds=90.0):
    dt = 0.05
    grid = np.arange(0.0, seconds + 10.0, dt)
    v_grid = np.array([_plan_speed_ms(x) for x in grid])
    s_grid = np.concatenate([[0.0], np.cumsum(0.5 * (v_grid[1:] + v_grid[:-1]) * dt)])
    st = law.SpeedLawState.initial()
    t, s, tas, ramp, effective, last = 0.0, s0, 12.0, 12.0, 12.0, 12.0
    pending, rows, next_update = [], [], 0.0
    while t < seconds:
        if t + 1e-9 >= next_update:
            next_update += 0.5
            v = _plan_speed_ms(t)
            up, down = _plan_speed_ms(t + 0.9), _plan_speed_ms(t + 3.7)  # the led stretch
            feed = down if down < v else up
            ref = law.Reference(float(np.interp(t, grid, s_grid)), feed, v if predictor else None)
            out = law.step(p, st, law.Measurement(s, tas, tas), ref, t)
            st = out.state
            sent = float(out.send_ms[0])
            if math.isfinite(sent):
                pending.append((t + (0.5 if sent > last else 2.7), sent))
                last = sent
            rows.append((t, float(out.error_m[0])))
        while pending and pending[0][0] <= t:
            effective = pending.pop(0)[1]
        ramp = min(max(effective, ramp - 0.45 * dt), ramp + 1.2 * dt)
        tas += (ramp - tas) * (1 - math.exp(-dt / 0.7))
        s += tas * dt
        t += dt
    return np.array(rows)


@pytest.mark.parametrize(
    "s0",
    [
        pytest.param(-10.0, id="behind"),
        pytest.param(0.0, id="on_time"),
        pytest.param(10.0, id="ahead", marks=pytest.mark.xfail(strict=True, reason=(
            "issue 9: from 10 m ahead the integral of the first error makes the aircraft lag "
            "the plan's speed-up by 4.7 m (with or without the predictor)"))),
    ],
)  # fmt: skip
def test_the_predictor_keeps_the_schedule_through_the_plans_speed_changes(s0):
    """Goal: once the first error is taken out (15 s), within 3 m of the schedule through a
    speed-up and a slow-down, although the airframe answers a slowing command 2.7 s late: the
    missions' deviation tolerance along the track (mission.max_deviation), which hold and end
    placement counts on. The law acting on the error as it is (no plan speed given) misses it
    from behind: sped past the plan, it overshoots by 5.2 m and lags the slow-down."""
    p = law.SpeedLawParams(10.0, 25.0)
    kept = _fly_delayed_plant(p, s0, True)
    late = kept[kept[:, 0] > 15.0, 1]
    assert np.max(np.abs(late)) <= 3.0, (s0, late.min(), late.max())
    if s0 < 0:
        bare = _fly_delayed_plant(p, s0, False)
        assert np.max(np.abs(bare[bare[:, 0] > 15.0, 1])) > 3.0  # the plant is one that needs it
