"""How an airframe's airspeed follows a commanded speed step (pure).

A DO_CHANGE_SPEED does not change the airspeed at once. The model here is the one ArduPlane's
TECS implements (libraries/AP_TECS/AP_TECS.cpp, ``_update_speed_demand``): after a short dead
time the airspeed *demand* ramps from the old to the new speed at a rate limit, and the airspeed
follows that demand with a first-order lag:

* ``delay_s``: from the command to the start of the ramp. ArduPlane takes the new speed at once
  (``do_change_speed`` sets ``new_airspeed_cm``), ``calc_airspeed_errors`` copies it into the
  airspeed target at 10 Hz and TECS runs at 50 Hz: up to about 0.1 s plus the response of
  throttle and airframe;
* ``accel_up_ms2`` / ``accel_down_ms2``: the ramp's rate (both positive magnitudes, m/s^2);
* ``lag_s``: the time constant of the airspeed behind the ramped demand (0: it follows exactly).

:func:`arduplane_tecs_response` derives the rates from the TECS parameters. TECS limits the rate
of the speed demand to half the specific-energy rate of the maximum climb,
``velRateMax = 0.5 * TECS_CLMB_MAX * g / TAS``, on the way up; on the way down to
``velRateMin``, ``0.9 * TECS_SINK_MIN * g / TAS_cruise`` at and below AIRSPEED_CRUISE, going
linearly to ``0.9 * TECS_SINK_MAX * g / TAS_max`` at AIRSPEED_MAX. The up rate falls with speed,
so a constant-rate model takes the rate that covers the step in the same time. Rates are in true
airspeed (TECS works in TAS, AP_TECS.cpp ``_update_speed``); ``eas2tas`` converts a step commanded
in equivalent airspeed (DO_CHANGE_SPEED's unit) when the site is high enough to matter (about
1.0075 at 150 m AMSL, 1.08 at 1500 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.geometry.limits import G0 as GRAVITY_MS2  # standard gravity, one definition

FloatArray = NDArray[np.float64]

#: ArduPlane's dead time from the source: calc_airspeed_errors takes a new speed at 10 Hz
ARDUPLANE_DELAY_S = 0.1
#: MEASURED, not from the source: the first-order lag of ArduPlane SITL's airspeed behind the
#: TECS demand ramp (plane model, plane.parm, still air, 150 m AMSL; the lag that puts the time to
#: reach 18->24, 14->22, 22->18 m/s within 0.5 m/s at the measured one, to 0.9 s; fits by RMS over
#: the whole step give 1.25-2.25 s). The real response is not first-order: the airspeed jumps
#: 1-2 m/s within 1 s (the pitch trades height for speed), stalls, follows the ramp and
#: overshoots by 0.5-1.1 m/s; a 24 -> 14 m/s step reaches its speed 4.7 s after the ramp ends.
#: Why, and a model without the fitted lag: :mod:`clotho_mission.mission.tecs_loop` (TECS's throttle
#: feed-forward assumes TRIM_THROTTLE at every speed; its integrator carries the difference).
ARDUPLANE_SITL_LAG_S = 2.0


@dataclass(frozen=True)
class SpeedResponse:
    """Dead time, then a rate-limited ramp of the demand, followed with a first-order lag."""

    delay_s: float
    accel_up_ms2: float
    accel_down_ms2: float
    lag_s: float = 0.0

    def __post_init__(self) -> None:
        if self.delay_s < 0 or self.lag_s < 0:
            raise ValueError("delay_s and lag_s must not be negative")
        if self.accel_up_ms2 <= 0 or self.accel_down_ms2 <= 0:
            raise ValueError("accel_up_ms2 and accel_down_ms2 must be positive")

    def ramp_s(self, v_from_ms: float, v_to_ms: float) -> float:
        """Duration of the demand's ramp from one speed to the other."""
        rate = self.accel_up_ms2 if v_to_ms >= v_from_ms else self.accel_down_ms2
        return abs(v_to_ms - v_from_ms) / rate

    def speed_at(self, t_s: ArrayLike, v_from_ms: float, v_to_ms: float) -> FloatArray:
        """Airspeed ``t_s`` seconds after a step command from ``v_from_ms`` to ``v_to_ms``."""
        t = np.asarray(t_s, dtype=float) - self.delay_s
        step = v_to_ms - v_from_ms
        ramp = self.ramp_s(v_from_ms, v_to_ms)
        if step == 0.0:
            return np.full_like(t, v_from_ms)
        rate = step / ramp
        tau = self.lag_s
        inside = np.clip(t, 0.0, ramp)
        if tau == 0.0:
            return np.asarray(v_from_ms + rate * inside, dtype=float)
        # a first-order lag behind a ramp of slope `rate`, then behind the constant end value
        during = v_from_ms + rate * (inside - tau * (1.0 - np.exp(-inside / tau)))
        after = np.maximum(t - ramp, 0.0)
        return np.asarray(v_to_ms - (v_to_ms - during) * np.exp(-after / tau), dtype=float)

    def time_to_fraction_s(self, v_from_ms: float, v_to_ms: float, fraction: float) -> float:
        """When the airspeed has covered ``fraction`` (0..1, exclusive of 1 with a lag) of the step."""
        if not 0.0 <= fraction <= 1.0:
            raise ValueError("fraction must be within 0..1")
        ramp = self.ramp_s(v_from_ms, v_to_ms)
        tau = self.lag_s
        if tau == 0.0:
            return self.delay_s + fraction * ramp
        if fraction >= 1.0:
            return math.inf
        # covered fraction during the ramp: (x - tau (1 - e^-x/tau)) / ramp, monotonic: bisect
        lo, hi = 0.0, ramp + tau * 50.0
        target = v_from_ms + fraction * (v_to_ms - v_from_ms)
        rising = v_to_ms > v_from_ms
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            v = float(self.speed_at(self.delay_s + mid, v_from_ms, v_to_ms))
            if (v < target) == rising:
                lo = mid
            else:
                hi = mid
        return self.delay_s + 0.5 * (lo + hi)

    def time_to_reach_s(self, v_from_ms: float, v_to_ms: float, within_ms: float = 0.5) -> float:
        """When the airspeed is within ``within_ms`` of the new speed (and stays there)."""
        step = abs(v_to_ms - v_from_ms)
        if step <= within_ms:
            return 0.0
        return self.time_to_fraction_s(v_from_ms, v_to_ms, 1.0 - within_ms / step)


@dataclass(frozen=True)
class TecsSpeedLimits:
    """The ArduPlane parameters that set TECS's speed-demand rate limit (plane.parm defaults).

    TECS_CLMB_MAX, TECS_SINK_MIN, TECS_SINK_MAX (m/s), AIRSPEED_CRUISE, AIRSPEED_MAX (m/s EAS).
    """

    clmb_max_ms: float = 5.0
    sink_min_ms: float = 2.0
    sink_max_ms: float = 5.0
    airspeed_cruise_ms: float = 22.0
    airspeed_max_ms: float = 30.0

    def accel_up_ms2(self, tas_ms: float) -> float:
        """velRateMax at a true airspeed: 0.5 * STEdot_max / TAS."""
        return 0.5 * self.clmb_max_ms * GRAVITY_MS2 / tas_ms

    def accel_down_ms2(self, tas_ms: float, eas2tas: float = 1.0) -> float:
        """-velRateMin at a true airspeed (a positive magnitude)."""
        cruise, top = self.airspeed_cruise_ms * eas2tas, self.airspeed_max_ms * eas2tas
        at_cruise = 0.9 * self.sink_min_ms * GRAVITY_MS2 / cruise
        at_top = 0.9 * self.sink_max_ms * GRAVITY_MS2 / top
        x = min(max((tas_ms - cruise) / (top - cruise), 0.0), 1.0)
        return at_cruise + x * (at_top - at_cruise)

    def ramp_s(self, v_from_ms: float, v_to_ms: float, eas2tas: float = 1.0) -> float:
        """Time TECS's demand takes from one airspeed (EAS) to the other, integrated exactly."""
        a, b = v_from_ms * eas2tas, v_to_ms * eas2tas
        if b >= a:  # dv/dt = k / v  ->  t = (b^2 - a^2) / (2 k)
            return (b * b - a * a) / (self.clmb_max_ms * GRAVITY_MS2)
        cruise, top = self.airspeed_cruise_ms * eas2tas, self.airspeed_max_ms * eas2tas
        total = 0.0
        lo_c, hi_c = min(b, cruise), min(a, cruise)  # the part below cruise: constant rate
        if hi_c > lo_c:
            total += (hi_c - lo_c) / self.accel_down_ms2(cruise, eas2tas)
        lo_t, hi_t = max(b, cruise), min(a, top)  # between cruise and max: rate linear in v
        if hi_t > lo_t:
            r_lo = self.accel_down_ms2(lo_t, eas2tas)
            r_hi = self.accel_down_ms2(hi_t, eas2tas)
            slope = (r_hi - r_lo) / (hi_t - lo_t)
            total += (hi_t - lo_t) / r_lo if abs(slope) < 1e-12 else math.log(r_hi / r_lo) / slope
        if a > top:  # above AIRSPEED_MAX (not commandable): the rate at max
            total += (a - max(b, top)) / self.accel_down_ms2(top, eas2tas)
        return total


def arduplane_tecs_response(
    v_from_ms: float,
    v_to_ms: float,
    limits: TecsSpeedLimits = TecsSpeedLimits(),
    delay_s: float = ARDUPLANE_DELAY_S,
    lag_s: float = ARDUPLANE_SITL_LAG_S,
    eas2tas: float = 1.0,
) -> SpeedResponse:
    """The constant-rate response whose ramp takes as long as TECS's demand for this step.

    Speeds in EAS (what DO_CHANGE_SPEED commands), and so the returned rates: EAS per second.
    The rate of the other direction is TECS's at the faster of the two speeds up (its lowest over
    the band) and at the slower one down.
    """
    ramp = limits.ramp_s(v_from_ms, v_to_ms, eas2tas)
    step = abs(v_to_ms - v_from_ms)
    hi, lo = max(v_from_ms, v_to_ms), min(v_from_ms, v_to_ms)
    up = limits.accel_up_ms2(hi * eas2tas) / eas2tas
    down = limits.accel_down_ms2(lo * eas2tas, eas2tas) / eas2tas
    if ramp > 0 and v_to_ms > v_from_ms:
        up = step / ramp
    elif ramp > 0 and v_to_ms < v_from_ms:
        down = step / ramp
    return SpeedResponse(delay_s=delay_s, accel_up_ms2=up, accel_down_ms2=down, lag_s=lag_s)
