"""The distance between aircraft: the one kernel every separation check computes with (pure).

Positions are compared at the same instants: horizontal ENU positions (..., 2) in metres and
heights (...) in metres, broadcasting like numpy. The dense route check
(:mod:`clotho_mission.timing.verify`), the start-time tolerance search
(:mod:`clotho_mission.timing.tolerance`) and the whole-flight check
(:mod:`clotho_mission.safety.separation`) differ in what they sample and search; the distance
itself is computed here, once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def separation_m(a_xy: ArrayLike, b_xy: ArrayLike, a_up: ArrayLike, b_up: ArrayLike) -> FloatArray:
    """3-D distance (m) between positions ``a`` and ``b`` at the same instants."""
    diff = np.asarray(a_xy, dtype=float) - np.asarray(b_xy, dtype=float)
    dz = np.asarray(a_up, dtype=float) - np.asarray(b_up, dtype=float)
    return np.sqrt(np.einsum("...k,...k->...", diff, diff) + dz * dz)
