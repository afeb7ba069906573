"""Ground-speed bounds for the deconfliction in a known wind (pure).

The schedule is in ground time: s(t) is distance along the ground path, and its speed is the
ground speed. In wind the ground speeds an aircraft can make good depend on the track heading
(:func:`clotho_mission.geometry.wind.ground_speed_range`), so the airspeed range
[V_min, V_max] becomes, on each heading chi, [g_lo(chi), g_hi(chi)].

The choice here is **one band that holds on every heading of the path**:
[max over the path of g_lo, min over the path of g_hi]. The paper's mixed-integer problem keeps
its form (constant bounds on v, eq. 12), any speed it picks is flyable wherever on the path the
aircraft is, and a later shift in time (ahead/behind decisions) never moves a speed onto a heading
where it is not. Per-segment bounds v <= g_hi(s(t)) would couple speed and position (non-convex
in the MIP's variables) and are not used. The cost is conservatism: a path that turns through
both headwind and tailwind gets the narrower band (see the README's wind figures). The band is
empty when a headwind leg needs more ground speed than a tailwind leg allows below its top
airspeed: that is a :class:`~clotho_mission.errors.WindError` naming the vehicle, the two places
and the airspeeds they need.

The lowest airspeed used is max(V_min, |w| + :data:`WIND_FLOOR_MS`): below the wind speed an
aircraft cannot hold every track, and the hold loiter before A (flown at the first stretch's
airspeed) turns through all of them; the time-keeping controller keeps the same floor
(:mod:`clotho_mission.control.speed_law`).

The cruise ground speed is the path's mean ground speed at cruise airspeed, L / integral of
ds / V_g(V_cruise, chi(s)) (so ``arrival: cruise`` arrives when flying cruise airspeed would),
moved into the band. Accelerations keep their bounds: on a straight track in a steady wind
dV_g/dt = dV_a/dt V_a / (V_g - w_par) and that factor is within a few per cent of 1 while the
crosswind is well below the airspeed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clotho_mission.errors import WindError
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.wind import (
    WindEN,
    airspeed_for_ms,
    ground_speed_ms,
    ground_speed_range,
)
from clotho_mission.scenario.model import SpeedLimits, enu_rad_to_compass_deg

#: headings are taken along the path at most this far apart (m)
SAMPLE_STEP_M = 5.0
#: the narrowest band the deconfliction gets (m/s): a band of one speed leaves it no choice
MIN_BAND_MS = 0.1
#: in wind the airspeed stays this much above the wind speed (m/s; as the speed law's floor)
WIND_FLOOR_MS = 1.0
#: the band is narrowed by this much at each end (m/s): between two heading samples the extreme
#: of the reachable speed can lie lower (second order in the heading step, < 1e-3 m/s)
SAMPLE_MARGIN_MS = 0.01


def describe_wind(wind_en_ms: WindEN) -> str:
    """``10 m/s from 270 deg`` for an (east, north) air velocity."""
    we, wn = wind_en_ms
    speed = float(np.hypot(we, wn))
    # the air moves toward atan2(we, wn) (compass); it blows from the opposite direction
    from_deg = (float(np.degrees(np.arctan2(we, wn))) + 180.0) % 360.0
    return f"{speed:.3g} m/s from {from_deg:.0f} deg"


def ground_speed_limits(
    vehicle_id: str, path: Path, speed: SpeedLimits, winds: Sequence[WindEN]
) -> SpeedLimits:
    """The ground-speed band of ``path`` that holds on every heading and in every wind of
    ``winds`` (its route altitude first, then any altitude layer it may be moved to); the
    cruise ground speed is taken in the first wind. Still air (all winds zero) returns ``speed``
    itself. Raises :class:`WindError` when no ground speed fits (module docstring)."""
    if all(w == (0.0, 0.0) for w in winds) or not winds:
        return speed
    samples = path.sample_spacing(SAMPLE_STEP_M)
    chi, s = samples.heading_rad, samples.s_m
    lo_all, hi_all = -np.inf, np.inf
    for wind in winds:
        floor = max(speed.min_ms, float(np.hypot(*wind)) + WIND_FLOOR_MS)
        lo, hi = ground_speed_range(chi, floor, speed.max_ms, wind)
        blocked = np.isnan(hi)
        if blocked.any():
            k = int(np.argmax(blocked))
            raise WindError(
                vehicle_id,
                f"in the wind {describe_wind(wind)} no airspeed within its range "
                f"{speed.min_ms:g}..{speed.max_ms:g} m/s makes headway on its path at s = "
                f"{s[k]:.0f} m (track {enu_rad_to_compass_deg(float(chi[k])):.0f} deg): it would "
                f"need more than {float(airspeed_for_ms(0.5, chi[k], wind)):.1f} m/s",
            )
        k_lo, k_hi = int(np.argmax(lo)), int(np.argmin(hi))
        if lo[k_lo] > hi[k_hi] - MIN_BAND_MS:
            need = float(airspeed_for_ms(lo[k_lo], chi[k_hi], wind))
            raise WindError(
                vehicle_id,
                f"in the wind {describe_wind(wind)} no ground speed is reachable on every heading "
                f"of its path within its airspeed range {speed.min_ms:g}..{speed.max_ms:g} m/s "
                f"(at least {floor:g} m/s in this wind): at "
                f"s = {s[k_lo]:.0f} m (track {enu_rad_to_compass_deg(float(chi[k_lo])):.0f} deg) "
                f"the slowest is {lo[k_lo]:.1f} m/s, at s = {s[k_hi]:.0f} m (track "
                f"{enu_rad_to_compass_deg(float(chi[k_hi])):.0f} deg) the fastest is "
                f"{hi[k_hi]:.1f} m/s (that leg would need {need:.1f} m/s airspeed for "
                f"{lo[k_lo]:.1f} m/s over the ground); a narrower wind, a wider airspeed range or "
                "another path is needed",
            )
        lo_all = max(lo_all, float(lo[k_lo]) + SAMPLE_MARGIN_MS)
        hi_all = min(hi_all, float(hi[k_hi]) - SAMPLE_MARGIN_MS)
    vg = ground_speed_ms(speed.cruise_ms, chi, winds[0])
    if np.any(~np.isfinite(vg)) or np.any(vg <= 0):
        cruise = 0.5 * (lo_all + hi_all)
    else:
        inv = 1.0 / vg
        time_s = float(np.sum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s)))
        cruise = path.length_m / time_s
    cruise = min(max(cruise, lo_all), hi_all)
    return SpeedLimits(min_ms=lo_all, max_ms=hi_all, cruise_ms=cruise)
