"""Conflict episodes between a lower-priority aircraft i and a fixed higher-priority one j
(paper eqs. 11-13).

At each check time t, j sits at P_j(t) and its safety circle covers zero or more arc-length
intervals [s1(t), s2(t)] of i's path; i must be outside them (eq. 13). Intervals that overlap from
one check time to the next belong to one *episode*, and an episode gets one binary in the
optimiser (eq. 14): i passes ahead of it (s >= s2 throughout) or behind (s <= s1 throughout).
Because s_i(t) is continuous, i cannot switch sides inside an episode without entering the
circle, so one binary per episode loses nothing. Intervals that split or merge are kept in one
episode (conservative: i passes both pieces on the same side).

Time step and radius (the conservative alternative to the paper's eps rule):
* 3-D: with an altitude difference dz < R_safe the horizontal radius is R_h = sqrt(R^2 - dz^2);
  with dz >= R_safe the pair never conflicts.
* The circle radius is inflated to R' = R_h + eps * R_safe and the check times are
  dt_c <= 2 eps R_safe / (v_i,max + v_j,max) apart. The horizontal distance between the two
  changes at most (v_i,max + v_j,max) per second, so being at least R' apart at every check time
  keeps them at least R_h apart (3-D distance >= R_safe) at every instant in between.
* i's path is sampled every ``ds`` metres; each interval is widened to the neighbouring samples
  outside the circle, so the true interval is always inside the reported one. A chord of i's path
  that dips into the circle between two samples without a sample inside is shallower than
  ds^2 / (8 R'), far less than the eps * R_safe margin.
The dense check in :mod:`clotho_mission.timing.verify` confirms all of this on every plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from clotho_mission.geometry.path import Path
from clotho_mission.timing import circle_sets
from clotho_mission.timing.run_sets import merge_rows
from clotho_mission.timing.trajectory import Trajectory

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: step of the coarse pass over the other's flight (s): positions this far apart in time are at
#: most v_max * step apart, which the coarse pass adds to the radius
COARSE_STEP_S = 1.0


@dataclass(frozen=True, eq=False)
class ConflictEpisode:
    """One episode of j's safety circle over i's path: at check times ``t_s`` the arc-length
    interval [``s1_m``, ``s2_m``] of i's path is forbidden (eq. 13)."""

    other: str
    index: int
    t_s: FloatArray
    s1_m: FloatArray
    s2_m: FloatArray

    @property
    def window_s(self) -> tuple[float, float]:
        return (float(self.t_s[0]), float(self.t_s[-1]))

    @property
    def s_range_m(self) -> tuple[float, float]:
        return (float(self.s1_m.min()), float(self.s2_m.max()))


@dataclass(frozen=True, eq=False)
class PathIndex:
    """i's path densely sampled, with a k-d tree over the samples for circle queries."""

    path: Path
    s_m: FloatArray
    xy: FloatArray
    tree: cKDTree

    @staticmethod
    def build(path: Path, spacing_m: float = 0.5) -> PathIndex:
        samples = path.sample_spacing(spacing_m)
        return PathIndex(path, samples.s_m, samples.xy, cKDTree(samples.xy))


def check_step_s(eps_safe: float, safety_m: float, v_max_i: float, v_max_j: float) -> float:
    """Largest check step for which the eps * R_safe inflation stays conservative."""
    return 2.0 * eps_safe * safety_m / (v_max_i + v_max_j)


def horizontal_radius_m(safety_m: float, dz_m: float) -> float | None:
    """R_h = sqrt(R^2 - dz^2), or None when the altitude difference alone separates the pair."""
    if abs(dz_m) >= safety_m:
        return None
    return math.sqrt(safety_m * safety_m - dz_m * dz_m)


def coarse_track(path: Path, traj: Trajectory) -> tuple[FloatArray, FloatArray]:
    """The times and positions of :func:`find_episodes`'s coarse pass over a flight: every
    COARSE_STEP_S or a little less, from its first knot to its last."""
    t0, t1 = float(traj.t_s[0]), float(traj.t_s[-1])
    steps = max(1, int(math.ceil((t1 - t0) / COARSE_STEP_S)))
    t_coarse = np.linspace(t0, t1, steps + 1)
    return t_coarse, traj.positions(path, t_coarse).xy


def find_episodes(
    index: PathIndex,
    other_id: str,
    other_path: Path,
    other_traj: Trajectory,
    *,
    radius_m: float,
    check_times_s: FloatArray,
    time_buffer_s: float = 0.0,
    coarse: tuple[FloatArray, FloatArray] | None = None,
) -> list[ConflictEpisode]:
    """Episodes where the circle of ``radius_m`` (already inflated) around the other aircraft covers
    part of i's path, at ``check_times_s`` (only those inside the other's flight are used).

    With ``time_buffer_s`` > 0 the forbidden region at t is swept by the circle over every position
    the other aircraft takes in [t - buffer, t + buffer], so the plan stays separated when the two
    start up to that much apart in time. The sweep is sampled with circle centres at most a
    quarter radius apart, whose union covers the swept band to within 0.8 % of the radius.
    ``coarse``: :func:`coarse_track` of the other aircraft, when the caller keeps it for all
    the other's pairs (else computed here).
    """
    first, last = other_traj.t_s[0] - time_buffer_s, other_traj.t_s[-1] + time_buffer_s
    t_all = check_times_s[(check_times_s >= first) & (check_times_s <= last)]
    if len(t_all) == 0:
        return []
    v_top = max(float(np.max(np.abs(other_traj.v_ms))), 1e-9)
    # coarse pass: the other's positions every COARSE_STEP_S; only check times within the buffer
    # (plus half a step) of a moment it is near i's path can have the circle over the path
    t0, t1 = float(other_traj.t_s[0]), float(other_traj.t_s[-1])
    t_coarse, xy_coarse = coarse_track(other_path, other_traj) if coarse is None else coarse
    d_coarse, _ = index.tree.query(
        xy_coarse,
        k=1,
        distance_upper_bound=radius_m + v_top * COARSE_STEP_S,
    )
    hot = t_coarse[np.isfinite(d_coarse)]
    if len(hot) == 0:
        return []
    reach_s = time_buffer_s + COARSE_STEP_S
    k = np.clip(np.searchsorted(hot, t_all), 1, len(hot) - 1) if len(hot) > 1 else None
    if k is None:
        gap = np.abs(t_all - hot[0])
    else:
        gap = np.minimum(np.abs(t_all - hot[k - 1]), np.abs(t_all - hot[k]))
    kept = np.nonzero(gap <= reach_s)[0]
    if len(kept) == 0:
        return []
    t = t_all[kept]
    offsets = np.zeros(1)
    if time_buffer_s > 0:
        n = int(math.ceil(2.0 * time_buffer_s * v_top / (0.25 * radius_m)))
        offsets = np.linspace(-time_buffer_s, time_buffer_s, max(n, 1) + 1)
    when = np.clip(t[:, None] + offsets[None, :], t0, t1)
    sigma = other_traj.s_at(when.ravel())  # the centres: other_path.sample(sigma)
    k = len(offsets)
    run_row, first_idx, last_idx = _circle_runs(index, other_path, sigma, k, radius_m)
    if len(run_row) == 0:
        return []
    # rows with a run have the circle over i's path; the others are dropped
    hit = np.zeros(len(t), dtype=bool)
    hit[run_row] = True
    t_hit = t[hit]
    # indices among all check times: adjacency decides which intervals form one episode
    hit_index = kept[np.nonzero(hit)[0]]
    run_row = (np.cumsum(hit) - 1)[run_row]
    last = len(index.s_m) - 1
    # widen to the neighbouring samples outside the circle (the true crossing lies between)
    lo = index.s_m[np.maximum(first_idx - 1, 0)]
    hi = index.s_m[np.minimum(last_idx + 1, last)]
    return _link_runs(other_id, t_hit, hit_index, run_row, lo, hi)


#: arc-length step (m) at which the certified search (:mod:`clotho_mission.timing.circle_sets`)
#: tabulates the other's path; None: every circle goes through the pair search
#: (:func:`_pair_runs`), as before the certified search
CERTIFY_STEP_M: float | None = 2.0
#: False: no row of the start-time sweep is settled from the table alone (every circle is
#: settled one by one, as before :func:`clotho_mission.timing.circle_sets.sweep_rows`)
SWEEP_ROWS = True
_centre_sets = circle_sets.centre_sets


def _circle_runs(
    index: PathIndex,
    other_path: Path,
    sigma: FloatArray,
    k: int,
    radius_m: float,
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """(row, first, last) of every run of i's samples within ``radius_m`` of some circle of a row
    (``k`` consecutive centres, at arc lengths ``sigma`` of the other's path, per row), by row,
    then by index: the runs the pair search finds. The certified search settles most rows of a
    sweep from its table alone (:func:`~clotho_mission.timing.circle_sets.sweep_rows`), most
    circles of the other rows one by one, and leaves only the rest to the pair search."""
    n_rows = len(sigma) // k
    if CERTIFY_STEP_M is None:
        return _pair_runs(index, other_path.sample(sigma).xy, k, radius_m, np.arange(n_rows))
    n_s = len(index.s_m)
    tab = circle_sets.build_table(index.tree, n_s, other_path, sigma, radius_m, CERTIFY_STEP_M)

    def exact(sel: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.intp], BoolArray]:
        return _centre_sets(index.xy, tab, sel, other_path.sample(sigma[sel]).xy, radius_m)

    if SWEEP_ROWS and k >= 3:
        rr, ff, ll, rows = circle_sets.sweep_rows(tab, sigma, k, n_s, exact)
        if len(rows) == 0:
            return rr, ff, ll
    else:
        empty = np.zeros(0, dtype=np.intp)
        rr, ff, ll, rows = empty, empty, empty, np.arange(n_rows)
    # the other rows circle by circle: their centres renumbered from 0
    sel = (rows[:, None] * k + np.arange(k)[None, :]).ravel()
    xy = other_path.sample(sigma[sel]).xy
    first, last, ok = _centre_sets(index.xy, tab, sel, xy, radius_m)
    ok_rows: BoolArray = np.asarray(ok.reshape(len(rows), k).all(axis=1))
    mr, mf, ml = merge_rows(first.reshape(len(rows), k), last.reshape(len(rows), k), ok_rows)
    bad = np.nonzero(~ok_rows)[0]
    parts = [(rr, ff, ll), (rows[mr], mf, ml)]
    if len(bad):
        br, bf, bl = _mixed_rows(index, xy, k, radius_m, bad, first, last, ok)
        parts.append((rows[br], bf, bl))
    rr = np.concatenate([p[0] for p in parts])
    ff = np.concatenate([p[1] for p in parts])
    ll = np.concatenate([p[2] for p in parts])
    order = np.lexsort((ff, rr))
    return rr[order], ff[order], ll[order]


def _mixed_rows(
    index: PathIndex,
    xy: FloatArray,
    k: int,
    radius_m: float,
    rows: NDArray[np.intp],
    first: NDArray[np.intp],
    last: NDArray[np.intp],
    ok: BoolArray,
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """The runs of ``rows``, each with some circle the certified search did not settle: the
    settled circles' runs and the pair search of the others (one interval per pair), merged
    row by row where they overlap or touch."""
    centre = rows[:, None] * k + np.arange(k)[None, :]
    row_of = np.broadcast_to(rows[:, None], centre.shape)
    settled = ok[centre]
    sc, srow = centre[settled], row_of[settled]
    some = first[sc] <= last[sc]
    uc, urow = centre[~settled], row_of[~settled]
    pairs = cKDTree(xy[uc]).sparse_distance_matrix(index.tree, radius_m, output_type="ndarray")
    r = np.concatenate([srow[some], urow[pairs["i"]]]).astype(np.int64)
    f = np.concatenate([first[sc][some], pairs["j"]]).astype(np.int64)
    ell = np.concatenate([last[sc][some], pairs["j"]]).astype(np.int64)
    if len(r) == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, empty
    order = np.lexsort((f, r))
    r, f, ell = r[order], f[order], ell[order]
    # the furthest index reached so far in the row (a later row's keys are all larger)
    big = np.int64(len(index.s_m) + 2)
    reach = np.maximum.accumulate(ell + r * big) - r * big
    new = np.ones(len(r), dtype=bool)
    new[1:] = (r[1:] != r[:-1]) | (f[1:] > reach[:-1] + 1)
    starts = np.nonzero(new)[0]
    ends = np.concatenate([starts[1:], [len(r)]]) - 1
    return r[starts].astype(np.intp), f[starts].astype(np.intp), reach[ends].astype(np.intp)


def _pair_runs(
    index: PathIndex, xy: FloatArray, k: int, radius_m: float, rows: NDArray[np.intp]
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """The runs of ``rows``: every (circle, sample) pair at most ``radius_m`` apart, as arrays
    (a k-d tree over the circle centres against i's: no Python list per circle)."""
    empty = np.zeros(0, dtype=np.intp)
    if len(rows) == 0:
        return empty, empty, empty
    centres = xy[(rows[:, None] * k + np.arange(k)[None, :]).ravel()]
    pairs = cKDTree(centres).sparse_distance_matrix(index.tree, radius_m, output_type="ndarray")
    if len(pairs) == 0:
        return empty, empty, empty
    local = pairs["i"] // k
    present = np.bincount(local, minlength=len(rows)) > 0
    rank = np.cumsum(present) - 1
    run_row, first, last = _runs(rank[local], pairs["j"], int(present.sum()))
    return rows[np.nonzero(present)[0]][run_row], first, last


def _certified_sets(
    index: PathIndex,
    other_path: Path,
    sigma: FloatArray,
    xy: FloatArray,
    radius_m: float,
    step_m: float,
) -> tuple[NDArray[np.intp], NDArray[np.intp], BoolArray]:
    """Every centre's set settled one by one (:func:`clotho_mission.timing.circle_sets.centre_sets`
    with the table of ``step_m``): first, last and whether certified, per centre."""
    tab = circle_sets.build_table(index.tree, len(index.s_m), other_path, sigma, radius_m, step_m)
    return circle_sets.centre_sets(index.xy, tab, np.arange(len(sigma)), xy, radius_m)


#: largest (check times x samples) table :func:`_runs` marks; beyond it, a sort
_MAX_TABLE = 20_000_000


def _runs(
    row: NDArray[np.intp], sample: NDArray[np.intp], n_rows: int
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """Runs of consecutive sample indices in the union of ``sample`` per ``row``: (row, first,
    last) of each run, by row, then by index. One run per interval of i's path inside the
    circles of a check time.

    The marked table is banded: each row's columns start at that row's lowest sample, so its
    width is the widest row's span, not the whole stretch of i's path the other aircraft covers
    over time (a trailing aircraft on one lane: a narrow band that drifts along the path)."""
    j0 = np.full(n_rows, np.iinfo(np.intp).max, dtype=np.intp)
    np.minimum.at(j0, row, sample)
    band = sample - j0[row]
    width = int(band.max()) + 2  # one spare column: no run continues into the next row
    if n_rows * width <= _MAX_TABLE:
        table = np.zeros((n_rows, width), dtype=np.int8)
        table[row, band] = 1
        edge = np.diff(table.ravel(), prepend=np.int8(0))
        start = np.nonzero(edge == 1)[0]
        end = np.nonzero(edge == -1)[0] - 1  # every run ends before the spare column
        run_row = start // width
        return run_row, start % width + j0[run_row], end % width + j0[run_row]
    n = int(sample.max()) + 1
    codes = np.unique(row.astype(np.int64) * n + sample)
    r, idx = (codes // n).astype(np.intp), (codes % n).astype(np.intp)
    new_run = np.ones(len(idx), dtype=bool)
    new_run[1:] = (r[1:] != r[:-1]) | (np.diff(idx) != 1)
    starts = np.nonzero(new_run)[0]
    ends = np.concatenate([starts[1:], [len(idx)]]) - 1
    return r[starts], idx[starts], idx[ends]


def _link_runs(
    other_id: str,
    t_hit: FloatArray,
    hit_index: NDArray[np.intp],
    run_row: NDArray[np.intp],
    lo: FloatArray,
    hi: FloatArray,
) -> list[ConflictEpisode]:
    """Group the intervals into episodes: intervals at adjacent check times that overlap in s
    are one episode (union-find). A check time with no interval ends every episode: the circle
    has left i's path, and i may pass the next one on either side."""
    n = len(run_row)
    if n == len(t_hit):
        # one run per hit row (a trailing aircraft, most crossings): the union-find's episodes
        # are the chains of linked runs, each rooted at its first, in time order
        linked = (np.diff(hit_index) == 1) & (lo[1:] <= hi[:-1]) & (lo[:-1] <= hi[1:])
        starts = np.concatenate([[0], np.nonzero(~linked)[0] + 1])
        ends = np.concatenate([starts[1:], [n]])
        return [
            ConflictEpisode(other_id, number, t_hit[a:b].copy(), lo[a:b].copy(), hi[a:b].copy())
            for number, (a, b) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True))
        ]
    return _link_union_find(other_id, t_hit, hit_index, run_row, lo, hi)


def _link_union_find(
    other_id: str,
    t_hit: FloatArray,
    hit_index: NDArray[np.intp],
    run_row: NDArray[np.intp],
    lo: FloatArray,
    hi: FloatArray,
) -> list[ConflictEpisode]:
    """:func:`_link_runs` for any number of runs per row: a union-find over the links."""
    n = len(run_row)
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    # runs grouped by row (rows are sorted); link overlapping runs of adjacent hit rows
    row_start = np.searchsorted(run_row, np.arange(len(t_hit)))
    row_end = np.searchsorted(run_row, np.arange(len(t_hit)), side="right")
    for r in range(len(t_hit) - 1):
        if hit_index[r + 1] != hit_index[r] + 1:
            continue
        a0, a1 = row_start[r], row_end[r]
        b0, b1 = row_start[r + 1], row_end[r + 1]
        for a in range(a0, a1):
            for b in range(b0, b1):
                if lo[b] <= hi[a] and lo[a] <= hi[b]:
                    ra, rb = find(a), find(b)
                    if ra != rb:
                        parent[rb] = ra
    roots = np.array([find(a) for a in range(n)], dtype=np.intp)
    episodes: list[ConflictEpisode] = []
    order = sorted(set(roots.tolist()), key=lambda r: (float(t_hit[run_row[r]]), float(lo[r])))
    for number, root in enumerate(order):
        members = np.nonzero(roots == root)[0]
        rows = run_row[members]
        # one constraint per check time: below the lowest piece or above the highest
        uniq, inv = np.unique(rows, return_inverse=True)
        s1 = np.full(len(uniq), np.inf)
        s2 = np.full(len(uniq), -np.inf)
        np.minimum.at(s1, inv, lo[members])
        np.maximum.at(s2, inv, hi[members])
        episodes.append(ConflictEpisode(other_id, number, t_hit[uniq], s1, s2))
    return episodes
