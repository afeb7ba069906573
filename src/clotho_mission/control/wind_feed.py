"""The wind triangle's part of the time-keeping feed-forward, taken where a command will act (pure).

The speed law (:mod:`.speed_law`) feeds forward ``v_ref + d``, d the deficit TAS - ground speed
along the path, low-passed over ``deficit_tau_s`` (5 s) so gusts do not reach the command. In a
turn through a wind the deficit changes faster than that: a turn from north-east to east in
10 m/s from the south takes away a 7 m/s tailwind in about 20 s, and the low-passed deficit
lags it by seconds. Measured in the simulated fleet (the 10-aircraft corridor in 10 m/s from
180, not in the scenario): through the final turns the aircraft turning out of the tailwind fell
0.8 s behind and those turning out of the headwind got 0.5 s ahead in the last 8 s, arrivals
1.36 s apart (ArduPlane SITL, the same plan and wind: 1.49 s, in the same order across the fleet).

With the wind vector known (ArduPilot's WIND message), the deficit is split: the wind triangle's
part is taken from the path's heading a lead time ahead of the reference (where a command sent
now takes effect), and only the rest (an airspeed bias, a wind error) is low-passed:

    d_now   = TAS - g(TAS, heading at s)                 the triangle where the vehicle is
    d_ahead = a(v_ref, heading at s_ref + v_ref lead) - v_ref   where the command will act
    feed    = v_ref + lowpass(TAS - v_ground_along - d_now) + d_ahead

``g`` and ``a`` are :func:`clotho_mission.geometry.wind.ground_speed_ms` and ``airspeed_for_ms``.
:data:`TURN_LEAD_S` 3 s: ArduPlane starts speeding up 0.5 s and slowing down 2.7 s after a
command (:mod:`clotho_mission.mission.autopilot_speed`); in the corridor above 0, 3 and 6 s gave
arrivals 0.52, 0.30 and 0.57 s apart.

The PI terms are scaled by the triangle's ``da/dg = (v_ref - w_par) / a`` there (in (0, 1]):
the law's gains assume one m/s of airspeed gives one over the ground, but across a wind it gives
``a / (g - w_par)``: an aircraft planned at 6.3 m/s over the ground in 10 m/s of crosswind (11.9
m/s of airspeed) got twice the loop gain and swung from 0.8 s behind to 2.9 s ahead where the
10-aircraft corridor given 10 m/s from 0 crosses (20.2 m from its neighbour; scaled: the fleet
at B within -0.11..+0.06 s of the plan, 31.4 m).

In still air d_now and d_ahead are 0 and the gain 1: the law is what it was without the wind.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.control.progress import PathTrack
from clotho_mission.geometry.wind import airspeed_for_ms, components, ground_speed_ms

FloatArray = NDArray[np.float64]

#: how far ahead of the reference (s, at its speed) the wind's part of the feed is taken
TURN_LEAD_S = 3.0


def model_deficits_ms(
    track: PathTrack,
    s_m: ArrayLike,
    tas_ms: ArrayLike,
    s_ref_m: ArrayLike,
    v_ref_ms: ArrayLike,
    wind_en: Any,
    lead_s: float = TURN_LEAD_S,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(d_now, d_ahead, gain) of the module docstring for one path (arrays broadcast): ``gain``
    = d(airspeed) / d(ground speed) where the command acts, ``(v_ref - w_par) / a``. d_now is NaN
    where the crosswind is stronger than the airspeed (the law then keeps the measured deficit)."""
    v_ref = np.asarray(v_ref_ms, dtype=float)
    s_ahead = np.minimum(np.asarray(s_ref_m, dtype=float) + v_ref * lead_s, track.length_m)
    return deficits_at_headings_ms(
        track.heading_at(s_m), track.heading_at(s_ahead), tas_ms, v_ref, wind_en
    )


def deficits_at_headings_ms(
    heading_now_rad: ArrayLike,
    heading_ahead_rad: ArrayLike,
    tas_ms: ArrayLike,
    v_ref_ms: ArrayLike,
    wind_en: Any,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`model_deficits_ms` from the path's headings where the vehicle is and where its
    command acts (ENU rad), for callers that know them (the batched Monte-Carlo flight)."""
    tas = np.asarray(tas_ms, dtype=float)
    v_ref = np.asarray(v_ref_ms, dtype=float)
    now = tas - ground_speed_ms(tas, heading_now_rad, wind_en)
    heading = np.asarray(heading_ahead_rad, dtype=float)
    needed = airspeed_for_ms(v_ref, heading, wind_en)
    par, _ = components(heading, wind_en)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(needed > 0.1, (v_ref - par) / np.maximum(needed, 0.1), 1.0)
    return (
        np.asarray(now, dtype=float),
        np.asarray(needed - v_ref, dtype=float),
        np.asarray(gain, dtype=float),
    )
