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
from scipy.spatial import cKDTree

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


#: consecutive points per ball: time samples (0.05 s apart: 0.75 s of flight) and polyline vertices
SAMPLE_BALL = 16
VERTEX_BALL = 8
#: rounding allowance of the ball tests (m): a ball test only ever keeps more than it must
BALL_EPS_M = 1e-6
#: pairs of balls of samples compared per block (SAMPLE_BALL^2 sample pairs each)
BALL_PAIRS_PER_BLOCK = 64


class _Balls:
    """Balls over runs of ``size`` consecutive points of ``xy``, each run sharing its last point
    with the next (so a polyline's every segment lies in one): ``runs`` (P, size) the points'
    indices (the last run padded with the final point), ``centre`` (P, 2), ``radius`` (P,), and
    a k-d tree over the centres."""

    def __init__(self, xy: FloatArray, size: int) -> None:
        starts = np.arange(0, max(len(xy) - 1, 1), size - 1)
        self.runs = np.minimum(starts[:, None] + np.arange(size)[None, :], len(xy) - 1)
        pts = xy[self.runs]
        self.centre = 0.5 * (pts.min(axis=1) + pts.max(axis=1))
        spread = np.linalg.norm(pts - self.centre[:, None, :], axis=2).max(axis=1)
        self.radius = spread + BALL_EPS_M
        self.tree = cKDTree(self.centre)

    def near(self, other: _Balls, reach_m: float) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """The pairs (p, q) of a ball of self and one of ``other`` whose gap (the least distance
        between a point of one and a point of the other, at most) is below ``reach_m``:
        candidates from the two k-d trees, then the gap of each."""
        hits = self.tree.sparse_distance_matrix(
            other.tree,
            reach_m + float(self.radius.max()) + float(other.radius.max()),
            output_type="ndarray",
        )
        p = hits["i"].astype(np.intp)
        q = hits["j"].astype(np.intp)
        keep = hits["v"] - self.radius[p] - other.radius[q] < reach_m + BALL_EPS_M
        return p[keep], q[keep]


class _Track:
    """One flight's positions every step (b's sample m - shift meets a's sample m when b starts
    ``shift`` steps later) and its path as a 5 m polyline, each covered by balls."""

    def __init__(self, xy: FloatArray, vertices: FloatArray) -> None:
        self.xy = xy
        self.balls = _Balls(xy, SAMPLE_BALL)
        self.vertices = vertices
        self.v_balls = _Balls(vertices, VERTEX_BALL)


def _polyline_distance_at_least(a: _Track, b: _Track, threshold_m: float) -> bool:
    """Whether the two 5 m polylines stay ``threshold_m`` or more apart (shapely's distance).

    Two segments closer than the threshold lie in balls whose gap is smaller, so only the runs
    of such balls are handed to shapely: the distance it finds between them is the whole
    polylines' distance whenever that is below the threshold, and at least the threshold
    otherwise."""
    p, q = a.v_balls.near(b.v_balls, threshold_m)
    if len(p) == 0:
        return True
    la = shapely.multilinestrings([a.vertices[a.v_balls.runs[k]] for k in np.unique(p)])
    lb = shapely.multilinestrings([b.vertices[b.v_balls.runs[k]] for k in np.unique(q)])
    return bool(shapely.distance(la, lb) >= threshold_m)


def _pair_tolerance(
    a: _Track, b: _Track, dz: float, limit_m: float, n_shift: int, step_s: float
) -> tuple[float, float | None]:
    """Largest k * step such that every shift in [-k, k] steps keeps the distance >= limit, and
    the first shift that does not (+k before -k); (n_shift * step, None) if none does.

    A shift fails when some pair of samples (m, n) with m - n = shift is closer than the limit.
    Such a pair is horizontally closer than the limit too, so it lies in a pair of sample balls
    whose gap is below the limit and whose index runs are at most n_shift apart somewhere; every
    pair of samples of those ball pairs is compared exactly (geometry.proximity), the ball pairs
    in order of the smallest shift they can hold, until none left can hold one as small as the
    smallest failing shift found. The answer is therefore exactly that of a shift-by-shift scan
    of all samples.
    """
    runs_a, runs_b = a.balls.runs, b.balls.runs
    p, q = a.balls.near(b.balls, limit_m)
    # the smallest |m - n| over two runs of SAMPLE_BALL indices is their starts' distance less
    # SAMPLE_BALL - 1 (or none, when they overlap); nearest first, so that the search can stop
    # once no ball pair left can hold a failing shift as small as the smallest found
    lag = np.maximum(np.abs(runs_a[p, 0] - runs_b[q, 0]) - (SAMPLE_BALL - 1), 0)
    order = np.argsort(lag[lag <= n_shift], kind="stable")
    p, q, lag = p[lag <= n_shift][order], q[lag <= n_shift][order], lag[lag <= n_shift][order]
    best: int | None = None  # the smallest failing |shift| so far, and whether +best fails
    plus = False
    for lo in range(0, len(p), BALL_PAIRS_PER_BLOCK):
        if best is not None and lag[lo] > best:
            break
        blk = slice(lo, lo + BALL_PAIRS_PER_BLOCK)
        m = np.repeat(runs_a[p[blk]], SAMPLE_BALL, axis=1).ravel()
        n = np.tile(runs_b[q[blk]], (1, SAMPLE_BALL)).ravel()
        shift = m - n
        ok = np.abs(shift) <= n_shift
        m, n, shift = m[ok], n[ok], shift[ok]
        bad = shift[separation_m(a.xy[m], b.xy[n], dz, 0.0) < limit_m]
        if len(bad) == 0:
            continue
        k = int(np.abs(bad).min())
        if best is None or k < best:
            best, plus = k, bool(np.any(bad == k))
        elif k == best:
            plus = plus or bool(np.any(bad == k))
    if best is None:
        return (n_shift * step_s, None)
    return (max(best - 1, 0) * step_s, (best if plus else -best) * step_s)
