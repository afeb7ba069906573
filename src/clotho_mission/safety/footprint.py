"""Footprints of occupied airspace: rings (loiters) and lanes (corridors), with closed-form
point distances and, for comparing two footprints, their shapely geometry."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Ring:
    """The ring between two radii round a centre (ENU m): a loiter flown within its band."""

    east_m: float
    north_m: float
    inner_m: float
    outer_m: float


@dataclass(frozen=True)
class Lane:
    """A polyline (ENU m) widened by ``half_width_m`` either side: a corridor."""

    east_m: tuple[float, ...]
    north_m: tuple[float, ...]
    half_width_m: float


Part = Ring | Lane


def annulus(east_m: float, north_m: float, radius_m: float, band_m: float) -> Ring:
    """The ring ``radius +- band`` around a centre (a disc when the band reaches the centre)."""
    return Ring(float(east_m), float(north_m), max(abs(radius_m) - band_m, 0.0),
                abs(radius_m) + band_m)


def part_distance_m(part: Part, e: FloatArray, n: FloatArray) -> FloatArray:
    if isinstance(part, Ring):
        r = np.hypot(e - part.east_m, n - part.north_m)
        return np.maximum(0.0, np.maximum(r - part.outer_m, part.inner_m - r))
    xs, ys = np.asarray(part.east_m), np.asarray(part.north_m)
    if len(xs) == 1:
        return np.maximum(0.0, np.hypot(e - xs[0], n - ys[0]) - part.half_width_m)
    x0, y0, dx, dy = xs[:-1], ys[:-1], np.diff(xs), np.diff(ys)
    length2 = np.maximum(dx * dx + dy * dy, 1e-12)
    f = np.clip(((e[:, None] - x0) * dx + (n[:, None] - y0) * dy) / length2, 0.0, 1.0)
    d = np.hypot(e[:, None] - (x0 + f * dx), n[:, None] - (y0 + f * dy)).min(axis=1)
    return np.maximum(0.0, d - part.half_width_m)


@lru_cache(maxsize=1024)
def footprint_geometry(parts: tuple[Part, ...]) -> Any:
    shapes = []
    for p in parts:
        if isinstance(p, Ring):
            centre = shapely.Point(p.east_m, p.north_m)
            outer = shapely.buffer(centre, p.outer_m, quad_segs=32)
            shapes.append(
                outer
                if p.inner_m <= 0
                else shapely.difference(outer, shapely.buffer(centre, p.inner_m, quad_segs=32))
            )
        else:
            line = (
                shapely.Point(p.east_m[0], p.north_m[0])
                if len(p.east_m) == 1
                else shapely.LineString(list(zip(p.east_m, p.north_m)))
            )
            shapes.append(shapely.buffer(line, p.half_width_m))
    return shapely.union_all(shapes)


def lane(points: Sequence[tuple[float, float]], half_width_m: float) -> Lane:
    return Lane(
        tuple(float(p[0]) for p in points), tuple(float(p[1]) for p in points), half_width_m
    )
