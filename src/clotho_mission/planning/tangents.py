"""Tangent routes (beyond the paper): straight legs of any angle between turning circles.

The paper's routes have a few prescribed directions, so where the optimum is one slanted leg the
graph can only fly a staircase. Like a visibility graph for curvature-bounded paths, this module
adds the legs a Dubins-style optimum is made of: the common tangents between the turning circles
of the start and the goal (both turn sides) and circles that round the grown zones' convex
corners, corner to corner, each kept only when its straight piece is clear of the grown zones.

Construction. A Procedure 1 turn is not a circle: every turn that reaches kappa_max (heading change
>= kappa_max^2 / sigma_max, 7.3 deg at R = 260 m and 10 deg/s) flies its arc, radius R, about a
centre C that lies r_eff = R + ~L^2 / (24 R) (0.18 m there) from both routes, its entry T_in x_c
(~L / 2, 16.6 m) before the foot of C on the incoming route and its exit x_c after the foot on the
outgoing one, whatever the heading change (:func:`~clotho_mission.geometry.turns.arc_centre`).
So the tangent lines are the common tangents of circles of radius r_eff (not R): any two lines
tangent to one such circle on the same side cross at a Q where Procedure 1's turn between them
flies exactly that circle's arc, and a line tangent to a circle of radius r_eff around
A + x_c u_A + r_eff n_A leaves the start route by a turn that starts exactly at A (nudged by
1e-6 m so rounding never puts T_in before A). Corner circles are centred R - 0.25 m inside a convex
vertex V, along the corner's bisector and (sharp corners) the two edge normals: their arc passes
0.25 m outside V, beyond the 0.05 m sagitta the turn outlines are checked with. Smaller turns are
two clothoids only and do not follow the circle: they are kept where they fit (the graph checks
every piece exactly), and the refinement (:mod:`~clotho_mission.planning.refine`) polishes.

Turns beyond the cap (150 deg) at A are split: psi (90 or 149 deg) on the start circle, a leg of
2 x_c (no straight: the first turn's exit is the second's entry) onto a second circle 2 x_c further
along, and the rest from there; the same before B.

The turns: the start route onto every tangent leaving a start circle, every tangent arriving at a
corner (or second) circle onto every tangent leaving it on the same side, and every tangent
arriving at a goal circle onto the goal route. Each oriented tangent is its own route; nodes on it are chained by the
graph (:mod:`~clotho_mission.planning.graph`) like on any route, so only legs of non-negative
length connect. With a bound U (plan_path), circles, legs and turns that cannot lie on a path
shorter than U are left out (straight-line distances are lower bounds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.polygon import orient

from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.geometry.turns import MIN_TURN_RAD, arc_centre, turn_metrics, turn_points
from clotho_mission.planning.clearance import OUTLINE_SAGITTA_M, ZoneChecker
from clotho_mission.planning.separation import separation

#: start / goal circles sit this much further along their route, so a turn's T_in is never before A
_NUDGE_M = 1e-6
#: the arc of a corner circle passes this far outside the vertex (m); > 2 * OUTLINE_SAGITTA_M
CORNER_CLEARANCE_M = 0.25
#: vertices turning less than this (deg) are not corners (buffer artefacts)
_MIN_CORNER_DEG = 1.0
#: corners sharper than this (deg of turn) also get circles tangent to both edges
_SHARP_CORNER_DEG = 20.0
#: heading changes (deg) after which turns beyond the cap at A or B are split in two
_SPLIT_DEG = (90.0, 149.0)
#: route ids of the start and goal routes in TangentSet.src / dst
START, GOAL = -1, -2
#: turn outlines are built in batches of this many (memory)
_BATCH = 1024


@dataclass(frozen=True)
class TangentSet:
    """Tangent routes (K oriented lines: origin ``pt`` on the source circle, ``unit``, ``heading``,
    ``leg_m`` to the foot on the target circle)
    and the turns between them (T): ``src`` / ``dst`` route (START, GOAL or a tangent index),
    positions ``t_in`` on src / ``t_out`` on dst (the start route measured from A, the goal route
    from B), crossing ``q``, entry ``p_in``, exit ``p_out``, headings and the turn length."""

    pt: NDArray[np.float64]
    unit: NDArray[np.float64]
    heading: NDArray[np.float64]
    leg_m: NDArray[np.float64]
    src: NDArray[np.int64]
    dst: NDArray[np.int64]
    t_in: NDArray[np.float64]
    t_out: NDArray[np.float64]
    q: NDArray[np.float64]
    p_in: NDArray[np.float64]
    p_out: NDArray[np.float64]
    heading_in: NDArray[np.float64]
    heading_out: NDArray[np.float64]
    length_m: NDArray[np.float64]

    @property
    def turns(self) -> int:
        return int(self.src.size)


def _unit(h: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.stack([np.cos(h), np.sin(h)], axis=-1)


def _left(h: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.stack([-np.sin(h), np.cos(h)], axis=-1)


def corner_centres(checker: ZoneChecker, radius_m: float) -> NDArray[np.float64]:
    """Centres (k, 2) of the corner circles: R - CORNER_CLEARANCE_M inside every convex vertex of
    the grown zones' union, along its bisector and, at sharp corners, along both edge normals."""
    if checker.union is None:
        return np.zeros((0, 2))
    out = []
    reach = radius_m - CORNER_CLEARANCE_M
    for poly in shapely.get_parts(checker.union):
        poly = orient(poly, sign=1.0)  # zone interior on the left
        for ring in (poly.exterior, *poly.interiors):
            pts = np.asarray(ring.coords)[:-1]
            e_in = pts - np.roll(pts, 1, axis=0)
            e_out = np.roll(pts, -1, axis=0) - pts
            h_in = np.arctan2(e_in[:, 1], e_in[:, 0])
            h_out = np.arctan2(e_out[:, 1], e_out[:, 0])
            turn = np.remainder(h_out - h_in + math.pi, 2 * math.pi) - math.pi
            convex = turn > math.radians(_MIN_CORNER_DEG)
            n_in, n_out = _left(h_in), _left(h_out)
            bis = n_in + n_out
            bis /= np.linalg.norm(bis, axis=1, keepdims=True)
            out.append(pts[convex] + reach * bis[convex])
            sharp = convex & (turn > math.radians(_SHARP_CORNER_DEG))
            out.append(pts[sharp] + reach * n_in[sharp])
            out.append(pts[sharp] + reach * n_out[sharp])
    return np.concatenate(out) if out else np.zeros((0, 2))


def _crossing_turns(
    p1: NDArray[np.float64],
    u1: NDArray[np.float64],
    h1: NDArray[np.float64],
    p2: NDArray[np.float64],
    u2: NDArray[np.float64],
    h2: NDArray[np.float64],
    side: NDArray[np.float64],
    limits: TurnLimits,
    max_turn_rad: float,
) -> tuple[NDArray[np.bool_], dict[str, NDArray[np.float64]]]:
    """The Procedure 1 turn from line 1 onto line 2 at their crossing, turning to ``side``."""
    delta = np.remainder(h2 - h1 + math.pi, 2 * math.pi) - math.pi
    ok = (delta * side > MIN_TURN_RAD) & (np.abs(delta) <= max_turn_rad)
    cross = u1[:, 0] * u2[:, 1] - u1[:, 1] * u2[:, 0]
    cross = np.where(ok, cross, 1.0)
    dp = p2 - p1
    t1 = (dp[:, 0] * u2[:, 1] - dp[:, 1] * u2[:, 0]) / cross
    t2 = (dp[:, 0] * u1[:, 1] - dp[:, 1] * u1[:, 0]) / cross
    offset, length = turn_metrics(np.abs(delta), limits)
    q = p1 + t1[:, None] * u1
    return ok, {
        "t_in": t1 - offset,
        "t_out": t2 + offset,
        "q": q,
        "p_in": q - offset[:, None] * u1,
        "p_out": q + offset[:, None] * u2,
        "h_in": h1,
        "h_out": h2,
        "length": length,
    }


def tangent_routes(
    start: Any,
    goal: Any,
    checker: ZoneChecker,
    limits: TurnLimits,
    max_turn_rad: float,
    bound: float | None,
) -> TangentSet:
    """The tangent routes and their turns for one planning problem (module docstring)."""
    a = np.array([start.east_m, start.north_m], dtype=float)
    b = np.array([goal.east_m, goal.north_m], dtype=float)
    ha, hb = float(start.heading_rad), float(goal.heading_rad)
    x_c, r_eff = arc_centre(limits)
    radius = limits.min_turn_radius_m
    ua, ub = _unit(np.array(ha)), _unit(np.array(hb))
    na, nb = _left(np.array(ha)), _left(np.array(hb))
    sides = np.array([1.0, -1.0])
    every = checker.every  # corners of every zone; clearance against ``checker``'s
    corners = every.memo(("corners", radius), lambda: corner_centres(every, radius))
    if bound is not None and len(corners):
        via = np.linalg.norm(corners - a, axis=1) + np.linalg.norm(corners - b, axis=1)
        corners = corners[via - 2.0 * radius <= bound]
    k = len(corners)
    # circle-sides: start (out only), goal (in only), corners both sides (in and out), and the
    # second circles of turns beyond the cap: after turning psi on the start circle, a leg of
    # length 2 x_c (zero straight) onto a circle 2 x_c further along; the same before the goal
    c_a = a + (x_c + _NUDGE_M) * ua + sides[:, None] * r_eff * na
    c_b = b - (x_c + _NUDGE_M) * ub + sides[:, None] * r_eff * nb
    split = np.radians(np.array(_SPLIT_DEG))
    h_a2 = (ha + sides[:, None] * split[None, :]).ravel()  # per side, per split
    h_b2 = (hb - sides[:, None] * split[None, :]).ravel()
    shift = 2.0 * (x_c + _NUDGE_M)
    side2 = np.repeat(sides, split.size)
    centre = np.concatenate(
        [
            c_a,
            c_b,
            np.repeat(corners, 2, axis=0),
            np.repeat(c_a, split.size, axis=0) + shift * _unit(h_a2),
            np.repeat(c_b, split.size, axis=0) - shift * _unit(h_b2),
        ]
    )
    side = np.concatenate([sides, sides, np.tile(sides, k), side2, side2])
    # 0 start, 1 goal, 2 corner, 3 second start circle, 4 second goal circle
    kind = np.concatenate(
        [[0, 0], [1, 1], np.full(2 * k, 2), np.full(side2.size, 3), np.full(side2.size, 4)]
    )
    outs = np.flatnonzero(kind != 1)
    ins = np.flatnonzero(kind != 0)
    i, j = (x.ravel() for x in np.meshgrid(outs, ins, indexing="ij"))
    # a second circle is reached only from its start circle, and leaves only to its goal circle
    keep = np.any(np.abs(centre[i] - centre[j]) > 1e-9, axis=1)
    keep &= (kind[j] != 3) | ((kind[i] == 0) & (side[i] == side[j]))
    keep &= (kind[i] != 4) | ((kind[j] == 1) & (side[i] == side[j]))
    i, j = i[keep], j[keep]
    dv = centre[j] - centre[i]
    dist = np.hypot(dv[:, 0], dv[:, 1])
    sin_v = (side[j] - side[i]) * r_eff / dist
    keep = np.abs(sin_v) < 1.0
    i, j, dv, sin_v = i[keep], j[keep], dv[keep], sin_v[keep]
    heading = np.arctan2(dv[:, 1], dv[:, 0]) - np.arcsin(sin_v)
    unit, left = _unit(heading), _left(heading)
    foot_i = centre[i] - (side[i] * r_eff)[:, None] * left
    foot_j = centre[j] - (side[j] * r_eff)[:, None] * left
    leg = np.einsum("ij,ij->i", foot_j - foot_i, unit)
    t_out, t_in = foot_i + x_c * unit, foot_j - x_c * unit
    keep = leg > 2.0 * x_c
    if bound is not None:
        lower = (
            np.linalg.norm(t_out - a, axis=1) + leg - 2.0 * x_c + np.linalg.norm(t_in - b, axis=1)
        )
        keep &= lower <= bound
    if checker.line_check is not None and keep.any():
        idx = np.flatnonzero(keep)
        ends = np.stack([t_out[idx], t_in[idx]], axis=1)
        # shapely decides only where the separation test is unsure
        away, meets = separation(ends, checker.line_hulls)
        keep[idx[meets]] = False
        may = np.flatnonzero(~away & ~meets)
        segs = shapely.linestrings(ends[may])
        keep[idx[may[shapely.intersects(segs, checker.line_check)]]] = False
    i, j = i[keep], j[keep]
    heading, unit, foot_i, leg = heading[keep], unit[keep], foot_i[keep], leg[keep]
    n_tan = i.size
    foot_pad = np.concatenate([foot_i, np.zeros((1, 2))])
    head_pad = np.concatenate([heading, [0.0]])

    parts: list[tuple[NDArray[np.int64], NDArray[np.int64], dict[str, NDArray[np.float64]]]] = []

    def add(r1: NDArray[np.int64], r2: NDArray[np.int64], turn_side: NDArray[np.float64]) -> None:
        def line(
            r: NDArray[np.int64],
        ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
            safe = np.where(r < 0, n_tan, r)  # the padded row for START / GOAL
            p = np.where(
                (r == START)[:, None], a, np.where((r == GOAL)[:, None], b, foot_pad[safe])
            )
            h = np.where(r == START, ha, np.where(r == GOAL, hb, head_pad[safe]))
            return p, _unit(h), h

        ok, turn = _crossing_turns(*line(r1), *line(r2), turn_side, limits, max_turn_rad)
        if r1.size:
            ok &= ~((r1 == START) & (turn["t_in"] < 0.0)) & ~((r2 == GOAL) & (turn["t_out"] > 0.0))
        if bound is not None:
            lower = (
                np.linalg.norm(turn["p_in"] - a, axis=1)
                + turn["length"]
                + np.linalg.norm(turn["p_out"] - b, axis=1)
            )
            ok &= lower <= bound
        sel = np.flatnonzero(ok)
        parts.append((r1[sel], r2[sel], {name: v[sel] for name, v in turn.items()}))

    from_start = np.flatnonzero(kind[i] == 0)
    add(np.full(from_start.size, START), from_start, side[i[from_start]])
    # every tangent arriving at a corner circle-side onto every tangent leaving it: pairs
    # (k1, k2) with j[k1] == i[k2], enumerated at once from the tangents sorted by source
    by_src = np.argsort(i, kind="stable")
    lo = np.searchsorted(i[by_src], j, side="left")
    count = np.searchsorted(i[by_src], j, side="right") - lo
    count[kind[j] == 1] = 0
    r1 = np.repeat(np.arange(n_tan), count)
    first = np.concatenate([[0], np.cumsum(count)[:-1]])
    r2 = by_src[lo[r1] + np.arange(r1.size) - first[r1]]
    add(r1, r2, side[j[r1]])
    to_goal = np.flatnonzero(kind[j] == 1)
    add(to_goal, np.full(to_goal.size, GOAL), side[j[to_goal]])
    src = np.concatenate([p[0] for p in parts]).astype(np.int64)
    dst = np.concatenate([p[1] for p in parts]).astype(np.int64)

    def cat(name: str) -> NDArray[np.float64]:
        return np.concatenate([p[2][name] for p in parts])

    return TangentSet(
        pt=foot_i.reshape(n_tan, 2),
        unit=unit.reshape(n_tan, 2),
        heading=heading,
        leg_m=leg,
        src=src,
        dst=dst,
        t_in=cat("t_in"),
        t_out=cat("t_out"),
        q=cat("q").reshape(-1, 2),
        p_in=cat("p_in").reshape(-1, 2),
        p_out=cat("p_out").reshape(-1, 2),
        heading_in=cat("h_in"),
        heading_out=cat("h_out"),
        length_m=cat("length"),
    )


def cleared(tangents: TangentSet, keep: NDArray[np.bool_]) -> TangentSet:
    """The set with only the turns ``keep`` (routes unchanged)."""
    return replace(
        tangents,
        **{
            name: getattr(tangents, name)[keep]
            for name in ("src", "dst", "t_in", "t_out", "q", "p_in", "p_out")
            + ("heading_in", "heading_out", "length_m")
        },
    )


def clear_tangent_routes(
    start: Any,
    goal: Any,
    checker: ZoneChecker,
    limits: TurnLimits,
    max_turn_rad: float,
    bound: float | None,
) -> TangentSet:
    """:func:`tangent_routes` with the turns that enter a grown zone left out."""
    tan = tangent_routes(start, goal, checker, limits, max_turn_rad, bound)
    ok = turns_clear(checker, limits, tan.heading_in, tan.heading_out, tan.q, tan.p_in, tan.p_out)
    return cleared(tan, ok)


def within(tangents: TangentSet, start: Any, goal: Any, bound: float) -> TangentSet:
    """The set with only the turns that may lie on a path shorter than ``bound``."""
    a = np.array([start.east_m, start.north_m], dtype=float)
    b = np.array([goal.east_m, goal.north_m], dtype=float)
    lower = (
        np.linalg.norm(tangents.p_in - a, axis=1)
        + tangents.length_m
        + np.linalg.norm(tangents.p_out - b, axis=1)
    )
    return cleared(tangents, lower <= bound)


def turns_clear(
    checker: ZoneChecker,
    limits: TurnLimits,
    heading_in: NDArray[np.float64],
    heading_out: NDArray[np.float64],
    q: NDArray[np.float64],
    p_in: NDArray[np.float64],
    p_out: NDArray[np.float64],
    groups: NDArray[np.int_] | None = None,
) -> NDArray[np.bool_]:
    """Which turns (any headings) stay out of every grown zone: the turn lies in its triangle
    (T_in, Q, T_out), so only turns whose triangle meets a zone (one STRtree query) get the exact
    test of their outline (chords with a sagitta below OUTLINE_SAGITTA_M, vectorised points from
    :func:`~clotho_mission.geometry.turns.turn_points`) against the zones grown by that sagitta.

    Turns tested together are outlined with the same number of points (enough for the longest
    of them). ``groups`` (one id per turn) tests several sets at once with the point counts each
    set would have had in a call of its own (each at most 1024 turns whose triangle meets a
    zone): one call instead of one per set, the same answers."""
    n = q.shape[0]
    ok = np.ones(n, dtype=bool)
    if checker.empty or n == 0:
        return ok
    near = checker.near_box(
        np.minimum(np.minimum(p_in, q), p_out), np.maximum(np.maximum(p_in, q), p_out)
    )
    if near.size == 0:
        return ok
    tri = np.empty((near.size, 3, 2))
    tri[:, 0], tri[:, 1], tri[:, 2] = p_in[near], q[near], p_out[near]
    hit_tri, zone_idx = checker.triangles_meeting_zones(tri)
    if hit_tri.size == 0:
        return ok
    delta = np.remainder(heading_out - heading_in + math.pi, 2 * math.pi) - math.pi
    _, length = turn_metrics(np.abs(delta[near[hit_tri]]), limits)
    order = np.argsort(length)  # batches of similar length need similar numbers of points
    cand, zone_idx, length = near[hit_tri][order], zone_idx[order], length[order]
    step = math.sqrt(8.0 * OUTLINE_SAGITTA_M / limits.kappa_max)
    hit = np.zeros(cand.size, dtype=bool)
    batches: list[tuple[slice | NDArray[np.intp], int]]
    if groups is None:
        batches = [
            (
                slice(lo, lo + _BATCH),
                int(math.ceil(float(length[lo : lo + _BATCH].max()) / step)) + 2,
            )
            for lo in range(0, cand.size, _BATCH)
        ]
    else:
        group = np.asarray(groups)[cand]
        top = np.zeros(int(group.max()) + 1)
        np.maximum.at(top, group, length)
        n_of = np.ceil(top[group] / step).astype(np.int64) + 2
        batches = []
        for count in np.unique(n_of):
            idx = np.nonzero(n_of == count)[0]
            batches += [(idx[lo : lo + _BATCH], int(count)) for lo in range(0, idx.size, _BATCH)]
    for sl, n_pts in batches:
        c = cand[sl]
        pts = turn_points(np.abs(delta[c]), limits, n_pts)
        pts[..., 1] *= np.sign(delta[c])[:, None]
        cos_h, sin_h = np.cos(heading_in[c])[:, None], np.sin(heading_in[c])[:, None]
        x = p_in[c, 0][:, None] + cos_h * pts[..., 0] - sin_h * pts[..., 1]
        y = p_in[c, 1][:, None] + sin_h * pts[..., 0] + cos_h * pts[..., 1]
        coords = np.stack([x, y], axis=-1).reshape(-1, 2)
        which = np.repeat(np.arange(c.size), n_pts)
        hit[sl] = checker.outlines_hit(coords, which, zone_idx[sl])
    blocked = np.zeros(n, dtype=bool)
    np.logical_or.at(blocked, cand[hit], True)
    return ok & ~blocked
