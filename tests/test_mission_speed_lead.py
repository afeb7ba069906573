"""Issuing each DO_CHANGE_SPEED its response's lead early (issue 9; mission.speed_lead).

The lead against closed forms of the response (a delay, then TECS's rate limit), and an aircraft
flying the response (integrated here in small time steps, not with the module's code) passes the
boundary at the step's time when the change is issued that lead early, and not when it is issued
at the boundary.
"""

from __future__ import annotations

import pytest

from clotho_mission.geometry.limits import G0
from clotho_mission.mission.autopilot_speed import ARDUPLANE
from clotho_mission.mission.speed_lead import lead_s


def test_speeding_up_the_lead_is_the_delay_plus_the_ramps_centroid():
    # TECS up: dv/dt = k / v with k = 0.5 * TECS_CLMB_MAX * g, so dt = v dv / k and
    # integral (v1 - v) dt = [v1 v^2 / 2 - v^3 / 3] / k from v0 to v1
    k = 0.5 * ARDUPLANE.limits.clmb_max_ms * G0
    v0, v1 = 16.0, 20.0
    area = ((v1 * v1 * v1 / 2 - v1**3 / 3) - (v1 * v0 * v0 / 2 - v0**3 / 3)) / k
    expected = ARDUPLANE.delay_up_s + area / (v1 - v0)
    assert lead_s(ARDUPLANE, v0, v1) == pytest.approx(expected, abs=1e-4)


def test_slowing_down_below_cruise_the_lead_is_the_delay_plus_half_the_ramp():
    # below AIRSPEED_CRUISE the down rate is constant: the centroid is half the ramp
    rate = ARDUPLANE.decel_max_ms2(15.0)
    v0, v1 = 18.0, 14.0
    expected = ARDUPLANE.delay_down_s + 0.5 * (v0 - v1) / rate
    assert lead_s(ARDUPLANE, v0, v1) == pytest.approx(expected, abs=1e-6)
    assert lead_s(ARDUPLANE, 17.0, 17.0) == 0.0


def _distance_at(t_end: float, issue_t: float, v0: float, v1: float, dt: float = 1e-3) -> float:
    """Distance flown by t_end: v0, a change to v1 issued at issue_t, ARDUPLANE's delay and rate."""
    up = v1 > v0
    start = issue_t + (ARDUPLANE.delay_up_s if up else ARDUPLANE.delay_down_s)
    t, s, v = 0.0, 0.0, v0
    while t < t_end - 1e-12:
        if t >= start and v != v1:
            a = ARDUPLANE.accel_max_ms2(v) if up else -ARDUPLANE.decel_max_ms2(v)
            v = min(v1, v + a * dt) if up else max(v1, v + a * dt)
        s += v * dt
        t += dt
    return s


@pytest.mark.parametrize(("v0", "v1"), [(15.0, 19.0), (20.0, 15.0), (24.0, 18.0)])
def test_a_change_issued_its_lead_early_flies_the_steps_distance(v0, v1):
    t_b = 20.0  # the planned boundary: the step's distance at t_end is v0 t_b + v1 (t_end - t_b)
    t_end = 40.0  # long after the ramp
    step = v0 * t_b + v1 * (t_end - t_b)
    lead = lead_s(ARDUPLANE, v0, v1)
    led = _distance_at(t_end, t_b - lead, v0, v1)
    at_boundary = _distance_at(t_end, t_b, v0, v1)
    assert abs(led - step) < 0.05 * abs(v1 - v0)  # integration steps of 1 ms
    # issued at the boundary it loses D = (v1 - v0) L (the module's equation), >= 1.5 s's worth
    assert step - at_boundary == pytest.approx((v1 - v0) * lead, rel=0.01)
    assert lead >= 1.5
