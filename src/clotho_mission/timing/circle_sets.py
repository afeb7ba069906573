"""The certified circle search of :mod:`clotho_mission.timing.conflicts`, as arrays (pure): the
table of the other's path, each circle's set of i's samples, and whole rows of the start-time
sweep settled from the table alone.

The other's path is tabulated every ``step_m`` of arc length (:func:`build_table`): for each table
point y, the samples of i's path within radius - h (the inner set) and radius + h (the outer set),
h = step_m / 2, with 1e-6 m to spare for rounding. A circle centre c within h of y holds every
inner sample and no sample outside the outer set (triangle inequality).

:func:`centre_sets` settles one circle at a time (compares only the samples between the two sets
with the centre itself). :func:`sweep_rows` settles a whole row of the sweep (the ``k`` circles
of one check time, along the other's path) at once: a row's union of circles holds the inner sets
of all its circles, and lies inside their outer sets; only the circles whose outer set reaches
past every inner set of the row (the row's ends, a crossing's closest circle) are settled one by
one. When the inner sets and those circles' sets join into one run, that run is the row's union,
exactly: no circle outside it can reach a sample beyond it. A centre's distance to its table
point is bounded by their arc-length difference (a chord is never longer than its arc; plus any
gap at the joins of the path's pieces), so the interior circles of a row need neither their
positions nor a comparison with any sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from clotho_mission.geometry.path import Path
from clotho_mission.timing.run_sets import BLOCK, MAX_DIRECT, direct_sets, merge_rows, span

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
#: widest uncertain band (samples, each side) the certified search checks; wider: pair search
MAX_BAND = 32
#: the table points sit this fraction of a step past the multiples of the step
TABLE_SHIFT = 0.381966
#: a circle counts as within h of its table point by arc length only this far inside h (m): far
#: more than the rounding of a position on a path (about 1e-12 m), so chord <= arc holds as computed
ARC_MARGIN_M = 1e-3

#: exact(centres) -> (first, last, ok) of those centres (:func:`centre_sets` on their positions)
Exact = Callable[[IntArray], tuple[IntArray, IntArray, NDArray[np.bool_]]]


@dataclass(frozen=True, eq=False)
class Table:
    """The other's path every ``step_m`` near the circle centres, against i's samples."""

    step_m: float
    #: per circle centre: its table point (index into the per-point arrays)
    ca: IntArray
    #: per table point: its arc length along the other's path (clipped to the path)
    arc_m: FloatArray
    y: FloatArray
    o_lo: IntArray
    o_hi: IntArray
    o_n: IntArray
    i_lo: IntArray
    i_hi: IntArray
    i_n: IntArray
    #: the sum of the position gaps at the joins of the other's path (m): a chord may exceed its
    #: arc by that much (about 1e-12 m for the planner's paths)
    joins_m: float = 0.0

    @property
    def half_m(self) -> float:
        return 0.5 * self.step_m


def build_table(
    tree: cKDTree, n_s: int, other_path: Path, sigma: FloatArray, radius_m: float, step_m: float
) -> Table:
    """The table points nearest the centres at arc lengths ``sigma`` of ``other_path``, with
    their inner and outer sets among the ``n_s`` samples of i's path in ``tree``. The table points
    sit TABLE_SHIFT of a step past the multiples of ``step_m``: at the multiples, a trajectory at
    a round speed put a fifth of a trailing pair's centres exactly halfway between two of them,
    too far from both to settle."""
    half = 0.5 * step_m
    shift = TABLE_SHIFT * step_m
    a = np.rint((sigma - shift) / step_m).astype(np.intp)
    # the sorted distinct table indices and each centre's (np.unique's, without its sort)
    a0 = int(a.min())
    used = np.zeros(int(a.max()) - a0 + 1, dtype=bool)
    used[a - a0] = True
    a_u = np.nonzero(used)[0] + a0
    ca = (np.cumsum(used) - 1)[a - a0].astype(np.intp)
    arc = np.clip(a_u * step_m + shift, 0.0, other_path.length_m)
    y = other_path.sample(arc).xy
    pairs = cKDTree(y).sparse_distance_matrix(tree, radius_m + half + 1e-6, output_type="ndarray")
    na = len(a_u)
    inner = pairs["v"] <= radius_m - half - 1e-6
    o_lo, o_hi, o_n = span(pairs["i"], pairs["j"], na, n_s)
    i_lo, i_hi, i_n = span(pairs["i"][inner], pairs["j"][inner], na, n_s)
    return Table(step_m, ca, arc, y, o_lo, o_hi, o_n, i_lo, i_hi, i_n, join_gaps_m(other_path))


@lru_cache(maxsize=4096)
def join_gaps_m(path: Path) -> float:
    """The sum of the position gaps at the joins of ``path``'s pieces (m), kept per path."""
    return math.fsum(
        math.hypot(a.end[0] - b.east0, a.end[1] - b.north0)
        for a, b in zip(path.segments[:-1], path.segments[1:], strict=True)
    )


def centre_sets(
    samples_xy: FloatArray, tab: Table, sel: IntArray, xy: FloatArray, radius_m: float
) -> tuple[IntArray, IntArray, NDArray[np.bool_]]:
    """For the circle centres ``sel`` (at ``xy``), the samples of i's path within ``radius_m``
    as one run [first, last] (first > last: none), and whether that was certified (else: the
    pair search).

    Each centre lies within h of its table point (checked per centre). When the table point's
    inner and outer sets are single runs, only the few samples in between (the band, each side)
    are compared with the centre itself: with the same squared-distance test as the k-d tree.
    The set is certified when the band's inside samples continue the inner run without a gap. A
    grazing or tangent circle (no inner run, or a band wider than MAX_BAND) whose outer set is
    one run of at most MAX_DIRECT samples has every sample of it compared with the centre, and
    is certified when those inside are one run or none."""
    n_s = len(samples_xy)
    c = len(sel)
    half = tab.half_m
    ca = tab.ca[sel]
    o_lo, o_hi, o_n, i_lo, i_hi, i_n = tab.o_lo, tab.o_hi, tab.o_n, tab.i_lo, tab.i_hi, tab.i_n
    none = o_n == 0
    left, right = i_lo - o_lo, o_hi - i_hi
    table_ok = none | (
        (o_n == o_hi - o_lo + 1)
        & (i_n > 0)
        & (i_n == i_hi - i_lo + 1)
        & (left <= MAX_BAND)
        & (right <= MAX_BAND)
    )
    near = np.sum((xy - tab.y[ca]) ** 2, axis=1) <= (half - 1e-6) ** 2
    ok = table_ok[ca] & near
    first = np.full(c, n_s, dtype=np.intp)
    last = np.full(c, -1, dtype=np.intp)
    # a grazing or tangent circle (no inner run, or a wide band) whose outer set is one short
    # run: every sample of that run compared with the centre itself
    direct = ~table_ok & (o_n > 0) & (o_n == o_hi - o_lo + 1) & (o_n <= MAX_DIRECT)
    settle = np.nonzero(direct[ca] & near)[0]
    direct_sets(samples_xy, xy, radius_m, settle, o_lo[ca], o_n[ca], first, last, ok)
    todo = np.nonzero(ok & table_ok[ca] & ~none[ca])[0]
    if len(todo) == 0:
        return first, last, ok
    r2 = radius_m * radius_m
    for b0 in range(0, len(todo), BLOCK):
        sel_b = todo[b0 : b0 + BLOCK]
        t = ca[sel_b]
        width = int(max(left[t].max(), right[t].max(), 1))
        steps = np.arange(1, width + 1)
        centre = xy[sel_b][:, None, :]
        counts = []
        gaps = np.zeros(len(sel_b), dtype=bool)
        for edge, bound, sign in ((i_lo[t], o_lo[t], -1), (i_hi[t], o_hi[t], 1)):
            idx = edge[:, None] + sign * steps[None, :]  # outward from the inner run
            valid = (idx >= bound[:, None]) if sign < 0 else (idx <= bound[:, None])
            d2 = np.sum((samples_xy[np.clip(idx, 0, n_s - 1)] - centre) ** 2, axis=2)
            inside = valid & (d2 <= r2)
            outside = valid & ~inside
            gaps |= (inside & (np.cumsum(outside, axis=1) > 0)).any(axis=1)
            counts.append(inside.sum(axis=1))
        first[sel_b] = i_lo[t] - counts[0]
        last[sel_b] = i_hi[t] + counts[1]
        ok[sel_b[gaps]] = False
    return first, last, ok


def sweep_rows(
    tab: Table, sigma: FloatArray, k: int, n_s: int, exact: Exact
) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """The rows (``k`` consecutive centres at arc lengths ``sigma`` each) settled from the table
    (module docstring): (row, first, last) of their runs, at most one a row, by row; and the
    rows left unsettled, for the circle-by-circle search. ``exact`` settles the circles whose
    outer set reaches past the row's inner sets (or that are not near their table point by arc
    length); a row with one of them uncertified, or whose sets do not join into one run, is
    left unsettled."""
    n_rows = len(sigma) // k
    ca = tab.ca
    near = np.abs(sigma - tab.arc_m[ca]) <= tab.half_m - ARC_MARGIN_M - tab.joins_m
    inner_one = (tab.i_n > 0) & (tab.i_n == tab.i_hi - tab.i_lo + 1)
    use = near & inner_one[ca]
    first = np.where(use, tab.i_lo[ca], n_s)
    last = np.where(use, tab.i_hi[ca], -1)
    lo_in = np.repeat(first.reshape(n_rows, k).min(axis=1), k)
    hi_in = np.repeat(last.reshape(n_rows, k).max(axis=1), k)
    o_n = tab.o_n[ca]
    critical = ~near | ((o_n > 0) & ((tab.o_lo[ca] < lo_in) | (tab.o_hi[ca] > hi_in)))
    crit = np.nonzero(critical)[0]
    bad = np.zeros(n_rows, dtype=bool)
    if len(crit):
        f, ell, ok = exact(crit)
        bad[crit[~ok] // k] = True
        some = ok & (f <= ell)
        first[crit] = np.where(some, f, n_s)
        last[crit] = np.where(some, ell, -1)
    rr, ff, ll = merge_rows(first.reshape(n_rows, k), last.reshape(n_rows, k), ~bad)
    runs = np.bincount(rr, minlength=n_rows)
    bad |= runs > 1
    keep = ~bad[rr]
    return rr[keep], ff[keep], ll[keep], np.nonzero(bad)[0]
