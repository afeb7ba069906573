"""Zone clearance for the route graph: grown zones, blocked intervals of routes, and turn checks.

Everything is tested against the zones grown by the planner margin. Touching a grown zone's boundary
is allowed (flying along an edge or past a vertex is not entering it): straight pieces are tested
against the grown zones shrunk by :data:`TOUCH_TOL_M`. Turns are tested with their polyline outline
(:attr:`TurnPrimitive.outline`, chords with a sagitta below :data:`OUTLINE_SAGITTA_M`) against the
grown zones grown once more by that sagitta, so the true curve never enters a grown zone.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from clotho_mission.planning.separation import Hull, apart, hulls, separation

#: straight pieces may come this close to (touch) a grown zone (m)
TOUCH_TOL_M = 1e-6
#: fewer shapes than this go to shapely directly (the separation test costs more than it saves)
_FEW = 64
#: largest sagitta of a turn outline's chords (geometry.turns.TurnPrimitive.outline)
OUTLINE_SAGITTA_M = 0.05
#: a culled checker (ZoneChecker.near) keeps every zone that comes this close (m) to the bound's
#: ellipse; any value above OUTLINE_SAGITTA_M would do, the rest is a margin for rounding
NEAR_SLACK_M = 25.0
#: culled checkers remembered per checker (the aircraft of one corridor share theirs)
_NEAR_MAX = 64


def zone_polygon(zone: Any) -> shapely.Polygon:
    """A shapely polygon from a scenario Zone (``exterior``, ``holes``), made valid."""
    poly = shapely.Polygon(zone.exterior, list(zone.holes))
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
    return poly


def grow(geom: Any, margin_m: float) -> Any:
    """``geom`` grown by ``margin_m``: a mitred buffer, which contains every point within
    ``margin_m`` of the zone (the round Minkowski sum) and keeps one vertex per corner."""
    if margin_m <= 0:
        return geom
    return shapely.buffer(geom, margin_m, join_style="mitre", mitre_limit=10.0)


def grown_zones(zones: Sequence[Any], margin_m: float) -> list[Any]:
    """Each zone as a shapely polygon grown by ``margin_m`` (what the planner keeps out of)."""
    return [grow(zone_polygon(z), margin_m) for z in zones]


@dataclass
class ZoneChecker:
    """Prepared geometry for the clearance tests of one planning problem."""

    zones: Sequence[Any]
    grown: list[Any]
    union: Any  # union of grown zones, or None when there are none
    line_check: Any  # union shrunk by TOUCH_TOL_M (straight pieces)
    turn_parts: NDArray[np.object_]  # polygons of the union grown by the sagitta (turns)
    turn_tree: shapely.STRtree | None
    turn_bounds: tuple[float, float, float, float] | None
    #: bounds (k, 4) of each turn part (xmin, ymin, xmax, ymax)
    part_bounds: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))
    #: convex hulls of the parts of line_check and of the turn parts (separation.apart)
    line_hulls: list[Hull] = field(default_factory=list)
    turn_hulls: list[Hull] = field(default_factory=list)
    #: the checker of every zone of the problem when this one was culled from it (:meth:`near`)
    culled_from: ZoneChecker | None = field(default=None, repr=False, compare=False)
    _near: OrderedDict[tuple[int, ...], ZoneChecker] = field(
        default_factory=OrderedDict, repr=False, compare=False
    )
    _memo: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)

    @staticmethod
    def build(zones: Sequence[Any], margin_m: float) -> ZoneChecker:
        return ZoneChecker._of_grown(zones, grown_zones(zones, margin_m))

    @staticmethod
    def _of_grown(zones: Sequence[Any], grown: list[Any]) -> ZoneChecker:
        if not grown:
            return ZoneChecker(zones, grown, None, None, np.array([], dtype=object), None, None)
        union = shapely.union_all(grown)
        line_check = shapely.buffer(union, -TOUCH_TOL_M, join_style="mitre", mitre_limit=10.0)
        turn_geom = shapely.buffer(union, OUTLINE_SAGITTA_M, join_style="mitre", mitre_limit=10.0)
        parts = shapely.get_parts(turn_geom)
        shapely.prepare(parts)
        shapely.prepare(line_check)
        bounds = tuple(float(v) for v in shapely.total_bounds(parts))
        return ZoneChecker(
            zones,
            grown,
            union,
            line_check,
            parts,
            shapely.STRtree(parts),
            bounds,  # type: ignore[arg-type]
            np.asarray(shapely.bounds(parts), dtype=float).reshape(-1, 4),
            hulls(shapely.get_parts(line_check)),
            hulls(parts),
        )

    @property
    def empty(self) -> bool:
        return self.union is None

    @property
    def every(self) -> ZoneChecker:
        """The checker of every zone (this one unless it was culled by :meth:`near`): its zones
        make the routes (edge directions, workspace box, vertex routes, corner circles)."""
        return self.culled_from if self.culled_from is not None else self

    def memo(self, key: Any, make: Any) -> Any:
        """``make()``, remembered under ``key`` for this checker (a pure function of it)."""
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]

    def near(self, a_xy: Any, b_xy: Any, bound_m: float | None) -> ZoneChecker:
        """The checker of only the zones a path from A to B no longer than ``bound_m`` can come
        near (every zone when ``bound_m`` is None); its :attr:`every` is this checker's.

        Exact for every piece of such a path: each point p of a path from A to B of length at most
        U lies in the ellipse E = {p : |A - p| + |p - B| <= U} (the path runs A -> p -> B). A
        grown zone g that comes within d of E has a point q with |A - q| + |q - B| <= U + 2 d, so
        dist(A, g) + dist(B, g) <= U + 2 d. A zone with dist(A, g) + dist(B, g) > U + 2
        NEAR_SLACK_M is therefore farther than NEAR_SLACK_M from E; the clearance tests (straight
        pieces against the grown zones, turn outlines against them grown by OUTLINE_SAGITTA_M <
        NEAR_SLACK_M, each inside the convex hull of the piece tested) give the same answer
        without it for every piece inside E, and no other piece can lie on such a path."""
        whole = self.every
        if whole.union is None or bound_m is None or not math.isfinite(bound_m):
            return whole
        a, b = (
            shapely.points(np.asarray(a_xy, dtype=float)),
            shapely.points(np.asarray(b_xy, dtype=float)),
        )
        grown = np.asarray(whole.grown, dtype=object)
        reach = shapely.distance(grown, a) + shapely.distance(grown, b)
        keep = tuple(int(i) for i in np.flatnonzero(~(reach > bound_m + 2.0 * NEAR_SLACK_M)))
        if len(keep) == len(grown):
            return whole
        found = whole._near.get(keep)
        if found is None:
            found = ZoneChecker._of_grown(
                [whole.zones[i] for i in keep], [whole.grown[i] for i in keep]
            )
            found.culled_from = whole
            whole._near[keep] = found
            while len(whole._near) > _NEAR_MAX:
                whole._near.popitem(last=False)
        else:
            whole._near.move_to_end(keep)
        return found

    def vertices(self) -> NDArray[np.float64]:
        """Vertices (k, 2) of the grown zones' union, exterior and hole rings."""
        if self.union is None:
            return np.zeros((0, 2))
        rings = []
        for poly in shapely.get_parts(self.union):
            rings.append(np.asarray(poly.exterior.coords)[:-1])
            rings += [np.asarray(r.coords)[:-1] for r in poly.interiors]
        return np.concatenate(rings) if rings else np.zeros((0, 2))

    def contains(self, east: float, north: float) -> bool:
        """True when the point is strictly inside a grown zone."""
        if self.line_check is None:
            return False
        return bool(shapely.contains_xy(self.line_check, east, north))

    # -- straight pieces ----------------------------------------------------------------------
    def blocked_intervals(
        self,
        origin: NDArray[np.float64],
        unit: NDArray[np.float64],
        t_lo: NDArray[np.float64],
        t_hi: NDArray[np.float64],
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """Where routes p + t u, t in [t_lo, t_hi], run inside a grown zone.

        Returns (route, t0, t1) arrays sorted by route then t0: one row per maximal interval.
        One vectorised shapely.intersection over all routes.
        """
        empty = (np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
        if self.line_check is None or len(origin) == 0:
            return empty
        a = origin + t_lo[:, None] * unit
        b = origin + t_hi[:, None] * unit
        coords = np.stack([a, b], axis=1).reshape(-1, 2)
        lines = shapely.linestrings(coords, indices=np.repeat(np.arange(len(origin)), 2))
        # Only routes whose extent meets the zones' box need the exact intersection.
        x0, y0, x1, y1 = shapely.total_bounds(self.line_check)
        lo = np.minimum(a, b)
        hi = np.maximum(a, b)
        near = (lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1) & (hi[:, 1] >= y0)
        idx = np.flatnonzero(near)
        # and only those that meet the zones (the prepared predicate is much cheaper than the
        # overlay; a route that does not meet them has no blocked interval)
        away, meets = separation(np.stack([a[idx], b[idx]], axis=1), self.line_hulls)
        unsure = idx[~away & ~meets]
        idx = np.sort(
            np.concatenate([idx[meets], unsure[shapely.intersects(lines[unsure], self.line_check)]])
        )
        if idx.size == 0:
            return empty
        inter = shapely.intersection(lines[idx], self.line_check)
        parts, part_of = shapely.get_parts(inter, return_index=True)
        is_line = shapely.get_type_id(parts) == 1  # LineString; points (touches) are not blocks
        is_line &= shapely.length(parts) > 0
        parts, part_of = parts[is_line], part_of[is_line]
        if parts.size == 0:
            return empty
        pts, pt_of = shapely.get_coordinates(parts, return_index=True)
        route = idx[part_of]
        t = np.einsum("ij,ij->i", pts - origin[route[pt_of]], unit[route[pt_of]])
        t0 = np.full(parts.size, np.inf)
        t1 = np.full(parts.size, -np.inf)
        np.minimum.at(t0, pt_of, t)
        np.maximum.at(t1, pt_of, t)
        order = np.lexsort((t0, route))
        return route[order], t0[order], t1[order]

    # -- turns --------------------------------------------------------------------------------
    def near_box(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.int64]:
        """Indices of the boxes [lo, hi] (n, 2) that overlap the bounding box of a zone part (no
        other box can meet a part: the STRtree and every predicate test envelopes first)."""
        if self.turn_bounds is None:
            return np.zeros(0, dtype=np.int64)
        x0, y0, x1, y1 = self.turn_bounds
        near = np.flatnonzero(
            (lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1) & (hi[:, 1] >= y0)
        )
        if len(self.part_bounds) < 2 or near.size < _FEW:
            return near
        pb = self.part_bounds
        lo, hi = lo[near], hi[near]
        hit = (
            (lo[:, :1] <= pb[:, 2])
            & (hi[:, :1] >= pb[:, 0])
            & (lo[:, 1:] <= pb[:, 3])
            & (hi[:, 1:] >= pb[:, 1])
        )
        return near[hit.any(axis=1)]

    def points_inside(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Which points (n, 2) lie strictly inside a grown zone (vectorised contains_xy)."""
        if self.line_check is None:
            return np.zeros(len(xy), dtype=bool)
        return np.asarray(shapely.contains_xy(self.line_check, xy[:, 0], xy[:, 1]), dtype=bool)

    def triangles_meeting_zones(
        self, corners: NDArray[np.float64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(triangle index, zone part index) pairs for triangles (n, 3, 2) that meet a zone: one
        STRtree query over those not apart from every part (separation.apart). A convex turn
        lies inside its triangle (T_in, Q, T_out)."""
        empty = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        if self.turn_tree is None or len(corners) == 0:
            return empty
        # only triangles that may meet a part go to the tree (the others meet none)
        if len(corners) < _FEW:
            closed = np.concatenate([corners, corners[:, :1]], axis=1)
            return self.turn_tree.query(shapely.polygons(closed), predicate="intersects")
        may = np.flatnonzero(~apart(corners, self.turn_hulls))
        closed = np.concatenate([corners[may], corners[may, :1]], axis=1)
        tri_idx, zone_idx = self.turn_tree.query(shapely.polygons(closed), predicate="intersects")
        return may[tri_idx], zone_idx

    def outlines_hit(
        self,
        outline_points: NDArray[np.float64],
        outline_of: NDArray[np.int64],
        zone_idx: NDArray[np.int64],
    ) -> NDArray[np.bool_]:
        """For candidate pairs: does polyline c (its points ``outline_points[outline_of == c]``)
        intersect zone part ``zone_idx[c]``? One vectorised shapely.intersects."""
        lines = shapely.linestrings(outline_points, indices=outline_of)
        return np.asarray(shapely.intersects(lines, self.turn_parts[zone_idx]), dtype=bool)
