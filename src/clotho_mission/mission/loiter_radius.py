"""The radius ArduPlane flies a loiter at, which is not the one commanded (pure).

``AP_L1_Control::update_loiter`` circles ``loiter_radius(radius)``
(libraries/AP_L1_Control/AP_L1_Control.cpp), scaled with the air's density so that the bank a
loiter needs does not grow with altitude:

* NAVL1_LIM_BANK 0 (the default), or no target airspeed: ``radius * EAS2TAS^2``;
* else, with the sea-level radius ``r0 = V_eas^2 / (g tan(LIM_BANK))`` (V_eas TECS's target
  airspeed): ``radius * EAS2TAS^2`` when ``r0 > radius``, otherwise ``max(r0 * EAS2TAS^2,
  radius)``.

EAS2TAS is 1 / sqrt(sigma) (mission.airspeed.eas_to_tas_factor), so a loiter commanded at 320 m
is flown at 324.6 m at 150 m AMSL (ISA), at 328.4 m at 270 m, and at 370.5 m at 1500 m. ArduPlane
SITL (10 holds of 320 m at 90-270 m AMSL, 2026-12-18) was 323-332 m from its hold centres as it
left them: the scaled radius plus the L1 loiter's own offset in a 10 m/s wind.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from clotho_mission.geometry.limits import G0 as G_MS2  # standard gravity, one definition


def arduplane_loiter_radius_m(
    radius_m: Any, eas2tas: Any, lim_bank_deg: float = 0.0, target_eas_ms: Any = 0.0
) -> Any:
    """The radius (m) ArduPlane circles for a commanded ``radius_m`` (module docstring); arrays
    broadcast together, a float in gives a float out."""
    r = np.abs(np.asarray(radius_m, dtype=float))
    k2 = np.asarray(eas2tas, dtype=float) ** 2
    scaled = r * k2
    bank = min(max(float(lim_bank_deg), 0.0), 89.0)
    v = np.asarray(target_eas_ms, dtype=float)
    if bank > 0.0:
        r0 = v * v / (G_MS2 * math.tan(math.radians(bank)))
        limited = np.where(r0 > r, scaled, np.maximum(r0 * k2, r))
        out = np.where(v > 0.0, limited, scaled)
    else:
        out = scaled
    return float(out) if np.ndim(out) == 0 else out
