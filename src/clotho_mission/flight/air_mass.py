"""One air mass: the wind a fleet's releases are predicted in, pooled from the aircraft's own
estimates (pure).

A release's time to A moves 2.5-4 s per m/s of tailwind error on a 1-2 km run-in, and one
aircraft's estimate can be far off while it circles its hold. In ArduPlane SITL (the 10-aircraft
corridor in 10 m/s from 270, 2026-12-18) the WIND estimates read 8.1-10.1 m/s while every
aircraft flew in 10, and releases predicted in them passed A up to 8 s off the same prediction
made in the true wind (median of the ten estimates: 9.9). The aircraft of one wind band fly in
one air mass, so each is predicted in the median of their estimates (east and north apart), which
a stray estimate or two cannot move far.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping

import numpy as np

#: estimates of one band pooled, at least (with fewer each aircraft keeps its own)
POOL_MIN = 3


def pooled_winds(
    estimates: Mapping[str, tuple[float, float] | None],
    bands: Mapping[str, Hashable] | None = None,
) -> dict[str, tuple[float, float]]:
    """Each vehicle's wind (east, north m/s) as the median of the finite estimates in its band
    (``bands``: any key per vehicle, e.g. the scenario's wind at its altitude; None or absent:
    one band for all), where at least :data:`POOL_MIN` of them report one; vehicles of a band with
    fewer are left out (their own estimate, or the scenario's, applies)."""
    groups: dict[Hashable, list[str]] = {}
    for v in estimates:
        groups.setdefault((bands or {}).get(v), []).append(v)
    out: dict[str, tuple[float, float]] = {}
    for members in groups.values():
        known = [
            w for v in members if (w := estimates[v]) is not None and all(map(math.isfinite, w))
        ]
        if len(known) >= POOL_MIN:
            east, north = np.median(np.asarray(known, dtype=float), axis=0)
            out.update({v: (float(east), float(north)) for v in members})
    return out
