"""The single-aircraft graph planner (paper section 3, Algorithm 1), vectorised.

Stages (their wall times are reported in ``PlannedPath.stage_times_s``):

``turns``      D~ (eq. 5) and one Procedure 1 turn per ordered pair of directions.
``routes``     the route set R (eq. 7): every direction through every grid point, the start route
               through A with psi_A, the goal route through B with psi_B, and (``corner_routes``)
               extra routes: every direction through each grown-zone vertex, and for every
               direction d the route that leaves the start route right at A (through
               A + offset(psi_A -> d) u_A) and the route that joins the goal route right at B.
``crossings``  (:mod:`clotho_mission.planning.crossings`) all pairwise intersections Q of
               non-parallel lines at once (numpy, dense blocks of line pairs), kept inside the
               workspace box grown by two turn radii; at each Q every ordered turn between the
               routes on the two lines (up to 8: two orientations each, both ways), i.e. nodes
               T_in = Q - offset u_in on the incoming route and T_out = Q + offset u_out. With a
               bound U (see plan_path) turns with |A - T_in| + length + |T_out - B| > U go, then
               those whose Dubins lower bound (geometry.dubins) exceeds U.
``clearance``  a turn lies inside its triangle (T_in, Q, T_out): triangles whose box misses every
               zone part's box are clear; five points of the curve inside a zone block it; of the
               rest, those a separating axis keeps apart from every zone's convex hull
               (:mod:`clotho_mission.planning.separation`) are clear, the others meet the zones'
               STRtree (one query) and only turns whose triangle meets a zone get the exact outline
               test (one vectorised shapely.intersects). Routes are intersected with the zones once
               (one vectorised shapely.intersection, only for the routes that meet them), giving
               blocked intervals.
``graph``      on each route its nodes (A, B, T_in, T_out) sorted by position; a straight edge joins
               each node to the next one forward along the route's orientation, so a turn connects
               only when its T_in lies after the previous node reached on the incoming route and
               its T_out before the next (a turn whose offset exceeds the straight piece available
               simply does not connect: e.g. a T_in before A is never reached). Edges that run
               inside a blocked interval are dropped.
``tangents``   (``tangent_routes``, beyond the paper) the common tangents of the start, goal and
               zone-corner turning circles and the turns between them
               (:mod:`clotho_mission.planning.tangents`): routes of any angle, joined to the start
               and goal routes and chained like any route; their turns are checked lazily.
``search``     scipy.sparse.csgraph.dijkstra from A (on the full T12 graph of test case 2, 1.3 M
               nodes, 1.7 s; networkx needs 31 s to build the graph and 24 s to search it); with
               tangent routes, the turns on the path found that are not checked yet are, and the
               search is repeated without the blocked ones (the same optimum as checking all).
``assemble``   the node sequence becomes a geometry Path: straight lines and the turns' segments.
``refine``     (``refine``) the path is shortened locally, every turn kept a Procedure 1 primitive
               and every piece clear (:mod:`clotho_mission.planning.refine`).
``bound``      with tangent routes, the graph of the tangent routes alone (a few hundred routes,
               its path near-optimal) is searched first and bounds the full graph; otherwise
               coarser graphs of the paper's routes do (plan_path).

Far zones cost nothing (``cull_zones``, on by default). The routes come from every zone (their
edge directions, the workspace box, vertex routes, corner circles), but a search under a bound U
tests clearance only against the zones near the ellipse |A - p| + |p - B| <= U, which holds every
point of every path no longer than U (:meth:`ZoneChecker.near`), leaves out the routes that miss
the ellipse (:func:`~clotho_mission.planning.crossings.reaching`), and the tangent routes' own
path is searched under bounds too (:func:`_tangent_bound`): the same paths as among every zone
(tests/test_planning_cull.py), at N = 1000 corridor aircraft (16 zones) about 20 times cheaper.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from clotho_mission.errors import PlanningError
from clotho_mission.geometry.dubins import dubins_distance
from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.planning.clearance import ZoneChecker
from clotho_mission.planning.config import PlannerConfig
from clotho_mission.planning.graph import search_graph
from clotho_mission.planning.refine import refine_path
from clotho_mission.planning.result import PlannedPath, Route, Stopwatch
from clotho_mission.planning.tangents import TangentSet, tangent_routes

__all__ = ["PlannedPath", "Route", "plan_path"]

#: a graph with more lines than this (estimated) is searched with bounds first (see plan_path)
_BOUND_LINES = 150
#: the bounds tried when no tangent-route path bounds the graph, as multiples of the obstacle-free
#: Dubins distance from A to B (a lower bound of any flyable path); the first one the graph's
#: optimum fits under ends the search. A clothoid path is a few metres per turn longer than its
#: Dubins twin, hence the first factor.
_BOUND_FACTORS = (1.004, 1.012, 1.035, 1.1, 1.3, 1.8)
#: the refinement's candidates are shorter than its input path's closed-form length, which is
#: within 1e-3 m of the path's (refine.refine_path); the zones near paths this much longer (m) are
#: the ones it is tested against
_REFINE_SLACK_M = 1.0
#: (grid points, directions, corner routes) of the tangent-routes-only graph that bounds the others
_TANGENT_ONLY = (0, 1, False)


def plan_path(
    start: Any,
    goal: Any,
    zones: Sequence[Any],
    limits: TurnLimits,
    config: PlannerConfig | None = None,
    *,
    vehicle_id: str = "aircraft",
    cull_zones: bool = True,
) -> PlannedPath:
    """Shortest flyable path from ``start`` to ``goal`` (Poses: east_m, north_m, heading_rad) clear
    of ``zones`` (Zones: exterior, holes) grown by ``config.margin_m`` (paper Problem 1, solved on
    the route graph of Algorithm 1). Raises :class:`PlanningError` when the goal is unreachable.

    The answer is the exact shortest path of the configured graph. Large graphs are pruned first,
    without changing that answer: with a bound U, a turn whose lower bound (the obstacle-free
    Dubins distance from A to its entry pose, plus the turn, plus the Dubins distance from its exit
    pose to B: every flyable path is curvature-bounded) exceeds U cannot lie on a path shorter than
    U, so it is dropped. U starts a little above the Dubins distance from A to B and grows
    (:data:`_BOUND_FACTORS`) until the pruned graph has a path no longer than U, which is then the
    optimum of the whole graph; at last the bound is dropped.

    Each search under a bound, and the refinement, test clearance only against the zones that a
    path no longer than its bound can come near (``cull_zones``; off, against every zone: the
    same path, see :func:`_solve` and :meth:`ZoneChecker.near`), while the routes still come
    from every zone: so a fleet's far zones cost an aircraft nothing.
    """
    cfg = config or PlannerConfig()
    watch = Stopwatch()
    checker = _zone_checker(zones, cfg.margin_m)
    for name, pose in (("start", start), ("goal", goal)):
        if checker.contains(float(pose.east_m), float(pose.north_m)):
            raise PlanningError(
                vehicle_id,
                f"the {name} point ({pose.east_m:.1f}, {pose.north_m:.1f}) m is inside a no-fly "
                f"zone grown by {cfg.margin_m:g} m; move it or reduce planner.margin",
            )
    watch.lap("zones")
    found = _solve(start, goal, limits, cfg, checker, watch, cull_zones)
    if found is None:
        raise PlanningError(
            vehicle_id,
            f"no flyable path to the goal ({goal.east_m:.1f}, {goal.north_m:.1f}) m with "
            f"{cfg.grid_points} grid points, {cfg.directions} directions and a "
            f"{cfg.margin_m:g} m margin; try more planner.grid_points or planner.directions, "
            "a smaller planner.margin, or check that the goal is not enclosed by zones",
        )
    if cfg.refine:
        # the refinement keeps only shorter paths (each tested against the zones near them)
        local = checker
        if cull_zones:
            longest = max(found.graph_length_m, found.path.length_m) + _REFINE_SLACK_M
            local = checker.near(
                (start.east_m, start.north_m), (goal.east_m, goal.north_m), longest
            )
        refined = refine_path(found.path, local, limits, math.radians(cfg.max_turn_deg))
        watch.lap("refine")
        times = {**found.stage_times_s, "refine": watch.times["refine"]}
        found = replace(
            found,
            path=refined,
            refinement_gain_m=found.path.length_m - refined.length_m,
            stage_times_s=times,
        )
    return found


#: the zone checkers of the last few zone sets (the aircraft of one fleet share theirs)
_CHECKERS: OrderedDict[tuple[tuple[Any, ...], float], ZoneChecker] = OrderedDict()
_CHECKERS_MAX = 4


def _zone_checker(zones: Sequence[Any], margin_m: float) -> ZoneChecker:
    """ZoneChecker.build, remembered for the last few (zones, margin) (it is a pure function of
    them and never changed after it is built)."""
    key = (tuple(zones), float(margin_m))
    try:
        found = _CHECKERS.get(key)
    except TypeError:  # zones that cannot be hashed are not remembered
        return ZoneChecker.build(zones, margin_m)
    if found is None:
        found = _CHECKERS[key] = ZoneChecker.build(zones, margin_m)
        while len(_CHECKERS) > _CHECKERS_MAX:
            _CHECKERS.popitem(last=False)
    return found


def _estimated_lines(cfg: PlannerConfig, checker: ZoneChecker) -> int:
    n_edges = sum(len(z.exterior) + sum(len(h) for h in z.holes) for z in checker.zones)
    classes = cfg.directions + n_edges + 2
    points = cfg.grid_points + (n_edges + 2 * classes if cfg.corner_routes else 0)
    return points * classes


def _solve(
    start: Any,
    goal: Any,
    limits: TurnLimits,
    cfg: PlannerConfig,
    checker: ZoneChecker,
    watch: Stopwatch,
    cull: bool = True,
) -> PlannedPath | None:
    """The exact optimum of ``cfg``'s graph, searched under growing bounds U: turns whose lower
    bound exceeds U are left out, and a path found no longer than U is the optimum of the whole
    graph (every shorter path uses only turns that were kept). The first U is the length of the
    tangent routes' own path (a path of this graph too, so near-optimal and always found), else
    multiples of the obstacle-free Dubins distance on large graphs.

    With ``cull``, every search under a bound U tests clearance only against the zones near the
    ellipse of U (:meth:`ZoneChecker.near`: exact for every piece of a path no longer than U,
    and no other piece can be on the path found), and the tangent routes' own path is searched
    under bounds too: :func:`_tangent_bound`."""
    a_xy = (float(start.east_m), float(start.north_m))
    b_xy = (float(goal.east_m), float(goal.north_m))

    def near(limit: float | None) -> ZoneChecker:
        return checker.near(a_xy, b_xy, limit) if cull else checker

    attempts: list[float | None] = [None]
    tangents = None
    tangents_bound: float | None = None  # the bound ``tangents`` were built under
    if cfg.tangent_routes and (cfg.grid_points, cfg.directions, cfg.corner_routes) != _TANGENT_ONLY:
        # the tangent routes alone (start and goal routes, tangents): a small graph whose path is
        # near-optimal, so its length bounds the full graph tightly
        m, n, corner = _TANGENT_ONLY
        only = replace(cfg, grid_points=m, directions=n, corner_routes=corner)
        cap = math.radians(cfg.max_turn_deg)
        found = None
        if cull:
            found, tangents, tangents_bound = _tangent_bound(start, goal, limits, only, near)
        if found is None:
            tangents, tangents_bound = tangent_routes(start, goal, checker, limits, cap, None), None
            found = search_graph(start, goal, limits, only, checker, Stopwatch(), None, tangents)
        watch.lap("bound")
        if found is not None:
            bound = found.graph_length_m * (1.0 + 1e-9) + 1e-6
            attempts = [bound, 1.1 * bound, 1.3 * bound, None]
    if attempts == [None] and _estimated_lines(cfg, checker) > _BOUND_LINES:
        attempts = [f * _dubins_ab(start, goal, limits) for f in _BOUND_FACTORS] + [None]
        watch.lap("bound")
    for limit in attempts:
        # tangents built under a bound serve only searches under no larger bound
        usable = tangents_bound is None or (limit is not None and limit <= tangents_bound)
        found = search_graph(
            start, goal, limits, cfg, near(limit), watch, limit, tangents if usable else None,
            cull=cull,
        )  # fmt: skip
        if found is not None:
            return found
    return None


def _dubins_ab(start: Any, goal: Any, limits: TurnLimits) -> float:
    """The obstacle-free Dubins distance from A to B: a lower bound of every flyable path."""
    return float(
        dubins_distance(
            start.east_m, start.north_m, start.heading_rad,
            goal.east_m, goal.north_m, goal.heading_rad,
            limits.min_turn_radius_m,
        )
    )  # fmt: skip


def _tangent_bound(
    start: Any,
    goal: Any,
    limits: TurnLimits,
    only: PlannerConfig,
    near: Any,
) -> tuple[PlannedPath | None, TangentSet | None, float | None]:
    """The tangent routes' own path, searched under the bounds U = f d_AB (f in
    :data:`_BOUND_FACTORS`, d_AB the Dubins distance): (path, the tangent routes, U) for the
    first U it fits under, (None, None, None) if none.

    The same path as the unbounded search of the tangent-only graph among every zone: under U
    the tangent routes keep every circle, leg and turn whose lower bound is at most U
    (:func:`tangent_routes`), the clearance tests see every zone near the ellipse of U
    (``near(U)``: ZoneChecker.near), so the paths no longer than U are those of the unbounded
    graph, and a path found no longer than U is their shortest (a tangent leg is tested from
    x_c past its first foot to x_c before its last: inside the straight piece that any path
    along it flies, so inside the ellipse too). It costs a fraction of the
    unbounded graph, whose corner circles are those of every zone of the fleet (their tangents
    and turns grow with the square and cube of the zone count)."""
    cap = math.radians(only.max_turn_deg)
    d_ab = _dubins_ab(start, goal, limits)
    for factor in _BOUND_FACTORS:
        limit = factor * d_ab
        local = near(limit)
        tangents = tangent_routes(start, goal, local, limits, cap, limit)
        found = search_graph(start, goal, limits, only, local, Stopwatch(), limit, tangents)
        if found is not None:
            return found, tangents, limit
    return None, None, None
