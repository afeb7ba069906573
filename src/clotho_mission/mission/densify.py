"""Densification: where on the planned curve the mission's waypoints go (pure, vectorised).

The autopilot flies straight legs between waypoints, so the waypoints are placed so that every leg
stays within a tolerance ``tol`` of the planned curve and clear of the (grown) no-fly zones:

1. Mandatory waypoints: the start A, the goal B, both ends of every straight segment (a straight
   needs no waypoint inside it), and any extra arc lengths the caller requires (speed changes).
2. Between consecutive mandatory stations on curved segments, waypoints equidistribute
   w(s) = sqrt(|kappa(s)| / (8 tol)): a chord of arc length c on curvature kappa has a sagitta of
   about kappa c^2 / 8 (exactly R (1 - cos(c / 2R)) on an arc, which is smaller), so legs with
   int w ds <= 1 deviate by at most about ``tol``. On a circular arc of radius R this gives legs of
   sqrt(8 tol R) (79 m for R = 260 m, tol = 3 m). The count n = ceil(int w ds) grows by one until
   the exact check below passes for every leg of the run, so the legs stay evenly balanced.
3. Exact check: every leg's deviation is the largest distance of the densely sampled curve
   (:data:`SAMPLE_STEP_M` apart, so the sampled maximum is within kappa step^2 / 8 < 1e-4 m of the
   true one) from the leg's segment, computed for all legs at once; a leg above ``tol`` is split at
   its middle (by arc length) until none is.
4. Zones: a leg whose intersection with the grown zones is longer than :data:`CUT_TOL_M` (chords
   inside a turn that wraps a zone corner) is split the same way, down to :data:`MIN_LEG_M`.
5. Spacing: no leg is split below ``min_leg_m`` (the caller's minimum waypoint spacing at the
   vehicle's top planned speed, :func:`clotho_mission.mission.sequencing.densify_min_leg_m`:
   the autopilot completes one waypoint per navigation update, so shorter legs are skipped, not
   flown), and a waypoint closer than that to its neighbour is dropped unless the caller requires
   it (A, B, speed changes). Dropping a station within ``min_leg_m`` (15 m at 25 m/s) of another
   on a curve of radius R adds about ``min_leg_m^2 / 2R`` to a leg's deviation (0.4 m at R = 260 m);
   the deviations reported are those of the final legs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from clotho_mission.geometry.path import Path, PathSamples

FloatArray = NDArray[np.float64]

#: spacing of the curve samples used to measure leg deviations (m)
SAMPLE_STEP_M = 0.5
#: a leg may overlap a grown zone by this length before it counts as cutting into it (m)
CUT_TOL_M = 1e-3
#: legs are not split below this length (m); a cut that remains is reported, not hidden
MIN_LEG_M = 1.0
#: waypoints closer than this along the path are merged (m)
MIN_GAP_M = 1e-2
#: the planner's zone growth (planning.clearance.grow): mitred buffer, mitre limit 10
MITRE_LIMIT = 10.0


@dataclass(frozen=True)
class Densified:
    """Waypoints at arc lengths ``s_m`` (first 0, last the path length) with their positions,
    each leg's deviation from the curve and its clearance from the grown zones."""

    s_m: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    leg_deviation_m: FloatArray
    leg_clearance_m: FloatArray  # inf without zones; negative = depth of a cut into a zone

    @property
    def max_deviation_m(self) -> float:
        return float(self.leg_deviation_m.max()) if len(self.leg_deviation_m) else 0.0

    @property
    def min_clearance_m(self) -> float:
        return float(self.leg_clearance_m.min()) if len(self.leg_clearance_m) else float("inf")


def grown_zone_union(zones: Sequence[Any], margin_m: float = 0.0) -> Any | None:
    """The union of the zones (scenario Zone values: ``exterior``, ``holes``) grown by ``margin_m``
    the way the planner grows them; None when there are no zones."""
    if not zones:
        return None
    polygons = []
    for zone in zones:
        poly = shapely.Polygon(zone.exterior, list(zone.holes))
        if not poly.is_valid:
            poly = shapely.make_valid(poly)
        polygons.append(poly)
    union = shapely.union_all(polygons)
    if margin_m > 0:
        union = shapely.buffer(union, margin_m, join_style="mitre", mitre_limit=MITRE_LIMIT)
    shapely.prepare(union)
    return union


def mandatory_stations(path: Path) -> FloatArray:
    """Arc lengths that must carry a waypoint: A, B and both ends of every straight segment."""
    starts = path.starts_m
    lengths = np.array([s.length_m for s in path.segments])
    is_line = np.array([s.kind == "line" for s in path.segments])
    cuts = [0.0, path.length_m]
    cuts.extend(starts[is_line].tolist())
    cuts.extend((starts + lengths)[is_line].tolist())
    return np.unique(np.clip(np.array(cuts), 0.0, path.length_m))


def curve_samples(path: Path, step_m: float = SAMPLE_STEP_M) -> PathSamples:
    """The curve sampled at most ``step_m`` apart, every segment junction included."""
    return path.sample_spacing(step_m)


def leg_deviations(samples: PathSamples, stations: FloatArray) -> FloatArray:
    """For each leg between consecutive ``stations`` (arc lengths), the largest distance of the
    curve samples between its ends from the straight segment joining them (vectorised)."""
    s = samples.s_m
    xy = samples.xy
    # the leg each sample belongs to (a sample on a station belongs to the leg it starts)
    leg = np.clip(np.searchsorted(stations, s, side="right") - 1, 0, len(stations) - 2)
    px = np.interp(stations, s, xy[:, 0])
    py = np.interp(stations, s, xy[:, 1])
    ax, ay = px[leg], py[leg]
    bx, by = px[leg + 1], py[leg + 1]
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(length2 > 0, ((xy[:, 0] - ax) * dx + (xy[:, 1] - ay) * dy) / length2, 0.0)
    u = np.clip(u, 0.0, 1.0)
    dist = np.hypot(xy[:, 0] - (ax + u * dx), xy[:, 1] - (ay + u * dy))
    out = np.zeros(len(stations) - 1)
    np.maximum.at(out, leg, dist)
    return out


def _interval_stations(samples: PathSamples, lo: int, hi: int, tol_m: float) -> FloatArray:
    """Interior stations between samples ``lo`` and ``hi`` (both fixed stations) equidistributing
    sqrt(|kappa| / (8 tol)); the number of legs grows until every leg is within ``tol_m``."""
    s = samples.s_m[lo : hi + 1]
    if len(s) < 3:
        return np.empty(0)
    w = np.sqrt(np.abs(samples.curvature_per_m[lo : hi + 1]) / (8.0 * tol_m))
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(s))])
    total = float(cumulative[-1])
    if total <= 0.0:
        return np.empty(0)
    sub = PathSamples(
        s,
        samples.east_m[lo : hi + 1],
        samples.north_m[lo : hi + 1],
        samples.heading_rad[lo : hi + 1],
        samples.curvature_per_m[lo : hi + 1],
    )
    n = max(1, int(np.ceil(total - 1e-9)))
    while True:
        targets = total * np.arange(1, n) / n
        inner = np.interp(targets, cumulative, s)
        stations = np.concatenate([[s[0]], inner, [s[-1]]])
        if leg_deviations(sub, stations).max() <= tol_m or n > len(s):
            return inner
        n += 1


def _dedupe(stations: FloatArray, length_m: float) -> FloatArray:
    """Sorted stations at least :data:`MIN_GAP_M` apart, 0 and the path end kept exactly
    (a near-zero-length segment would otherwise give two waypoints on one spot)."""
    ordered = np.unique(np.clip(stations, 0.0, length_m))
    kept = [0.0]
    for value in ordered:
        if value - kept[-1] > MIN_GAP_M:
            kept.append(float(value))
    if length_m - kept[-1] <= MIN_GAP_M and len(kept) > 1:
        kept[-1] = length_m
    elif kept[-1] != length_m:
        kept.append(length_m)
    return np.array(kept)


def _split(stations: FloatArray, bad: NDArray[np.bool_]) -> FloatArray:
    mids = 0.5 * (stations[:-1] + stations[1:])[bad]
    return np.unique(np.concatenate([stations, mids]))


def leg_clearances(east: FloatArray, north: FloatArray, union: Any | None) -> FloatArray:
    """Clearance of each leg from the zone union: its distance, or minus the depth of its cut."""
    n = len(east) - 1
    if union is None or n <= 0:
        return np.full(max(n, 0), np.inf)
    coords = np.stack(
        [np.stack([east[:-1], north[:-1]], axis=-1), np.stack([east[1:], north[1:]], axis=-1)],
        axis=1,
    )
    legs = shapely.linestrings(coords)
    clearance = np.asarray(shapely.distance(legs, union), dtype=float)
    inside = np.asarray(shapely.intersection(legs, union))
    cut = np.asarray(shapely.length(inside), dtype=float) > CUT_TOL_M
    if np.any(cut):
        boundary = shapely.boundary(union)
        for i in np.nonzero(cut)[0]:
            pts = shapely.get_coordinates(shapely.segmentize(inside[i], 1.0))
            depth = np.asarray(shapely.distance(shapely.points(pts), boundary), dtype=float)
            clearance[i] = -float(depth.max()) if len(depth) else 0.0
    return clearance


#: path samples per box of :func:`points_clearance_m`'s pruning
CLEARANCE_CHUNK = 256


def points_clearance_m(xy: FloatArray, union: Any) -> float:
    """The least distance from the points ``xy`` (N, 2) to the zone union (0 inside a zone):
    ``min(shapely.distance(points, union))``, the same value, without measuring every point
    against every zone. The points are cut into runs of :data:`CLEARANCE_CHUNK`; a run's
    bounding box is no farther from a zone than any of its points, so a (run, zone) whose
    boxes are farther apart than the distance of some point to some zone cannot hold the
    minimum and is skipped; every other run is measured point by point against that zone (the
    union's distance is the least over its polygons, each measured by the same GEOS call)."""
    parts = shapely.get_parts(union)
    if len(xy) == 0:
        return math.inf
    starts = np.arange(0, len(xy), CLEARANCE_CHUNK)
    lo = np.minimum.reduceat(xy, starts, axis=0)
    hi = np.maximum.reduceat(xy, starts, axis=0)
    box = shapely.bounds(parts)  # (P, 4): xmin, ymin, xmax, ymax
    below = box[None, :, :2] - hi[:, None, :]  # (runs, parts, 2): the part past the run
    above = lo[:, None, :] - box[None, :, 2:]  # the run past the part
    gap = np.maximum(np.maximum(below, above), 0.0)
    bound = np.hypot(gap[..., 0], gap[..., 1])  # no point of the run is closer to the part
    firsts = shapely.points(xy[starts])
    best = float(np.min(shapely.distance(firsts[:, None], parts[None, :])))
    for run, part in zip(*np.nonzero(bound <= best + 1e-6), strict=True):
        a = int(starts[run])
        pts = shapely.points(xy[a : a + CLEARANCE_CHUNK])
        best = min(best, float(np.min(shapely.distance(pts, parts[part]))))
    return best


def enforce_spacing(stations: FloatArray, required: FloatArray, min_leg_m: float) -> FloatArray:
    """``stations`` without those closer than ``min_leg_m`` to a neighbour; the first, the last
    and ``required`` ones are kept (two required stations closer than that both stay)."""
    if min_leg_m <= 0 or len(stations) < 3:
        return stations
    must = np.isin(stations, required) | (np.arange(len(stations)) == 0)
    must[-1] = True
    kept: list[float] = [float(stations[0])]
    kept_must: list[bool] = [True]
    for value, needed in zip(stations[1:], must[1:]):
        if not needed and value - kept[-1] < min_leg_m:
            continue
        while needed and len(kept) > 1 and not kept_must[-1] and value - kept[-1] < min_leg_m:
            kept.pop()
            kept_must.pop()
        kept.append(float(value))
        kept_must.append(bool(needed))
    return np.array(kept)


def densify(
    path: Path,
    tol_m: float,
    *,
    zones_union: Any | None = None,
    required_s: Sequence[float] | FloatArray = (),
    samples: PathSamples | None = None,
    min_leg_m: float = MIN_LEG_M,
) -> Densified:
    """Waypoint stations along ``path`` whose legs stay within ``tol_m`` of it and out of the zones,
    none shorter than ``min_leg_m`` unless required stations force it.

    ``required_s`` are extra arc lengths that must carry a waypoint (e.g. speed changes).
    """
    if not tol_m > 0:
        raise ValueError("the deviation tolerance must be positive")
    samples = samples if samples is not None else curve_samples(path)
    fixed = _dedupe(
        np.concatenate(
            [mandatory_stations(path), np.clip(np.asarray(required_s, float), 0, path.length_m)]
        ),
        path.length_m,
    )
    # between consecutive fixed stations (straights have zero curvature and stay empty)
    index = np.searchsorted(samples.s_m, fixed)
    index = np.clip(index, 0, len(samples.s_m) - 1)
    interior = [
        _interval_stations(samples, int(lo), int(hi), tol_m)
        for lo, hi in zip(index[:-1], index[1:])
    ]
    min_leg_m = max(min_leg_m, MIN_LEG_M)
    required = _dedupe(np.clip(np.asarray(required_s, float), 0, path.length_m), path.length_m)
    stations = _dedupe(np.concatenate([fixed, *interior]), path.length_m)
    stations = enforce_spacing(stations, required, min_leg_m)
    # exact check and split, then the zones (never below the minimum leg)
    for _ in range(60):
        dev = leg_deviations(samples, stations)
        bad = (dev > tol_m) & (np.diff(stations) >= 2 * min_leg_m)
        if not np.any(bad):
            break
        stations = _split(stations, bad)
    for _ in range(30):
        east = np.interp(stations, samples.s_m, samples.east_m)
        north = np.interp(stations, samples.s_m, samples.north_m)
        clearance = leg_clearances(east, north, zones_union)
        bad = (clearance < 0) & (np.diff(stations) >= 2 * min_leg_m)
        if not np.any(bad):
            break
        stations = _split(stations, bad)
    exact = path.sample(stations)
    east, north = exact.east_m, exact.north_m
    return Densified(
        s_m=stations,
        east_m=east,
        north_m=north,
        leg_deviation_m=leg_deviations(samples, stations),
        leg_clearance_m=leg_clearances(east, north, zones_union),
    )


def circle_clearance_m(
    union: Any | None, east: float, north: float, radius: float, leg_to: tuple[float, float] | None
) -> float:
    """Clearance (m, < 0 = how deep it cuts in) of a loiter circle, and its leg to ``leg_to``, from
    the zones' union (inf without zones)."""
    if union is None:
        return math.inf
    shapes = [shapely.buffer(shapely.Point(east, north), radius).exterior]
    if leg_to is not None:
        shapes.append(shapely.LineString([(east, north), leg_to]))
    return float(min(signed_clearance_m(g, union) for g in shapes))


def signed_clearance_m(geom: Any, union: Any) -> float:
    """Distance of ``geom`` from the union, or minus the depth of the deepest cut into it."""
    inside = shapely.intersection(geom, union)
    if shapely.length(inside) > 1e-3:
        pts = shapely.points(shapely.get_coordinates(shapely.segmentize(inside, 1.0)))
        return -float(np.max(shapely.distance(pts, shapely.boundary(union))))
    return float(shapely.distance(geom, union))


def polyline_clearance_m(union: Any | None, points: Sequence[tuple[float, float]]) -> float:
    """:func:`signed_clearance_m` of the polyline through ``points`` (inf without zones)."""
    if union is None or len(points) < 2:
        return math.inf
    return signed_clearance_m(shapely.LineString(points), union)


def acceptance_radii(east: FloatArray, north: FloatArray, tol_m: float) -> FloatArray:
    """NAV_WAYPOINT param2 for each route waypoint (the rule in :mod:`clotho_mission.mission.build`'s
    docstring: ``min(tol / delta, 5 tol, half the shorter adjacent leg, 255)``, at least 1 m)."""
    dx, dy = np.diff(east), np.diff(north)
    legs = np.hypot(dx, dy)
    heading = np.arctan2(dy, dx)
    n = len(east)
    delta = np.zeros(n)
    if n > 2:
        turn = np.abs(np.angle(np.exp(1j * (heading[1:] - heading[:-1]))))
        delta[1:-1] = turn
    shorter = np.full(n, np.inf)
    if n >= 2:
        shorter[:-1] = legs
        shorter[1:] = np.minimum(shorter[1:], legs)
    with np.errstate(divide="ignore"):
        by_turn = np.where(delta > 0, tol_m / np.maximum(delta, 1e-12), np.inf)
    radius = np.minimum.reduce([by_turn, np.full(n, 5.0 * tol_m), 0.5 * shorter, np.full(n, 255.0)])
    return np.maximum(1.0, np.floor(radius))
