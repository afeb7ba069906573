"""The fleet's shared schedule clock: it runs at 1 while every vehicle can keep its schedule,
slows (or hastens) for all when one cannot, within its bounds and its rate of change."""

from __future__ import annotations

import numpy as np
import pytest

from clotho_mission.control import fleet_clock as fc

P = fc.ClockParams()
ARRIVAL = 150.0


def run(deficits, seconds=60.0, errors=None, v=18.0, tas=(12.0, 25.0), state=None, dt=0.5):
    st = state or fc.ClockState.start()
    e = np.zeros(len(deficits)) if errors is None else np.asarray(errors, float)
    reports = []
    t = st.t_s
    end = st.t_s + seconds
    while t < end - 1e-9:
        t += dt
        d = np.asarray(deficits, float)  # headwind along the path: ground = TAS - deficit
        rep = fc.update(P, st, t, e, v, tas[0] - d, tas[1] - d, ARRIVAL)
        st = rep.state
        reports.append(rep)
    return reports


def test_the_clock_runs_at_one_while_every_vehicle_can_keep_up():
    reps = run([0.0, 3.0, -4.0])
    assert all(r.state.rate == 1.0 for r in reps)
    assert reps[-1].state.tau_s == pytest.approx(reps[-1].state.t_s)
    assert reps[-1].lag_s == pytest.approx(0.0) and reps[-1].arrival_deviation_s == pytest.approx(
        0.0
    )


def test_a_vehicle_that_cannot_keep_up_slows_the_clock_to_what_it_can_fly():
    # 9 m/s of headwind on vehicle 1: it can make at most 25 - 9 = 16 m/s over ground, less than
    # the 18 planned, so it is asked for all of it (the k e term closes what it lost)
    reps = run([0.0, 9.0, 2.0], seconds=120.0)
    rates = np.array([r.state.rate for r in reps])
    want = (25.0 - 9.0) / 18.0
    assert rates[-1] == pytest.approx(want, abs=1e-6)
    assert reps[-1].limiting == 1 and reps[-1].feasible
    # never faster-changing than the bound, never outside [rate_min, rate_max]
    assert (
        np.max(np.abs(np.diff(np.concatenate([[1.0], rates])))) <= P.rate_accel_per_s * 0.5 + 1e-12
    )
    assert np.all((rates >= P.rate_min) & (rates <= P.rate_max))
    # every vehicle's reference now moves at r v: within what vehicle 1 can fly
    assert rates[-1] * 18.0 <= 25.0 - 9.0
    # the fleet is late by the integral of (1 - r), and the report predicts the arrival
    last = reps[-1].state
    assert reps[-1].lag_s == pytest.approx(last.t_s - last.tau_s)
    expected = last.t_s + (ARRIVAL - last.tau_s) / last.rate - ARRIVAL
    assert reps[-1].arrival_deviation_s == pytest.approx(expected)
    assert reps[-1].arrival_deviation_s > 0


def test_a_vehicle_that_cannot_slow_down_hastens_the_clock():
    # 10 m/s of tailwind and a 13 m/s floor: at least 23 m/s over ground vs 18 planned
    reps = run([-10.0, 0.0], seconds=120.0, tas=(13.0, 30.0))
    assert reps[-1].state.rate == pytest.approx((13.0 + 10.0) / 18.0, abs=1e-6)
    assert reps[-1].lag_s < 0


@pytest.mark.parametrize("room_ms", [0.0, 0.2, P.margin_ms, 3.0])
def test_a_vehicle_planned_at_its_floor_and_on_schedule_leaves_the_clock_at_one(room_ms):
    """The deconfliction may slow a vehicle to its floor: at v = g_min (or within the margin
    above it) and on schedule, the clock stays at 1; the margin kept for the vehicle's own
    correction never asks it for less than its plan (a 0.5 m/s margin on a vehicle planned at
    4.6 m/s over the ground hastened a simulated 10-aircraft fleet by 10 %)."""
    v = 4.6 + room_ms
    reps = run([0.0, 0.0], v=np.array([18.0, v]), tas=(np.array([12.0, 4.6]), 25.0))
    assert all(r.state.rate == 1.0 for r in reps)
    lo, hi = fc.rate_bounds(P, [0.0], [v], [4.6], [25.0], [True])
    assert lo[0] == pytest.approx((4.6 + min(room_ms, P.margin_ms)) / v)
    assert lo[0] <= 1.0 <= hi[0]


def test_a_vehicle_ahead_at_its_floor_hastens_the_clock_to_close_its_error():
    v = 4.6
    lo, _hi = fc.rate_bounds(P, [-10.0], [v], [4.6], [25.0], [True])
    assert lo[0] == pytest.approx((4.6 + P.catch_up_per_s * 10.0) / v)


def test_a_vehicle_behind_slows_the_clock_further_so_it_catches_up():
    at_limit = run([0.0, 6.5], seconds=120.0)[-1].state.rate
    behind = run([0.0, 6.5], seconds=120.0, errors=[0.0, 30.0])[-1].state.rate
    assert behind < at_limit


def test_a_lag_is_made_up_once_the_wind_allows():
    slowed = run([0.0, 9.0], seconds=60.0)[-1].state
    assert slowed.t_s - slowed.tau_s > 5.0
    reps = run([0.0, 0.0], seconds=240.0, state=slowed)
    rates = np.array([r.state.rate for r in reps])
    assert np.max(rates) > 1.0
    assert abs(reps[-1].lag_s) < 0.5


def test_bounds_hold_when_the_vehicles_want_opposite_rates():
    reps = run([9.5, -12.0], seconds=200.0, tas=(12.0, 25.0))
    assert not reps[-1].feasible
    assert all(P.rate_min <= r.state.rate <= P.rate_max for r in reps)


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError):
        fc.ClockParams(rate_min=1.2)


def test_one_clock_per_run_is_the_single_clock_row_by_row():
    rng = np.random.default_rng(7)
    runs, vehicles = 40, 5
    st = fc.ClockStates(
        rng.uniform(0, 10, runs), rng.uniform(0, 10, runs), rng.uniform(0.6, 1.4, runs)
    )
    e = rng.normal(0, 40, (runs, vehicles))
    v = rng.uniform(0, 25, (runs, vehicles))
    d = rng.normal(0, 6, (runs, vehicles))
    active = rng.random((runs, vehicles)) > 0.2
    active[3] = False  # no vehicle left on its route: the nominal rate
    new = fc.update_runs(P, st, 10.5, e, v, 12.0 - d, 25.0 - d, active)
    for r in range(runs):
        one = fc.ClockState(st.t_s[r], st.tau_s[r], st.rate[r])
        ref = fc.update(P, one, 10.5, e[r], v[r], 12.0 - d[r], 25.0 - d[r], ARRIVAL, active[r])
        ref = ref.state
        assert (new.t_s[r], new.tau_s[r], new.rate[r]) == (ref.t_s, ref.tau_s, ref.rate)
        assert st.tau_at(10.5)[r] == fc.advance(one, 10.5).tau_s


def test_after_the_arrival_the_deviation_is_when_the_schedule_reached_it():
    """A fleet on time at rate 1, the clock read 1.2 s after the planned arrival (the loop's last
    round comes after the last vehicle passed B): the deviation is 0, not 1.2 s (the delay of
    the round was reported as the fleet's, in a SITL flight that was on time)."""
    reps = run([0.0, 0.0], seconds=ARRIVAL + 1.2, dt=0.4)
    assert reps[-1].state.t_s > ARRIVAL
    assert reps[-1].arrival_deviation_s == pytest.approx(0.0, abs=1e-9)
