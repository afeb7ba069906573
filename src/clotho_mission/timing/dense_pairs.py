"""The separation check of :mod:`clotho_mission.timing.verify`: every pair's (or every near
pair's) minimum 3-D distance on a common time grid, refined around its close approaches (pure).

Every pair's 3-D distance on a common time grid at most 0.05 s apart, finer when the fastest
closing speed would move the pair more than 1 m between samples; every local minimum that comes
within that sampling error of R_safe (and each pair's global minimum) is then refined on a grid
100 times finer. Pairs are compared while both are on their paths (0 <= t <= the earlier
arrival). With ``spawn`` (a helper the caller offers, e.g. a forked child on an idle core) the
later blocks of pairs are checked there meanwhile; each block's figures are those of the same
block checked here, so the list is the same either way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.path import Path
from clotho_mission.geometry.proximity import separation_m
from clotho_mission.timing.helper import Spawn
from clotho_mission.timing.pairs import near_pairs
from clotho_mission.timing.trajectory import Trajectory

FloatArray = NDArray[np.float64]

#: fleets up to this size list every pair's minimum distance; larger ones only the pairs whose
#: paths come within PAIR_REACH_FACTOR * R_safe (N (N - 1) / 2 pairs is 500,000 for 1000 aircraft)
ALL_PAIRS_UP_TO = 50
PAIR_REACH_FACTOR = 5.0


@dataclass(frozen=True)
class PairSeparation:
    """A pair's minimum 3-D distance, when and where (midpoint of the two aircraft, ENU)."""

    a: str
    b: str
    min_m: float
    t_s: float
    place_en_m: tuple[float, float]


def separation(
    items: Sequence[tuple[str, Path, Trajectory, float]],
    safety_distance_m: float,
    max_step_s: float = 0.05,
    reach_m: float | None = None,
    spawn: Spawn | None = None,
) -> list[PairSeparation]:
    """Dense minimum 3-D distance of pairs; ``items`` are (id, path, trajectory, altitude).

    ``reach_m`` None: every pair, in input order. A distance: only the pairs whose paths come
    within it (:func:`clotho_mission.timing.pairs.near_pairs`, a spatial index); every other pair
    is farther apart than ``reach_m`` at all times, so no pair closer than that is left out.
    ``spawn``: a helper checks the later half of the blocks of pairs meanwhile (module docstring).
    """
    if len(items) < 2:
        return []
    v_top = max(float(np.max(np.abs(t.v_ms))) for _, _, t, _ in items)
    dt = min(max_step_s, 1.0 / max(2.0 * v_top, 1e-9))
    t_end = max(t.arrival_s for _, _, t, _ in items)
    grid = np.arange(0.0, t_end + dt, dt)
    alt = np.array([a for _, _, _, a in items])
    arrival = np.array([t.arrival_s for _, _, t, _ in items])
    if reach_m is None:
        pairs = [(i, j) for i in range(len(items)) for j in range(i + 1, len(items))]
    else:
        pairs = sorted(near_pairs([p for _, p, _, _ in items], list(alt), reach_m))
    slack = 2.0 * v_top * dt  # the most the distance can drop between two samples

    def blocks(first: int, stop: int) -> list[PairSeparation]:
        """The pairs of blocks first..stop-1."""
        return _blocks(items, pairs, grid, dt, alt, arrival, slack, safety_distance_m, first, stop)

    n_blocks = -(-len(pairs) // _REFINE_BLOCK)
    if spawn is None or n_blocks < SPLIT_FROM_BLOCKS:
        return blocks(0, n_blocks)
    half = n_blocks // 2
    later = spawn(lambda: blocks(half, n_blocks))
    try:
        out = blocks(0, half)
    except BaseException:
        later.close()  # not left running behind the error
        raise
    return out + later.result()


def _blocks(
    items: Sequence[tuple[str, Path, Trajectory, float]],
    pairs: list[tuple[int, int]],
    grid: FloatArray,
    dt: float,
    alt: FloatArray,
    arrival: FloatArray,
    slack: float,
    safety_distance_m: float,
    first: int,
    stop: int,
) -> list[PairSeparation]:
    """:func:`separation` of the blocks of pairs ``first`` to ``stop`` - 1 (of _REFINE_BLOCK)."""
    # each aircraft's positions on the common grid while it flies (the grid's prefix)
    pos: dict[int, FloatArray] = {}

    def positions(k: int) -> FloatArray:
        if k not in pos:
            _, path, traj, _ = items[k]
            n = int(np.searchsorted(grid, arrival[k] + 1e-9, side="right"))
            pos[k] = traj.positions(path, grid[:n]).xy
        return pos[k]

    out: list[PairSeparation] = []
    for b0 in range(first * _REFINE_BLOCK, min(stop * _REFINE_BLOCK, len(pairs)), _REFINE_BLOCK):
        block = []
        for i, jj in pairs[b0 : b0 + _REFINE_BLOCK]:
            n_valid = int(np.searchsorted(grid, min(arrival[i], arrival[jj]) + 1e-9, side="right"))
            if n_valid == 0:
                continue
            dr = separation_m(positions(jj)[:n_valid], positions(i)[:n_valid], alt[jj], alt[i])
            k_min = int(np.argmin(dr))
            cand = {k_min}
            low = np.nonzero(dr < safety_distance_m + slack)[0]
            if len(low):
                inner = low[(low > 0) & (low < n_valid - 1)]
                local = inner[(dr[inner] <= dr[inner - 1]) & (dr[inner] <= dr[inner + 1])]
                cand.update(int(x) for x in local)
                cand.update(int(x) for x in low[[0, -1]])
            t_lim = min(arrival[i], arrival[jj])
            fine = np.stack(
                [
                    np.linspace(max(grid[k] - dt, 0.0), min(grid[k] + dt, t_lim), 201)
                    for k in sorted(cand)
                ]
            )
            block.append((i, jj, fine))
        out += _refine(items, alt, block)
    return out


#: pairs whose fine grids are sampled together (each aircraft's positions in one call)
_REFINE_BLOCK = 2000
#: with a helper, lists of at least this many blocks of pairs are checked half there
SPLIT_FROM_BLOCKS = 4


def _refine(
    items: Sequence[tuple[str, Path, Trajectory, float]],
    alt: FloatArray,
    block: list[tuple[int, int, FloatArray]],
) -> list[PairSeparation]:
    """Each pair's closest approach on its candidates' fine grids (``fine``: one row per
    candidate, in time order): the first strict minimum over the rows. Every aircraft is
    sampled at all its pairs' fine times in one call (positions are computed point by point,
    so they are those of one call per pair)."""
    times: dict[int, list[FloatArray]] = {}
    used: dict[int, int] = {}
    at: list[tuple[int, int]] = []  # per pair: where its i and its j times start
    for i, jj, fine in block:
        at.append((used.get(i, 0), used.get(jj, 0)))
        for k in (i, jj):
            times.setdefault(k, []).append(fine.ravel())
            used[k] = used.get(k, 0) + fine.size
    xy = {}
    for k, parts in times.items():
        _, path, traj, _ = items[k]
        xy[k] = traj.positions(path, np.concatenate(parts)).xy
    out = []
    for (i, jj, fine), (a_i, a_j) in zip(block, at, strict=True):
        size = fine.size
        xi = xy[i][a_i : a_i + size]
        xj = xy[jj][a_j : a_j + size]
        df = separation_m(xi, xj, alt[i], alt[jj]).reshape(fine.shape)
        best = (math.inf, 0.0, (0.0, 0.0))
        for row in range(len(fine)):
            m = int(np.argmin(df[row]))
            if df[row, m] < best[0]:
                w = row * fine.shape[1] + m
                mid = 0.5 * (xi[w] + xj[w])
                best = (float(df[row, m]), float(fine[row, m]), (float(mid[0]), float(mid[1])))
        out.append(PairSeparation(items[i][0], items[jj][0], best[0], best[1], best[2]))
    return out


def fleet_separation(
    items: Sequence[tuple[str, Path, Trajectory, float]],
    safety_distance_m: float,
    max_step_s: float = 0.05,
    spawn: Spawn | None = None,
) -> list[PairSeparation]:
    """The pairs a report lists: every pair of a fleet of up to :data:`ALL_PAIRS_UP_TO`
    aircraft; for larger fleets the pairs whose paths come within :data:`PAIR_REACH_FACTOR`
    R_safe, the reach doubled until some pair is listed that close (so the fleet's closest pair
    is always among them, and every pair that loses R_safe)."""
    if len(items) <= ALL_PAIRS_UP_TO:
        return separation(items, safety_distance_m, max_step_s, spawn=spawn)
    reach = PAIR_REACH_FACTOR * safety_distance_m
    while True:
        pairs = separation(items, safety_distance_m, max_step_s, reach, spawn)
        if any(p.min_m <= reach for p in pairs) or reach > 1e6:
            return pairs
        reach *= 2.0
