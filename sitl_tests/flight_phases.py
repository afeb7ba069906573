"""The closest approach of every pair of flown tracks, by the phases the two aircraft are in (pure).

Each vehicle's flight is cut into phases on the common clock (for the fleet flights: hold from
when it circles its hold to its release, run-in from the release to its passage of A, route from
A to B, end loiter from B on). Each phase's samples become one timed phase of an occupancy, and
the project's one separation check (``clotho_mission.safety.separation``) finds the closest
approach per pair of phases, labelled like ``"end loiter/route"`` (names sorted).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from clotho_mission.safety.occupancy import Occupancy, TimedPhase
from clotho_mission.safety.separation import per_phase_minimum, whole_flight_separation


def phase_minima(
    ids: Sequence[str],
    tracks: Sequence[tuple[np.ndarray, np.ndarray]],
    phases: Sequence[Mapping[str, tuple[float, float]]],
    step_s: float = 0.1,
) -> dict[str, dict[str, Any]]:
    """Per pair-phase label: {"min_m", "t_s", "pair"} of the closest approach.

    ``tracks[i]`` is ``(t_s, xyz)`` on the common clock; ``phases[i]`` maps a phase name to its
    (start, end) there. Instants outside every phase are not compared."""
    occupancies = []
    for vid, (t, xyz), cuts in zip(ids, tracks, phases, strict=True):
        timed = []
        for name, (start, end) in cuts.items():
            inside = (t >= start) & (t <= end)
            if np.count_nonzero(inside) < 2:
                continue
            tt, p = t[inside], xyz[inside]
            grid = np.arange(float(tt[0]), float(tt[-1]) + 0.5 * step_s, step_s)
            e, n, u = (np.interp(grid, tt, p[:, k])[None, :] for k in range(3))
            timed.append(TimedPhase(vid, name, grid, e, n, u, np.ones((1, grid.size), bool)))
        occupancies.append(Occupancy(vid, tuple(timed), ()))
    best = per_phase_minimum(whole_flight_separation(occupancies))
    return {
        label: {"min_m": hit.min_m, "t_s": hit.t_s, "pair": [hit.a, hit.b]}
        for label, hit in best.items()
    }
