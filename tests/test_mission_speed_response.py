"""The speed-step response model against hand-computed values and a step-by-step TECS peer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.mission.speed_response import (
    SpeedResponse,
    TecsSpeedLimits,
    arduplane_tecs_response,
)

G = 9.80665


def tecs_demand_ramp_s(v_from: float, v_to: float, dt: float = 0.02) -> float:
    """An independent peer: AP_TECS::_update_speed_demand stepped at 50 Hz (its loop rate) with
    plane.parm's defaults (CLMB_MAX 5, SINK_MIN 2, SINK_MAX 5, cruise 22, max 30), assuming the
    airspeed state follows the demand. Returns when the demand reaches the new speed."""
    demand, t = v_from, 0.0
    while abs(demand - v_to) > 1e-9:
        vel_rate_max = 0.5 * 5.0 * G / demand
        neg_max, neg_cruise = 0.9 * -5.0 * G / 30.0, 0.9 * -2.0 * G / 22.0
        # linear_interpolate(neg_max, neg_cruise, tas, 30, 22), either polarity, clamped
        x = min(max((demand - 22.0) / (30.0 - 22.0), 0.0), 1.0)
        vel_rate_min = neg_cruise + x * (neg_max - neg_cruise)
        if v_to - demand > vel_rate_max * dt:
            demand += vel_rate_max * dt
        elif v_to - demand < vel_rate_min * dt:
            demand += vel_rate_min * dt
        else:
            demand = v_to
        t += dt
    return t


def test_tecs_rate_limits_at_known_speeds() -> None:
    limits = TecsSpeedLimits()
    # 0.5 * 5 * 9.80665 / 24.5 = 1.000679
    assert limits.accel_up_ms2(24.5) == pytest.approx(1.000679, abs=1e-6)
    # 0.9 * 2 * 9.80665 / 22 = 0.802362 at and below cruise
    assert limits.accel_down_ms2(22.0) == pytest.approx(0.802362, abs=1e-6)
    assert limits.accel_down_ms2(14.0) == pytest.approx(0.802362, abs=1e-6)
    # 0.9 * 5 * 9.80665 / 30 = 1.470998 at max, halfway between at 26
    assert limits.accel_down_ms2(30.0) == pytest.approx(1.470998, abs=1e-6)
    assert limits.accel_down_ms2(26.0) == pytest.approx(1.136680, abs=1e-6)


def test_tecs_ramp_durations_by_hand() -> None:
    limits = TecsSpeedLimits()
    # up: (24^2 - 18^2) / (5 g) = 252 / 49.03325
    assert limits.ramp_s(18.0, 24.0) == pytest.approx(5.139370, abs=1e-5)
    # down below cruise: 4 / 0.802362
    assert limits.ramp_s(22.0, 18.0) == pytest.approx(4.985281, abs=1e-5)
    # 24 -> 22 with the rate linear in v (0.969521 at 24): ln(0.969521/0.802362)/0.0835795,
    # then 22 -> 14 at 0.802362: 2.264218 + 9.970559
    assert limits.ramp_s(24.0, 14.0) == pytest.approx(12.234777, abs=1e-5)


@pytest.mark.parametrize("v_from,v_to", [(18, 24), (24, 14), (14, 22), (22, 18), (28, 12)])
def test_tecs_ramp_matches_the_stepped_tecs_rule(v_from: float, v_to: float) -> None:
    assert TecsSpeedLimits().ramp_s(v_from, v_to) == pytest.approx(
        tecs_demand_ramp_s(v_from, v_to), abs=0.03
    )


def test_eas2tas_scales_a_step_commanded_in_eas() -> None:
    # at eas2tas 1.08 the TAS step 18 -> 24 EAS is 19.44 -> 25.92: (25.92^2 - 19.44^2) / (5 g)
    assert TecsSpeedLimits().ramp_s(18.0, 24.0, eas2tas=1.08) == pytest.approx(5.994, abs=1e-3)


def test_constant_rate_response_without_lag() -> None:
    r = SpeedResponse(delay_s=0.5, accel_up_ms2=1.0, accel_down_ms2=0.8)
    v = r.speed_at([0.0, 0.5, 1.5, 6.5, 10.0], 18.0, 24.0)
    np.testing.assert_allclose(v, [18.0, 18.0, 19.0, 24.0, 24.0])
    v = r.speed_at([0.0, 0.5, 3.0, 12.0], 22.0, 18.0)
    np.testing.assert_allclose(v, [22.0, 22.0, 20.0, 18.0])
    # within 0.5 m/s of 24: 5.5 m/s up at 1 m/s^2 after 0.5 s
    assert r.time_to_reach_s(18.0, 24.0, 0.5) == pytest.approx(6.0)
    assert r.time_to_fraction_s(22.0, 18.0, 0.9) == pytest.approx(0.5 + 3.6 / 0.8)


def test_first_order_lag_behind_the_ramp() -> None:
    r = SpeedResponse(delay_s=0.5, accel_up_ms2=1.0, accel_down_ms2=1.0, lag_s=1.0)
    # during the ramp: 18 + (t - tau (1 - e^(-t/tau))); at t = 1: 18 + e^-1
    assert float(r.speed_at(1.5, 18.0, 24.0)) == pytest.approx(18.0 + math.exp(-1.0))
    # ramp ends at 6 s at 23.002479, then decays towards 24 with tau 1 s
    assert float(r.speed_at(7.5, 18.0, 24.0)) == pytest.approx(23.633032, abs=1e-6)
    t = r.time_to_reach_s(18.0, 24.0, 0.5)
    assert float(r.speed_at(t, 18.0, 24.0)) == pytest.approx(23.5, abs=1e-6)
    assert math.isinf(r.time_to_fraction_s(18.0, 24.0, 1.0))


def test_arduplane_response_takes_the_tecs_ramp_time() -> None:
    r = arduplane_tecs_response(18.0, 24.0)
    assert r.accel_up_ms2 == pytest.approx(6.0 / 5.139370, abs=1e-5)
    assert r.ramp_s(18.0, 24.0) == pytest.approx(5.139370, abs=1e-5)
    # the other direction: TECS's rate at the slower speed (below cruise: 0.802362)
    assert r.accel_down_ms2 == pytest.approx(0.802362, abs=1e-6)
    assert r.delay_s == pytest.approx(0.1)


def test_invalid_parameters_are_refused() -> None:
    with pytest.raises(ValueError):
        SpeedResponse(delay_s=-1.0, accel_up_ms2=1.0, accel_down_ms2=1.0)
    with pytest.raises(ValueError):
        SpeedResponse(delay_s=0.0, accel_up_ms2=0.0, accel_down_ms2=1.0)
