"""The route graph of one aircraft and its search (paper Algorithm 1): routes, crossings, turn
clearance, the sparse graph, Dijkstra, and the path assembled from the node sequence; the stages
are described in :mod:`clotho_mission.planning.planner`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.geometry.turns import make_turn
from clotho_mission.planning.clearance import ZoneChecker
from clotho_mission.planning.config import PlannerConfig
from clotho_mission.planning.crossings import Lines, crossing_turns, reaching
from clotho_mission.planning.directions import (
    TurnTable,
    admissible_directions,
    build_turn_table,
)
from clotho_mission.planning.grid import grid_points, workspace_box
from clotho_mission.planning.result import (
    ROUTE_ARRIVE,
    ROUTE_DEPART,
    ROUTE_GOAL,
    ROUTE_GRID,
    ROUTE_KINDS,
    ROUTE_START,
    ROUTE_TANGENT,
    ROUTE_VERTEX,
    PlannedPath,
    Route,
    Stopwatch,
)
from clotho_mission.planning.tangents import (
    GOAL,
    START,
    TangentSet,
    tangent_routes,
    within,
)
from clotho_mission.planning.tangents import turns_clear as tangent_turns_clear

#: corner routes leave A / join B this far beyond the turn's own offset (m), so the turn's T_in
#: never lands a rounding error before A
_CORNER_NUDGE_M = 1e-6
#: Dijkstra treats a zero weight as "no edge" in some code paths; coincident nodes get this (m)
_ZERO_EDGE_M = 1e-12


def _edge_headings(zones: Sequence[Any]) -> list[float]:
    out = []
    for z in zones:
        for ring in (z.exterior, *z.holes):
            pts = np.asarray(ring, dtype=float)
            d = np.roll(pts, -1, axis=0) - pts
            keep = np.hypot(d[:, 0], d[:, 1]) > 1e-9
            out += [math.atan2(float(dy), float(dx)) for dx, dy in d[keep]]
    return out


def _turns_clear(
    checker: ZoneChecker,
    table: TurnTable,
    ka: NDArray[np.int64],
    kb: NDArray[np.int64],
    q: NDArray[np.float64],
    p_in: NDArray[np.float64],
    p_out: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Which turns stay out of every grown zone, cheapest test first: the turn lies inside its
    triangle (T_in, Q, T_out), so a triangle whose box misses the zones' box is clear; a few points
    of the curve strictly inside a zone block it; otherwise triangles are queried against an STRtree
    of the zones and only the turns whose triangle meets a zone get the exact outline test."""
    n = ka.size
    ok = np.ones(n, dtype=bool)
    if checker.empty or n == 0:
        return ok
    tri = np.stack([p_in, q, p_out], axis=1)
    near = checker.near_box(tri.min(axis=1), tri.max(axis=1))
    if near.size == 0:
        return ok
    n_dirs = table.headings.size
    types, slot = np.unique(ka[near] * n_dirs + kb[near], return_inverse=True)
    outlines = [table.outline(int(t // n_dirs), int(t % n_dirs)) for t in types]
    probe = np.stack([o[np.linspace(0, len(o) - 1, 5).round().astype(int)] for o in outlines])
    pts = probe[slot] + q[near][:, None, :]
    inside = checker.points_inside(pts.reshape(-1, 2)).reshape(-1, probe.shape[1]).any(axis=1)
    ok[near[inside]] = False
    rest, rest_slot = near[~inside], slot[~inside]
    hit_tri, zone_idx = checker.triangles_meeting_zones(tri[rest])
    if hit_tri.size == 0:
        return ok
    cand, cand_slot = rest[hit_tri], rest_slot[hit_tri]
    counts = np.array([len(o) for o in outlines])
    flat = np.concatenate(outlines)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_pts = counts[cand_slot]
    first = np.concatenate([[0], np.cumsum(n_pts)[:-1]])
    which = np.repeat(np.arange(cand.size), n_pts)
    local = np.arange(which.size) - first[which]
    coords = flat[starts[cand_slot][which] + local] + q[cand][which]
    hit = checker.outlines_hit(coords, which, zone_idx)
    ok[cand[hit]] = False
    return ok


def search_graph(
    start: Any,
    goal: Any,
    limits: TurnLimits,
    cfg: PlannerConfig,
    checker: ZoneChecker,
    watch: Stopwatch,
    bound: float | None,
    tangents: TangentSet | None = None,
    *,
    cull: bool = True,
) -> PlannedPath | None:
    """Build the graph of ``cfg`` (turns with a lower bound above ``bound`` left out) and search
    it; None when B is unreachable. ``tangents``: the tangent routes of this problem, when already
    built (under no bound, or one at least ``bound``), else built here; their turns are checked
    lazily. With ``cull`` and a bound, the routes that cannot reach the bound's ellipse are left
    out before their crossings are computed (:func:`~clotho_mission.planning.crossings.reaching`:
    the same turns, in the same order)."""
    a_xy = np.array([start.east_m, start.north_m], dtype=float)
    b_xy = np.array([goal.east_m, goal.north_m], dtype=float)

    # -- turns: D~ and the turn table ---------------------------------------------------------
    # the routes come from every zone (checker.every), the clearance tests from ``checker``,
    # which may hold only the zones near paths no longer than ``bound`` (ZoneChecker.near)
    every = checker.every
    dirs = admissible_directions(
        cfg.directions,
        every.memo("edge_headings", lambda: _edge_headings(every.zones)),
        float(start.heading_rad),
        float(goal.heading_rad),
        math.radians(cfg.direction_tol_deg),
    )
    table = build_turn_table(dirs, limits, math.radians(cfg.max_turn_deg))
    heads = dirs.headings
    unit_k = np.stack([np.cos(heads), np.sin(heads)], axis=-1)
    watch.lap("turns")

    # -- routes -------------------------------------------------------------------------------
    # Routes are stored as lines: line L (a point and a line direction c, whose two orientations
    # are headings 2c and 2c + 1 of D~) carries route 2L + o for each orientation o it has.
    radius = limits.min_turn_radius_m
    box = workspace_box(
        [tuple(a_xy), tuple(b_xy)],
        [tuple(g.bounds) for g in every.grown],
        cfg.margin_m,
        4.0 * radius,
    )
    n_classes = dirs.count // 2
    goal_o = dirs.goal % 2
    pts_list = [a_xy[None, :], b_xy[None, :]]
    cls_list = [np.array([0]), np.array([dirs.goal // 2])]
    mask_list = [np.array([1]), np.array([1 << goal_o])]
    kind_list = [np.array([ROUTE_START]), np.array([ROUTE_GOAL])]

    def lines_through(points: NDArray[np.float64], kind: int) -> None:
        if len(points) == 0:
            return
        pts_list.append(np.repeat(points, n_classes, axis=0))
        cls_list.append(np.tile(np.arange(n_classes), len(points)))
        mask_list.append(np.full(len(points) * n_classes, 3))
        kind_list.append(np.full(len(points) * n_classes, kind))

    lines_through(grid_points(box, cfg.grid_points), ROUTE_GRID)
    if cfg.corner_routes:
        lines_through(every.memo("vertices", every.vertices), ROUTE_VERTEX)
        ks = np.flatnonzero(table.valid[dirs.start])
        d = table.offset_m[dirs.start, ks] + _CORNER_NUDGE_M
        pts_list.append(a_xy + d[:, None] * unit_k[dirs.start])
        cls_list.append(ks // 2)
        mask_list.append(1 << (ks % 2))
        kind_list.append(np.full(ks.size, ROUTE_DEPART))
        ks = np.flatnonzero(table.valid[:, dirs.goal])
        d = table.offset_m[ks, dirs.goal] + _CORNER_NUDGE_M
        pts_list.append(b_xy - d[:, None] * unit_k[dirs.goal])
        cls_list.append(ks // 2)
        mask_list.append(1 << (ks % 2))
        kind_list.append(np.full(ks.size, ROUTE_ARRIVE))
    l_pt = np.concatenate(pts_list)
    l_cls = np.concatenate(cls_list)
    l_mask = np.concatenate(mask_list)
    l_kind = np.concatenate(kind_list)
    l_unit = unit_k[2 * l_cls]
    n_paper_routes = int(((l_mask & 1) + (l_mask >> 1)).sum())
    if bound is not None and cull:
        # lines that miss the bound's ellipse carry no turn the bound keeps (crossings.reaching)
        near = reaching(l_pt, l_unit, a_xy, b_xy, bound)
        near[:2] = True  # the start and goal routes stay routes 0..3 (they always reach it)
        l_pt, l_cls, l_mask, l_kind, l_unit = (
            x[near] for x in (l_pt, l_cls, l_mask, l_kind, l_unit)
        )
    n_lines = len(l_pt)
    # per route (2L + o)
    r_pt = np.repeat(l_pt, 2, axis=0)
    r_dir = (2 * l_cls[:, None] + np.arange(2)).ravel()
    r_unit = unit_k[r_dir]
    r_kind = np.repeat(l_kind, 2)
    goal_route = 2 + goal_o
    n_routes = 2 * n_lines
    watch.lap("routes")

    # -- crossings and turns at them ----------------------------------------------------------
    found = crossing_turns(
        Lines(l_pt, l_cls, l_mask, l_unit),
        table,
        box,
        radius,
        (float(a_xy[0]), float(a_xy[1]), float(start.heading_rad)),
        (float(b_xy[0]), float(b_xy[1]), float(goal.heading_rad)),
        goal_route,
        bound,
    )
    full_turns = found.full_turns
    src, dst, t_in, t_out, ka, kb = (
        found.src,
        found.dst,
        found.t_in,
        found.t_out,
        found.ka,
        found.kb,
    )
    q, p_in, p_out = found.q, found.p_in, found.p_out
    n_turns = src.size
    watch.lap("crossings")

    # -- clearance ----------------------------------------------------------------------------
    turn_ok = _turns_clear(checker, table, ka, kb, q, p_in, p_out)
    t_len, h_in, h_out = table.length_m[ka, kb], heads[ka], heads[kb]
    r_head = heads[r_dir]
    n_tangents = 0
    lazy = np.zeros(n_turns, dtype=bool)  # turns whose clearance is checked only on demand
    watch.lap("clearance")
    if cfg.tangent_routes:
        # tangent routes are routes n_routes + k; their (clear) turns join the paper's turns
        if tangents is None:
            cap = math.radians(cfg.max_turn_deg)
            tan = tangent_routes(start, goal, checker, limits, cap, bound)
        else:
            tan = tangents if bound is None else within(tangents, start, goal, bound)
        watch.lap("tangents")

        def route_id(r: NDArray[np.int64]) -> NDArray[np.int64]:
            return np.where(r == START, 0, np.where(r == GOAL, goal_route, n_routes + r))

        src = np.concatenate([src, route_id(tan.src)])
        dst = np.concatenate([dst, route_id(tan.dst)])
        t_in, t_out = np.concatenate([t_in, tan.t_in]), np.concatenate([t_out, tan.t_out])
        q = np.concatenate([q, tan.q])
        p_in, p_out = np.concatenate([p_in, tan.p_in]), np.concatenate([p_out, tan.p_out])
        t_len = np.concatenate([t_len, tan.length_m])
        h_in = np.concatenate([h_in, tan.heading_in])
        h_out = np.concatenate([h_out, tan.heading_out])
        turn_ok = np.concatenate([turn_ok, np.ones(tan.turns, dtype=bool)])
        lazy = np.concatenate([lazy, np.ones(tan.turns, dtype=bool)])
        n_tangents = len(tan.pt)
        full_turns += (tangents if tangents is not None else tan).turns
        r_pt, r_unit = np.concatenate([r_pt, tan.pt]), np.concatenate([r_unit, tan.unit])
        r_head = np.concatenate([r_head, tan.heading])
        r_kind = np.concatenate([r_kind, np.full(n_tangents, ROUTE_TANGENT)])
        n_routes += n_tangents
        n_turns = src.size
        watch.lap("clearance")

    # -- graph: nodes on routes, straight chains, turn edges ----------------------------------
    # node ids: 0 = A, 1 = B, 2 .. 2+T-1 = T_in of turn k, 2+T .. 2+2T-1 = T_out of turn k
    node_route = np.concatenate([[0, goal_route], src, dst])
    node_t = np.concatenate([[0.0, 0.0], t_in, t_out])
    ab = b_xy - a_xy
    u_a = r_unit[0]
    if dirs.goal == dirs.start and abs(u_a[0] * ab[1] - u_a[1] * ab[0]) < 1e-6:
        # B lies on the start route with the start heading: the goal route is the start route,
        # so B goes on route 0 (the duplicate route 1 then carries nothing useful).
        node_route[1] = 0
        node_t[1] = float(u_a @ ab)
    n_nodes = node_route.size
    order = np.lexsort((node_t, node_route))
    r_sorted = node_route[order]
    t_sorted = node_t[order]
    same = r_sorted[1:] == r_sorted[:-1]
    c_src = order[:-1][same]
    c_dst = order[1:][same]
    c_route = r_sorted[:-1][same]
    c_t0 = t_sorted[:-1][same]
    c_t1 = t_sorted[1:][same]
    chain_ok = np.ones(c_src.size, dtype=bool)
    if not checker.empty and c_src.size:
        lo = np.full(n_routes, np.inf)
        hi = np.full(n_routes, -np.inf)
        np.minimum.at(lo, node_route, node_t)
        np.maximum.at(hi, node_route, node_t)
        used = np.flatnonzero(np.isfinite(lo) & (hi > lo))
        b_route, b_t0, b_t1 = checker.blocked_intervals(
            r_pt[used], r_unit[used], lo[used], hi[used]
        )
        b_route = used[b_route]
        # per blocked route: the interval with the largest start before an edge's end is the only
        # one that can overlap it (intervals are disjoint and sorted)
        for r in np.unique(b_route):
            b_sel = slice(*np.searchsorted(b_route, [r, r + 1]))
            s0, s1 = b_t0[b_sel], b_t1[b_sel]
            e_sel = slice(*np.searchsorted(c_route, [r, r + 1]))
            e0, e1 = c_t0[e_sel], c_t1[e_sel]
            k = np.searchsorted(s0, e1, side="left") - 1
            blocked = (k >= 0) & (s1[np.maximum(k, 0)] > e0)
            chain_ok[e_sel] &= ~blocked
    t_ids = np.flatnonzero(turn_ok)
    e_src = np.concatenate([c_src[chain_ok], 2 + t_ids])
    e_dst = np.concatenate([c_dst[chain_ok], 2 + n_turns + t_ids])
    e_w = np.concatenate([(c_t1 - c_t0)[chain_ok], t_len[t_ids]])
    e_w = np.maximum(e_w, _ZERO_EDGE_M)
    watch.lap("graph")

    # -- search -------------------------------------------------------------------------------
    # Tangent turns are checked lazily (exactly, as in a lazy PRM): search, check the unchecked
    # turns on the path, drop the blocked ones, search again. Dropping edges only ever removes
    # paths, so the first path whose turns are all clear is the optimum of the cleared graph.
    n_chain = int(chain_ok.sum())
    edge_on = np.ones(e_w.size, dtype=bool)
    while True:
        graph = csr_matrix(
            (e_w[edge_on], (e_src[edge_on], e_dst[edge_on])), shape=(n_nodes, n_nodes)
        )
        dist, pred = dijkstra(
            graph,
            directed=True,
            indices=0,
            return_predecessors=True,
            limit=np.inf if bound is None else bound,
        )
        if not np.isfinite(dist[1]) or not lazy.any():
            break
        nodes = [1]
        while nodes[-1] != 0:
            nodes.append(int(pred[nodes[-1]]))
        on_path = np.array([u - 2 for u, v in zip(nodes[1:], nodes[:-1]) if v == u + n_turns])
        pending = on_path[lazy[on_path]] if on_path.size else on_path
        if pending.size == 0:
            break
        lazy[pending] = False
        ok = tangent_turns_clear(
            checker,
            limits,
            h_in[pending],
            h_out[pending],
            q[pending],
            p_in[pending],
            p_out[pending],
        )
        if ok.all():
            break
        edge_on[n_chain + np.searchsorted(t_ids, pending[~ok])] = False
    watch.lap("search")
    if not np.isfinite(dist[1]):
        return None

    # -- assemble -----------------------------------------------------------------------------
    nodes = [1]
    while nodes[-1] != 0:
        nodes.append(int(pred[nodes[-1]]))
    nodes.reverse()
    segments: list[Segment] = []
    pos = a_xy.copy()
    heading = float(heads[dirs.start])
    run = 0.0
    used_routes = [0]
    for u, v in zip(nodes[:-1], nodes[1:], strict=True):
        k = u - 2
        if 0 <= k < n_turns and v == u + n_turns:
            if run > 0:
                segments.append(Segment.line(float(pos[0]), float(pos[1]), heading, run))
                pos = pos + run * np.array([math.cos(heading), math.sin(heading)])
                run = 0.0
            prim = make_turn(float(h_in[k]), float(h_out[k]), limits)
            placed = prim.placed_at(float(q[k, 0]), float(q[k, 1]))
            segments += placed
            e, n, h, _ = placed[-1].end
            pos = np.array([e, n])
            heading = float(h_out[k])
            used_routes.append(int(dst[k]))
        else:
            run += float(node_t[v] - node_t[u])
    if run > 0:
        segments.append(Segment.line(float(pos[0]), float(pos[1]), heading, run))
    if used_routes[-1] != goal_route:
        used_routes.append(goal_route)
    path = Path.from_segments(segments)
    routes_used = tuple(
        Route(float(r_pt[r, 0]), float(r_pt[r, 1]), float(r_head[r]), ROUTE_KINDS[r_kind[r]])
        for r in used_routes
    )
    watch.lap("assemble")
    return PlannedPath(
        path=path,
        routes_used=routes_used,
        graph_nodes=int(n_nodes),
        graph_edges=int(e_w.size),
        stage_times_s=dict(watch.times),
        graph_length_m=float(dist[1]),
        routes=n_paper_routes + n_tangents,
        full_turns=full_turns,
    )
