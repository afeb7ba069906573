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
    cache: dict[int, _Track] = {}

    def track(k: int) -> _Track:
        """Flight k's positions every step_s and its 5 m path polyline, each with its balls
        (built once, when a pair first needs them)."""
        if k not in cache:
            _, path, traj, _, _ = samples[k]
            t = np.minimum(np.arange(0.0, traj.arrival_s + step_s, step_s), traj.arrival_s)
            cache[k] = _Track(traj.positions(path, t).xy, path.sample_spacing(5.0).xy)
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
            ta, tb = track(i), track(j)
            if _polyline_distance_at_least(ta, tb, safety_distance_m + slack):
                out.append(PairTolerance(a_id, b_id, math.inf, None))
                continue
            limit = safety_distance_m + 0.5 * (va + vb) * step_s
            tol, critical = _pair_tolerance(ta, tb, dz, limit, n_shift, step_s)
            out.append(PairTolerance(a_id, b_id, tol, critical))
    return out


#: consecutive points per ball: time samples (0.05 s apart: 1.5 s of flight) and polyline vertices
SAMPLE_BALL = 31
VERTEX_BALL = 8
#: rounding allowance of the ball tests (m): a ball test only ever keeps more than it must
BALL_EPS_M = 1e-6
#: sample pairs compared per block (memory: a few tens of MB)
PAIR_BLOCK = 1 << 19


def _balls(xy: FloatArray, size: int) -> tuple[FloatArray, FloatArray, NDArray[np.intp]]:
    """Balls over runs of ``size`` consecutive points of ``xy``, each run sharing its last point
    with the next (so a polyline's every segment lies in one): centres (P, 2), radii (P,) and the
    runs' point indices (P, size), the last run padded with the final point."""
    starts = np.arange(0, max(len(xy) - 1, 1), size - 1)
    idx = np.minimum(starts[:, None] + np.arange(size)[None, :], len(xy) - 1)
    pts = xy[idx]
    centre = 0.5 * (pts.min(axis=1) + pts.max(axis=1))
    radius = np.linalg.norm(pts - centre[:, None, :], axis=2).max(axis=1) + BALL_EPS_M
    return centre, radius, idx


class _Track:
    """One flight's positions every step (b's sample m - shift meets a's sample m when b starts
    ``shift`` steps later) and its path as a 5 m polyline, each covered by balls."""

    def __init__(self, xy: FloatArray, vertices: FloatArray) -> None:
        self.xy = xy
        self.centre, self.radius, self.runs = _balls(xy, SAMPLE_BALL)
        self.vertices = vertices
        self.v_centre, self.v_radius, self.v_runs = _balls(vertices, VERTEX_BALL)


def _gaps(ca: FloatArray, ra: FloatArray, cb: FloatArray, rb: FloatArray) -> FloatArray:
    """Lower bounds (P, Q) of the distance between any point of ball p and any of ball q."""
    d = ca[:, None, :] - cb[None, :, :]
    return np.sqrt(np.einsum("pqk,pqk->pq", d, d)) - ra[:, None] - rb[None, :]


def _polyline_distance_at_least(a: _Track, b: _Track, threshold_m: float) -> bool:
    """Whether the two 5 m polylines stay ``threshold_m`` or more apart (shapely's distance).

    Two segments closer than the threshold lie in balls whose gap is smaller, so only the runs
    of such balls are handed to shapely: the distance it finds between them is the whole
    polylines' distance whenever that is below the threshold, and at least the threshold
    otherwise."""
    gap = _gaps(a.v_centre, a.v_radius, b.v_centre, b.v_radius)
    p, q = np.nonzero(gap < threshold_m + BALL_EPS_M)
    if len(p) == 0:
        return True
    la = shapely.multilinestrings([a.vertices[a.v_runs[k]] for k in np.unique(p)])
    lb = shapely.multilinestrings([b.vertices[b.v_runs[k]] for k in np.unique(q)])
    return bool(shapely.distance(la, lb) >= threshold_m)


def _pair_tolerance(
    a: _Track, b: _Track, dz: float, limit_m: float, n_shift: int, step_s: float
) -> tuple[float, float | None]:
    """Largest k * step such that every shift in [-k, k] steps keeps the distance >= limit, and
    the first shift that does not (+k before -k); (n_shift * step, None) if none does.

    A shift fails when some pair of samples (m, n) with m - n = shift is closer than the limit.
    Such a pair is horizontally closer than the limit too, so it lies in a pair of sample balls
    whose gap is below the limit and whose index runs are at most n_shift apart somewhere; every
    pair of samples of those ball pairs is compared exactly (geometry.proximity). The failing
    shifts are therefore exactly those a shift-by-shift scan of all samples finds.
    """
    gap = _gaps(a.centre, a.radius, b.centre, b.radius)
    first_a, first_b = a.runs[:, 0], b.runs[:, 0]
    # the smallest |m - n| over two runs of SAMPLE_BALL indices starting at first_a, first_b
    lag = np.abs(first_a[:, None] - first_b[None, :]) - (SAMPLE_BALL - 1)
    p, q = np.nonzero((gap < limit_m + BALL_EPS_M) & (lag <= n_shift))
    if len(p) == 0:
        return (n_shift * step_s, None)
    bad_parts = []
    per = max(1, PAIR_BLOCK // (SAMPLE_BALL * SAMPLE_BALL))
    for lo in range(0, len(p), per):
        m = np.repeat(a.runs[p[lo : lo + per]], SAMPLE_BALL, axis=1).ravel()
        n = np.tile(b.runs[q[lo : lo + per]], (1, SAMPLE_BALL)).ravel()
        shift = m - n
        ok = np.abs(shift) <= n_shift
        m, n, shift = m[ok], n[ok], shift[ok]
        bad_parts.append(shift[separation_m(a.xy[m], b.xy[n], dz, 0.0) < limit_m])
    bad = np.concatenate(bad_parts)
    if len(bad) == 0:
        return (n_shift * step_s, None)
    k = int(np.abs(bad).min())
    first = k if np.any(bad == k) else -k
    return (max(k - 1, 0) * step_s, first * step_s)
