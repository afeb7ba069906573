"""One air mass: the wind a fleet's releases are predicted in, pooled from the aircraft's own
estimates (pure).

A release's time to A moves 2.5-4 s per m/s of tailwind error on a 1-2 km run-in, and one
aircraft's estimate can be far off while it circles its hold. In ArduPlane SITL (the 10-aircraft
corridor in 10 m/s from 270, 2026-12-18) the WIND estimates read 8.1-10.1 m/s while every
aircraft flew in 10, and releases predicted in them passed A up to 8 s off the same prediction
made in the true wind (median of the ten estimates: 9.9). Aircraft circling at about one altitude
in one wind band fly in one air mass, so each is predicted in the median of their estimates (east
and north apart), which a stray estimate or two cannot move far.

Only aircraft within :data:`LAYER_M` of each other in altitude are pooled: the wind changes with
height. ArduPlane SITL's default wind (SIM_WIND_T 0) grows as the square root of the height up to
SIM_WIND_T_ALT (60 m), so a hold at 40 m circles in 8.2 m/s of a "10 m/s" wind, and the estimates
that read 8.1-9.3 m/s above came from the holds at 40 m: they were right. Pooled with the holds
above, the 40 m aircraft were predicted in 9.9 m/s and passed A 4.8 and 35 s off (SITL,
2026-12-18).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping

import numpy as np

#: estimates of one band and layer pooled, at least (with fewer each aircraft keeps its own)
POOL_MIN = 3
#: aircraft this close in altitude (m) circle in one layer (holds are stacked R_safe + 10 m apart)
LAYER_M = 10.0


def pooled_winds(
    estimates: Mapping[str, tuple[float, float] | None],
    bands: Mapping[str, Hashable] | None = None,
    altitudes_m: Mapping[str, float | None] | None = None,
) -> dict[str, tuple[float, float]]:
    """Each vehicle's wind (east, north m/s) as the median of the finite estimates of its group,
    where at least :data:`POOL_MIN` of the group report one; vehicles of smaller groups are left
    out (their own estimate, or the scenario's, applies). A group: one band (``bands``: any key
    per vehicle, e.g. the scenario's wind at its altitude; None or absent: one band for all) and
    one layer (``altitudes_m``, e.g. the observed altitude: sorted, split where two neighbours are
    more than :data:`LAYER_M` apart; a vehicle without an altitude is not pooled; None: one layer).
    """
    groups: dict[Hashable, list[str]] = {}
    for v in estimates:
        groups.setdefault((bands or {}).get(v), []).append(v)
    out: dict[str, tuple[float, float]] = {}
    for members in groups.values():
        for layer in _layers(members, altitudes_m):
            known = [
                w for v in layer if (w := estimates[v]) is not None and all(map(math.isfinite, w))
            ]
            if len(known) >= POOL_MIN:
                east, north = np.median(np.asarray(known, dtype=float), axis=0)
                out.update({v: (float(east), float(north)) for v in layer})
    return out


def _layers(members: list[str], altitudes_m: Mapping[str, float | None] | None) -> list[list[str]]:
    if altitudes_m is None:
        return [members]
    placed = sorted((a, v) for v in members if (a := altitudes_m.get(v)) is not None)
    layers: list[list[str]] = []
    last = -math.inf
    for alt, v in placed:
        if alt - last > LAYER_M:
            layers.append([])
        layers[-1].append(v)
        last = alt
    return layers
