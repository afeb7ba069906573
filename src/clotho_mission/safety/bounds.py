"""Time-binned bounding boxes of occupied phases: cheap lower bounds of the distance (pure).

A timed phase is cut into bins of :data:`BIN_S` seconds on the fleet's clock; each bin gets the
3-D box (east, north, up) of every alternative's samples in it, plus the last sample before and
the first after, so the box holds every position the separation check interpolates inside the bin
(:func:`clotho_mission.safety.separation._timed_timed` interpolates linearly between samples).
Two timed phases can only come as close as the smallest gap between their boxes of the same bin;
a timed phase and a volume as close as the smallest gap between the volume's box and the phase's
boxes of the bins the volume is occupied in. Both bounds never exceed the true distance, so a
search that skips pairs whose bound is above a distance misses nothing below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.safety.occupancy import TimedPhase

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: width of a time bin (s)
BIN_S = 5.0

Box = tuple[float, float, float, float, float, float]  # e0, e1, n0, n1, u0, u1


@dataclass(frozen=True, eq=False)
class BinnedBoxes:
    """Bins ``bins`` (consecutive integers: bin b covers [b, b + 1) * BIN_S) and their boxes:
    ``lo`` and ``hi`` are (B, 3) arrays of (east, north, up) minima and maxima."""

    bins: IntArray
    lo: FloatArray
    hi: FloatArray

    def between(self, t_from_s: float, t_to_s: float) -> NDArray[np.bool_]:
        """Bins whose time range meets [t_from_s, t_to_s]."""
        start = self.bins * BIN_S
        return (start <= t_to_s) & (start + BIN_S >= t_from_s)


def binned_boxes(p: TimedPhase) -> BinnedBoxes:
    """The phase's boxes per time bin (module docstring)."""
    t = np.asarray(p.t_s, dtype=float)
    coords = [np.asarray(x, dtype=float) for x in (p.east_m, p.north_m, p.up_m)]
    lo_t = np.stack([c.min(axis=0) for c in coords], axis=1)  # (T, 3): over the alternatives
    hi_t = np.stack([c.max(axis=0) for c in coords], axis=1)
    first, last = math.floor(t[0] / BIN_S), math.floor(t[-1] / BIN_S)
    bins = np.arange(first, last + 1, dtype=np.int64)
    edges = bins * BIN_S
    a = np.searchsorted(t, edges, side="left")  # first sample at or after the bin's start
    c = np.searchsorted(t, edges + BIN_S, side="left")  # first sample at or after its end
    before = np.clip(a - 1, 0, len(t) - 1)
    after = np.clip(c, 0, len(t) - 1)
    lo = np.minimum(lo_t[before], lo_t[after])
    hi = np.maximum(hi_t[before], hi_t[after])
    inside = c > a
    if inside.any():
        starts = a[inside]
        lo_in = np.minimum.reduceat(lo_t, starts, axis=0)
        hi_in = np.maximum.reduceat(hi_t, starts, axis=0)
        # reduceat runs to the next start; the last one would run to the end of the samples
        ends = c[inside]
        fix = np.nonzero(np.append(starts[1:], len(t)) != ends)[0]
        for k in fix.tolist():
            lo_in[k] = lo_t[starts[k] : ends[k]].min(axis=0)
            hi_in[k] = hi_t[starts[k] : ends[k]].max(axis=0)
        lo[inside] = np.minimum(lo[inside], lo_in)
        hi[inside] = np.maximum(hi[inside], hi_in)
    return BinnedBoxes(bins, lo, hi)


def box_gaps(lo_a: FloatArray, hi_a: FloatArray, lo_b: FloatArray, hi_b: FloatArray) -> FloatArray:
    """3-D gaps between boxes (..., 3), broadcasting; 0 where they overlap."""
    g = np.maximum(0.0, np.maximum(lo_b - hi_a, lo_a - hi_b))
    return np.sqrt(np.einsum("...k,...k->...", g, g))


def timed_timed_bound(a: BinnedBoxes, b: BinnedBoxes) -> float:
    """A lower bound of the distance between two timed phases over their common time; inf when
    they share no bin (then they share no time either)."""
    lo_bin = max(int(a.bins[0]), int(b.bins[0]))
    hi_bin = min(int(a.bins[-1]), int(b.bins[-1]))
    if hi_bin < lo_bin:
        return math.inf
    sa = slice(lo_bin - int(a.bins[0]), hi_bin - int(a.bins[0]) + 1)
    sb = slice(lo_bin - int(b.bins[0]), hi_bin - int(b.bins[0]) + 1)
    return float(box_gaps(a.lo[sa], a.hi[sa], b.lo[sb], b.hi[sb]).min())


def near_instants(
    t_s: FloatArray, a: BinnedBoxes, b: BinnedBoxes, cutoff_m: float
) -> NDArray[np.bool_]:
    """Which instants ``t_s`` (within both phases' times) lie in a bin where the two phases'
    boxes come within ``cutoff_m``: the phases can be closer than that at no other instant."""
    lo_bin = max(int(a.bins[0]), int(b.bins[0]))
    hi_bin = min(int(a.bins[-1]), int(b.bins[-1]))
    if hi_bin < lo_bin:
        return np.zeros(len(t_s), dtype=bool)
    sa = slice(lo_bin - int(a.bins[0]), hi_bin - int(a.bins[0]) + 1)
    sb = slice(lo_bin - int(b.bins[0]), hi_bin - int(b.bins[0]) + 1)
    close = box_gaps(a.lo[sa], a.hi[sa], b.lo[sb], b.hi[sb]) <= cutoff_m
    # an instant on a bin's edge is inside both neighbours' boxes; floor() picks one of them
    k = np.clip(np.floor(np.asarray(t_s) / BIN_S).astype(np.int64) - lo_bin, 0, len(close) - 1)
    return close[k]


def timed_volume_bound(a: BinnedBoxes, box: Box, t_from_s: float, t_to_s: float) -> float:
    """A lower bound of the distance between a timed phase and a volume's box while the volume
    is occupied; inf when no bin of the phase meets its window."""
    when = a.between(t_from_s, t_to_s)
    if not when.any():
        return math.inf
    lo_v = np.array([box[0], box[2], box[4]])
    hi_v = np.array([box[1], box[3], box[5]])
    return float(box_gaps(a.lo[when], a.hi[when], lo_v, hi_v).min())


class BoundsCache:
    """The binned boxes of timed phases, computed once each. It keeps every phase it has seen
    alive, so that a phase's ``id`` cannot be reused by another while cached."""

    def __init__(self) -> None:
        self._boxes: dict[int, tuple[TimedPhase, BinnedBoxes]] = {}

    def of(self, phase: TimedPhase) -> BinnedBoxes:
        hit = self._boxes.get(id(phase))
        if hit is None or hit[0] is not phase:
            hit = (phase, binned_boxes(phase))
            self._boxes[id(phase)] = hit
        return hit[1]

    def drop(self, phases: tuple[TimedPhase, ...]) -> None:
        """Forget ``phases`` (and let them go)."""
        for p in phases:
            hit = self._boxes.get(id(p))
            if hit is not None and hit[0] is p:
                del self._boxes[id(p)]
