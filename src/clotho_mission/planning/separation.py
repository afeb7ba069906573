"""A cheap, conservative test that small convex shapes (segments, triangles) miss the zones, run
before the exact shapely tests so that these only see the shapes that may meet a zone.

Each zone part is replaced by its convex hull (which contains it); a shape is *apart* from a hull
when an axis separates them (the separating axis theorem: for two convex polygons it suffices to
try the edge normals of both) by more than :data:`APART_M`, far beyond rounding. A shape apart
from every hull meets no zone, so the exact test would have said so: skipping it changes nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

#: a separation smaller than this (m) does not count (coordinates of a few km round at ~1e-12 m)
APART_M = 1e-6
#: shapes tested at once (memory: shapes x corners x hull vertices)
_CHUNK = 1 << 14


@dataclass(frozen=True)
class Hull:
    """One convex hull: vertices (m, 2), unit edge normals (m, 2) and the hull's extent on each."""

    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    #: the part is its hull (convex): then a shape that overlaps it on every axis meets it
    convex: bool = False


def hulls(parts: Sequence[Any]) -> list[Hull]:
    """The convex hulls of shapely geometries ``parts``."""
    out = []
    for part in parts:
        hull = shapely.convex_hull(part)
        if shapely.get_type_id(hull) != 3:  # not a polygon (degenerate part): never apart
            return []
        pts = np.asarray(hull.exterior.coords, dtype=float)[:-1]
        edge = np.roll(pts, -1, axis=0) - pts
        norm = np.hypot(edge[:, 0], edge[:, 1])
        keep = norm > 0
        normals = np.stack([-edge[keep, 1], edge[keep, 0]], axis=-1) / norm[keep, None]
        proj = pts @ normals.T
        convex = bool(shapely.equals(hull, part))
        out.append(Hull(pts, normals, proj.min(axis=0), proj.max(axis=0), convex))
    return out


def apart(shapes: NDArray[np.float64], hull_set: Sequence[Hull]) -> NDArray[np.bool_]:
    """Which convex shapes (n, v, 2): v corners, v = 2 a segment, are separated from every hull
    by more than APART_M (so meet none of the parts). False where unsure."""
    return separation(shapes, hull_set)[0]


def separation(
    shapes: NDArray[np.float64], hull_set: Sequence[Hull]
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(apart, meets) per convex shape (n, v, 2): apart from every hull (:func:`apart`), or
    overlapping a convex part by more than APART_M on every axis (so it meets that part, by the
    separating axis theorem); both False where unsure."""
    n = shapes.shape[0]
    out = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    if not hull_set:
        return out
    for lo in range(0, n, _CHUNK):
        sl = slice(lo, lo + _CHUNK)
        out[0][sl], out[1][sl] = _separation(shapes[sl], hull_set)
    return out


def _separation(
    shapes: NDArray[np.float64], hull_set: Sequence[Hull]
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    # corner-major (v, n) layout: every min / max runs across a few rows, elementwise
    x, y = np.ascontiguousarray(shapes[..., 0].T), np.ascontiguousarray(shapes[..., 1].T)
    v = x.shape[0]
    ex, ey = np.roll(x, -1, axis=0) - x, np.roll(y, -1, axis=0) - y
    norm = np.hypot(ex, ey)
    with np.errstate(divide="ignore", invalid="ignore"):
        # unit normals of the shapes' edges (a zero-length edge gives NaN, which never separates)
        nx, ny = -ey / norm, ex / norm
    own_lo = own_hi = nx * x[0] + ny * y[0]
    for w in range(1, v):
        on = nx * x[w] + ny * y[w]
        own_lo, own_hi = np.fmin(own_lo, on), np.fmax(own_hi, on)
    result = np.ones(x.shape[1], dtype=bool)
    meets = np.zeros(x.shape[1], dtype=bool)
    for hull in hull_set:
        hx, hy = hull.normals[:, :1], hull.normals[:, 1:]  # (m, 1)
        p_lo = p_hi = hx * x[0] + hy * y[0]  # (m, n): the shapes' corners on the hull's normals
        for c in range(1, v):
            on = hx * x[c] + hy * y[c]
            p_lo, p_hi = np.minimum(p_lo, on), np.maximum(p_hi, on)
        sep = np.any(
            (p_hi < hull.lo[:, None] - APART_M) | (p_lo > hull.hi[:, None] + APART_M), axis=0
        )
        deep = np.all(
            (p_hi > hull.lo[:, None] + APART_M) & (p_lo < hull.hi[:, None] - APART_M), axis=0
        )
        h_lo = h_hi = nx * hull.points[0, 0] + ny * hull.points[0, 1]  # (v, n): the hull on theirs
        for px, py in hull.points[1:]:
            on = nx * px + ny * py
            h_lo, h_hi = np.minimum(h_lo, on), np.maximum(h_hi, on)
        sep |= np.any((h_hi < own_lo - APART_M) | (h_lo > own_hi + APART_M), axis=0)
        result &= sep
        if hull.convex:
            # a NaN normal (zero-length edge) never counts as overlap
            deep &= np.all((h_hi > own_lo + APART_M) & (h_lo < own_hi - APART_M), axis=0)
            meets |= deep
    return result, meets
