"""The figures of a speed step on synthetic signals whose answers are known (no binary needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from speed_steps import slopes, step_figures

T = np.arange(-2.0, 30.0, 0.05)  # 20 Hz, like the SITL recording


def ramp(v_from: float, v_to: float, delay: float, rate: float) -> np.ndarray:
    """v_from until ``delay``, then a ramp at ``rate`` (m/s^2, magnitude) to v_to."""
    sign = 1.0 if v_to > v_from else -1.0
    moved = np.clip((T - delay) * rate, 0.0, abs(v_to - v_from))
    return v_from + sign * moved


def test_ramp_up_figures() -> None:
    f = step_figures(T, ramp(18.0, 24.0, 0.5, 1.0), 18.0, 24.0)
    assert f.first_response_s == pytest.approx(0.8, abs=0.051)  # 0.3 m/s moved
    assert f.t10_s == pytest.approx(1.1, abs=1e-6)
    assert f.t90_s == pytest.approx(5.9, abs=1e-6)
    assert f.rise_s == pytest.approx(4.8, abs=1e-6)
    assert f.dead_time_s == pytest.approx(0.5, abs=1e-6)
    assert f.peak_accel_ms2 == pytest.approx(1.0, abs=1e-6)
    assert f.overshoot_ms == 0.0
    assert f.reach_s == pytest.approx(6.0, abs=0.051)
    assert f.settle_s == pytest.approx(6.0, abs=0.051)


def test_ramp_down_with_an_overshoot_settles_after_it() -> None:
    v = ramp(22.0, 18.0, 1.0, 0.8)  # reaches 18 at 6 s
    # undershoot below 18: a triangle down to 17.2 at 8 s (0.8 m/s^2), back at 18 at 9 s
    dip = np.interp(T, [7.0, 8.0, 9.0], [0.0, 0.8, 0.0])
    f = step_figures(T, v - dip, 22.0, 18.0)
    assert f.peak_accel_ms2 == pytest.approx(-0.8, abs=1e-6)
    assert f.dead_time_s == pytest.approx(1.0, abs=1e-6)
    assert f.overshoot_ms == pytest.approx(0.8, abs=1e-6)
    assert f.reach_s == pytest.approx(1.0 + 3.5 / 0.8, abs=0.051)
    # outside the 0.5 m/s band from 7.625 to 8.375 s
    assert f.settle_s == pytest.approx(8.4, abs=0.051)


def test_a_step_never_reached_has_no_settling_time() -> None:
    f = step_figures(T, ramp(14.0, 20.0, 0.0, 1.0), 14.0, 22.0)
    assert math.isnan(f.settle_s) and math.isnan(f.reach_s)
    assert f.t10_s == pytest.approx(0.8, abs=1e-6)  # 10 % of the 8 m/s step
    assert math.isnan(f.t90_s)  # 21.2 m/s never reached


def test_slopes_of_a_parabola() -> None:
    t = np.arange(0.0, 10.0, 0.05)
    s = slopes(t, 0.5 * t**2, 1.0)
    inner = (t > 1.0) & (t < 9.0)
    np.testing.assert_allclose(s[inner], t[inner], atol=1e-6)


def test_an_equal_step_is_refused() -> None:
    with pytest.raises(ValueError):
        step_figures(T, np.full_like(T, 18.0), 18.0, 18.0)
