"""The wind triangle along a ground track, and turn limits at the worst ground speed (pure).

A steady wind ``w`` = (east, north) m/s. An aircraft that holds a ground track of heading chi
(ENU rad, unit tangent t = (cos chi, sin chi)) at true airspeed V_a crabs into the wind by
asin(w_perp / V_a) and flies the ground speed

    V_g = w_par + sqrt(V_a^2 - w_perp^2),   w_par = w . t,   w_perp = t x w;

the airspeed that gives a ground speed V_g on that track is V_a = |V_g t - w| =
sqrt((V_g - w_par)^2 + w_perp^2). A track with |w_perp| > V_a cannot be held at V_a.

Turns. A coordinated turn at bank phi accelerates the aircraft by g tan(phi) normal to its *air*
velocity (the wind is steady, so air and ground accelerations are equal). Holding a ground path of
curvature kappa at ground speed V_g (constant airspeed) needs the normal component
g tan(phi) cos(crab) = kappa V_g^2, i.e. tan(phi) = kappa V_g^2 / (g cos(crab)). With theta the
angle between the air velocity and the wind, V_g^2 / cos(crab) = |V_g|^3 / (V_a + |w| cos theta),
which grows with cos theta for |w| < V_a (its log-derivative has the sign of
2 V_a^2 + V_a |w| cos theta - |w|^2 > 0): the worst heading is straight downwind, where the crab is
0 and V_g = V_a + |w|, and the worst airspeed the fastest. So the ground-path curvature limit

    kappa_max = g tan(phi_max) / (V_max + |w|)^2        (paper eq. 3 at the highest ground speed)

keeps every turn within the bank limit on every heading; the clothoid sharpness is likewise
DESIGN.md's per-metre form at that ground speed,

    sigma_max = g phi_dot_max sec^2(phi_max) / (V_max + |w|)^3.

Not covered by sigma: on a ground arc of constant curvature in wind the bank still has to follow
V_g^2 / cos(crab) as the heading turns (roll rate ~ kappa V_g d(tan phi)/d chi); at the
downwind-limited radius this rate stays below phi_dot_max only while |w| is small against V_max
(the flyability check of the sharpness is the per-metre bound above, evaluated as in still air).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.scenario.model import Wind

FloatArray = NDArray[np.float64]
WindEN = tuple[float, float]

#: ground speeds below this (m/s) are no progress: a track the aircraft cannot make good
MIN_GROUND_SPEED_MS = 0.5


def components(heading_rad: Any, wind_en_ms: WindEN) -> tuple[FloatArray, FloatArray]:
    """(w_par, w_perp): the wind along and across (to the left of) track headings ``heading_rad``."""
    chi = np.asarray(heading_rad, dtype=float)
    c, s = np.cos(chi), np.sin(chi)
    we, wn = wind_en_ms
    return we * c + wn * s, c * wn - s * we


def ground_speed_ms(airspeed_ms: Any, heading_rad: Any, wind_en_ms: WindEN) -> FloatArray:
    """Ground speed along track ``heading_rad`` at true airspeed ``airspeed_ms`` (NaN where the
    crosswind exceeds the airspeed)."""
    par, perp = components(heading_rad, wind_en_ms)
    va = np.asarray(airspeed_ms, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.asarray(par + np.sqrt(va * va - perp * perp), dtype=float)


def airspeed_for_ms(ground_speed_ms: Any, heading_rad: Any, wind_en_ms: WindEN) -> FloatArray:
    """The true airspeed that makes good ``ground_speed_ms`` along track ``heading_rad``."""
    par, perp = components(heading_rad, wind_en_ms)
    vg = np.asarray(ground_speed_ms, dtype=float)
    return np.asarray(np.hypot(vg - par, perp), dtype=float)


def ground_speed_range(
    heading_rad: Any, tas_min_ms: float, tas_max_ms: float, wind_en_ms: WindEN
) -> tuple[FloatArray, FloatArray]:
    """(lowest, highest) ground speed reachable on each heading within the airspeed range.

    The lowest uses ``tas_min_ms`` or, where the crosswind is stronger, the airspeed that just
    holds the track (V_g = w_par); the highest is NaN where even ``tas_max_ms`` cannot hold it.
    Both are at least :data:`MIN_GROUND_SPEED_MS` where the track can be made good at all.
    """
    par, perp = components(heading_rad, wind_en_ms)
    with np.errstate(invalid="ignore"):
        hi = par + np.sqrt(tas_max_ms**2 - perp * perp)
    lo = par + np.sqrt(np.maximum(tas_min_ms**2 - perp * perp, 0.0))
    hi = np.where(hi >= MIN_GROUND_SPEED_MS, hi, np.nan)
    lo = np.maximum(lo, MIN_GROUND_SPEED_MS)
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def ground_turn_limits(
    kappa_max_per_m: float, sigma_max_per_m2: float, speed_max_ms: float, wind_speed_ms: float
) -> TurnLimits:
    """Turn limits on the ground path at the worst ground speed V_max + |w| (module docstring).

    The still-air limits are evaluated at ``speed_max_ms`` (scenario ``Aircraft``), so scaling by
    (V_max / (V_max + |w|))^2 and ^3 gives exactly g tan(phi_max) / (V_max + |w|)^2 and
    g phi_dot_max sec^2(phi_max) / (V_max + |w|)^3. Still air returns the limits unchanged.
    """
    if wind_speed_ms < 0:
        raise ValueError(f"wind speed must be >= 0, got {wind_speed_ms}")
    if wind_speed_ms == 0.0:
        return TurnLimits(kappa_max_per_m, sigma_max_per_m2)
    ratio = speed_max_ms / (speed_max_ms + wind_speed_ms)
    return TurnLimits(kappa_max_per_m * ratio**2, sigma_max_per_m2 * ratio**3)


def route_winds(wind: Wind, altitude_m: float, layers_m: Sequence[float] = ()) -> tuple[WindEN, ...]:
    """The winds a route may be flown in: at its altitude first, then at each altitude layer the
    deconfliction may move it to (scenario ``deconfliction.altitude_layers``)."""
    return tuple(wind.vector_at(a) for a in (altitude_m, *layers_m))


def strongest(winds: Sequence[WindEN]) -> float:
    """The largest wind speed (m/s) of ``winds`` (0 for none)."""
    return max((float(np.hypot(*w)) for w in winds), default=0.0)
