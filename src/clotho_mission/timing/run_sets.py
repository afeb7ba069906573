"""Runs of sample indices, as arrays: helpers of the certified circle search of
:mod:`clotho_mission.timing.conflicts` (pure).

A circle's samples of i's path are kept as one run [first, last] of indices (first > last:
none); these helpers find the runs of a table point's pairs, merge the runs of a check time's
circles and settle the circles compared sample by sample.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: circle centres per block of the certified search's band checks (bounds its memory)
BLOCK = 16384
#: longest outer run (samples) of a grazing or tangent circle compared sample by sample
MAX_DIRECT = 96


def direct_sets(
    samples_xy: FloatArray,
    xy: FloatArray,
    radius_m: float,
    sel_all: NDArray[np.intp],
    lo: NDArray[np.intp],
    count: NDArray[np.intp],
    first: NDArray[np.intp],
    last: NDArray[np.intp],
    ok: NDArray[np.bool_],
) -> None:
    """The centres ``sel_all``, each with all its samples (``samples_xy``: i's path) within the outer run ``lo``, ``lo +
    count``: the samples of that run inside the circle (the k-d tree's squared-distance test),
    settled (``ok``) when they are one run or none."""
    r2 = radius_m * radius_m
    n_s = len(samples_xy)
    for b0 in range(0, len(sel_all), BLOCK):
        sel = sel_all[b0 : b0 + BLOCK]
        steps = np.arange(int(count[sel].max()))
        idx = lo[sel][:, None] + steps[None, :]
        valid = steps[None, :] < count[sel][:, None]
        d2 = np.sum((samples_xy[np.minimum(idx, n_s - 1)] - xy[sel][:, None, :]) ** 2, axis=2)
        inside = valid & (d2 <= r2)
        n_in = inside.sum(axis=1)
        a = np.argmax(inside, axis=1)
        b = idx.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1)
        one = (n_in == 0) | (n_in == b - a + 1)
        some = one & (n_in > 0)
        first[sel[some]] = lo[sel][some] + a[some]
        last[sel[some]] = lo[sel][some] + b[some]
        ok[sel[one]] = True


def span(
    owner: NDArray[np.intp], sample: NDArray[np.intp], n: int, n_s: int
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """Per owner 0..n-1: lowest and highest sample and how many (n_s, -1, 0 for none)."""
    lo = np.full(n, n_s, dtype=np.intp)
    hi = np.full(n, -1, dtype=np.intp)
    np.minimum.at(lo, owner, sample)
    np.maximum.at(hi, owner, sample)
    return lo, hi, np.bincount(owner, minlength=n).astype(np.intp)


def merge_rows(
    first: NDArray[np.intp], last: NDArray[np.intp], rows_ok: NDArray[np.bool_]
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """Runs of the union of each row's one-run sets ([first, last], first > last: none) for
    the rows in ``rows_ok``: (row, first, last) by row, then by first. Sets that overlap or
    touch (consecutive indices) are one run, as in :func:`clotho_mission.timing.conflicts._runs`."""
    rows = np.nonzero(rows_ok)[0]
    f, ell = first[rows], last[rows]
    order = np.argsort(f, axis=1, kind="stable")
    f = np.take_along_axis(f, order, axis=1)
    ell = np.take_along_axis(ell, order, axis=1)
    present = f <= ell  # the empty sets sort last (first = n_s)
    reach = np.maximum.accumulate(np.where(present, ell, -1), axis=1)
    before = np.concatenate([np.full((len(rows), 1), -2, dtype=np.intp), reach[:, :-1]], axis=1)
    start = present & (f > before + 1)
    k = f.shape[1]
    pos = np.nonzero(present.ravel())[0]
    if len(pos) == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, empty
    starts = np.nonzero(start.ravel())[0]
    run = (np.cumsum(start.ravel()) - 1)[pos]
    ends = pos[np.concatenate([np.nonzero(np.diff(run))[0], [len(run) - 1]])]
    return rows[starts // k], f.ravel()[starts], reach.ravel()[ends]
