"""How much start-time error a deconfliction plan absorbs.

The plan assumes every aircraft passes its start point A at t = 0. In flight they do not (a hold
released a few seconds early or late, wind on the way to A), and the separation the optimiser
bought can vanish: aircraft that cross 22 m apart at the planned instant can meet if one is 2 s
late. For each pair we shift one aircraft's whole trajectory by delta (the other kept) and find
the largest |delta| such that every shift up to it keeps the pair at least R_safe apart while both
are on their paths. The fleet's tolerance is the smallest over the pairs: the start-time error,
in either direction, that the plan is known to survive.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from clotho_mission.geometry.path import Path
from clotho_mission.geometry.proximity import separation_m
from clotho_mission.timing.pairs import near_pairs
from clotho_mission.timing.trajectory import Trajectory

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PairTolerance:
    """``tolerance_s``: every start-time offset of b relative to a within +-tolerance_s keeps the
    pair at least R_safe apart (inf: their paths never come within R_safe at all)."""

    a: str
    b: str
    tolerance_s: float
    #: the offset (s, b later than a when positive) at which they first come closer than R_safe
    critical_offset_s: float | None


def start_time_tolerance(
    flights: Sequence[tuple[str, Path, Trajectory, float]],
    safety_distance_m: float,
    *,
    max_offset_s: float = 60.0,
    step_s: float = 0.1,
) -> list[PairTolerance]:
    """Per pair of ``flights`` (id, path, trajectory, altitude), the start-time error it survives,
    searched in ``step_s`` steps up to ``max_offset_s`` (a pair that survives every offset searched
    reports ``max_offset_s``; one whose paths never come within R_safe reports inf).

    Samples are ``step_s`` apart in time as well; the distance is checked against R_safe plus the
    most it can drop between samples (the sum of the two top speeds times half a step), so a
    reported tolerance is never optimistic by more than one step.
    """
    out: list[PairTolerance] = []
    samples = []
    v_all = max((float(np.max(np.abs(t.v_ms))) for _, _, t, _ in flights), default=0.0)
    # broad phase (timing.pairs, 2-D): pairs whose paths stay farther apart than the largest
    # distance the narrow phase below could still call close are skipped by it anyway
    close = near_pairs(
        [p for _, p, _, _ in flights],
        [0.0] * len(flights),
        safety_distance_m + v_all * step_s + 2.5 + 1.0,
    )
    for vid, path, traj, alt in flights:
        v_top = float(np.max(np.abs(traj.v_ms)))
        samples.append((vid, path, traj, float(alt), v_top))
    cache: dict[int, tuple[FloatArray, Any]] = {}

    def track(k: int) -> tuple[FloatArray, Any]:
        """Positions every step_s and the 5 m path polyline of flight k (built when needed)."""
        if k not in cache:
            _, path, traj, _, _ = samples[k]
            t = np.minimum(np.arange(0.0, traj.arrival_s + step_s, step_s), traj.arrival_s)
            cache[k] = (traj.positions(path, t).xy, shapely.LineString(path.sample_spacing(5.0).xy))
        return cache[k]

    n_shift = int(round(max_offset_s / step_s))
    for i in range(len(samples)):
        a_id, _, _, za, va = samples[i]
        for j in range(i + 1, len(samples)):
            b_id, _, _, zb, vb = samples[j]
            dz = abs(za - zb)
            slack = 0.5 * (va + vb) * step_s + 2.5  # sampling, plus the 5 m path polyline chords
            if dz >= safety_distance_m or (i, j) not in close:
                out.append(PairTolerance(a_id, b_id, math.inf, None))
                continue
            xa, la = track(i)
            xb, lb = track(j)
            if shapely.distance(la, lb) >= safety_distance_m + slack:
                out.append(PairTolerance(a_id, b_id, math.inf, None))
                continue
            limit = safety_distance_m + 0.5 * (va + vb) * step_s
            # only samples near the other's path can be closer than the limit at any shift (the
            # polyline is within a few mm of the path; 1 m covers it)
            near_a = shapely.dwithin(shapely.points(xa), lb, limit + 1.0)
            near_b = shapely.dwithin(shapely.points(xb), la, limit + 1.0)
            tol, critical = _pair_tolerance(xa, xb, dz, limit, n_shift, step_s, near_a, near_b)
            out.append(PairTolerance(a_id, b_id, tol, critical))
    return out


def _pair_tolerance(
    xa: FloatArray,
    xb: FloatArray,
    dz: float,
    limit_m: float,
    n_shift: int,
    step_s: float,
    near_a: NDArray[np.bool_],
    near_b: NDArray[np.bool_],
) -> tuple[float, float | None]:
    """Largest k * step such that every shift in [-k, k] steps keeps min distance >= limit.

    ``near_a`` / ``near_b``: the samples of each that lie near the other's path; a pair of
    samples closer than the limit is always such a pair, so only those are compared."""
    ia_all = np.nonzero(near_a)[0]
    for k in range(n_shift + 1):
        for shift in (k, -k) if k else (0,):
            # b starts ``shift`` steps later: a's sample m is compared with b's sample m - shift
            ib = ia_all - shift
            ok = (ib >= 0) & (ib < len(xb))
            ia, ib = ia_all[ok], ib[ok]
            ok = near_b[ib]
            if not ok.any():
                continue
            if float(separation_m(xa[ia[ok]], xb[ib[ok]], dz, 0.0).min()) < limit_m:
                return (max(k - 1, 0) * step_s, shift * step_s)
    return (n_shift * step_s, None)
