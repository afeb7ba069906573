"""Which pairs of aircraft can meet at all: a spatial index over the fleet's paths (pure).

A fleet of N aircraft has N (N - 1) / 2 pairs, and for 1000 aircraft nearly all of them never
come near each other. Every check that looks for small distances (the conflict episodes of the
deconfliction, the dense separation check, the start-time tolerance) first asks this module for
the pairs whose paths come within some distance, and leaves the others alone: they cannot be
closer than that distance at any time, whatever the timing.

Each path is sampled ``spacing_m`` apart at its cruise altitude and cut into pieces of
:data:`PIECE_SAMPLES` samples; a piece is a ball (the centre of its samples, the largest distance
from it to a sample plus ``spacing_m / 2``, since every point of the path lies within half a
spacing of a sample), so a piece holds every point of its stretch of path. A k-d tree over the
pieces of every path (scipy's cKDTree, 3-D) gives the pairs of pieces whose balls come within
``reach_m``: two paths (each at its constant altitude) that come within ``reach_m`` always have
such a pair, so no pair that can meet is missed; a few that cannot are kept.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from clotho_mission.geometry.path import Path

#: sampling of the paths for the index (m)
INDEX_SPACING_M = 5.0
#: samples per piece (a piece spans (PIECE_SAMPLES - 1) * spacing of path)
PIECE_SAMPLES = 8


def near_pairs(
    paths: Sequence[Path],
    altitudes_m: Sequence[float],
    reach_m: float,
    spacing_m: float = INDEX_SPACING_M,
) -> set[tuple[int, int]]:
    """Index pairs (i < j) of ``paths`` that may come within ``reach_m`` of each other in 3-D
    (module docstring); pairs that certainly do not are left out."""
    n = len(paths)
    if n < 2:
        return set()
    centres = []
    radii = []
    owner = []
    for k, (path, alt) in enumerate(zip(paths, altitudes_m, strict=True)):
        c, r = _pieces(path.sample_spacing(spacing_m).xy, spacing_m)
        centres.append(np.column_stack([c, np.full(len(c), float(alt))]))
        radii.append(r)
        owner.append(np.full(len(c), k, dtype=np.intp))
    xyz = np.concatenate(centres)
    rad = np.concatenate(radii)
    who = np.concatenate(owner)
    tree = cKDTree(xyz)
    hits: NDArray[np.intp] = tree.query_pairs(
        reach_m + 2.0 * float(rad.max()), output_type="ndarray"
    )
    if len(hits) == 0:
        return set()
    p, q = hits[:, 0], hits[:, 1]
    a, b = who[p], who[q]
    gap = np.linalg.norm(xyz[p] - xyz[q], axis=1) - rad[p] - rad[q]
    keep = (a != b) & (gap <= reach_m)
    lo, hi = np.minimum(a[keep], b[keep]), np.maximum(a[keep], b[keep])
    codes = np.unique(lo.astype(np.int64) * n + hi)
    return {(int(c // n), int(c % n)) for c in codes}


def _pieces(
    xy: NDArray[np.float64], spacing_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centres (P, 2) and radii (P,) of balls that hold consecutive runs of samples, each
    overlapping the next by one sample (so the path between two runs is covered too)."""
    step = PIECE_SAMPLES - 1
    starts = np.arange(0, max(len(xy) - 1, 1), step)
    idx = np.minimum(starts[:, None] + np.arange(PIECE_SAMPLES)[None, :], len(xy) - 1)
    pts = xy[idx]  # (P, PIECE_SAMPLES, 2)
    centre = 0.5 * (pts.min(axis=1) + pts.max(axis=1))
    radius = np.linalg.norm(pts - centre[:, None, :], axis=2).max(axis=1) + 0.5 * spacing_m
    return centre, radius


def neighbours(pairs: set[tuple[int, int]], n: int) -> list[set[int]]:
    """For each of ``n`` aircraft, the others it shares a pair with."""
    out: list[set[int]] = [set() for _ in range(n)]
    for i, j in pairs:
        out[i].add(j)
        out[j].add(i)
    return out
