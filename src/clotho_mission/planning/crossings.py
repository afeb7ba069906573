"""The crossings of the paper's routes and the ordered turns at them (the ``crossings`` stage of
:mod:`clotho_mission.planning.planner`), with the lower-bound pruning of a bounded search.

Every figure is computed per element by the same expression whatever the layout, so that the
result does not depend on how the work is arranged: the pairs of lines are evaluated as dense
(L, L) arrays by broadcasting (no per-pair gathers) and kept in the order of
``numpy.triu_indices``; what depends only on the two lines' directions and orientation masks (the
8 turns' existence, headings and slack) is read from small per-direction tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.dubins import dubins_distance
from clotho_mission.planning.directions import TurnTable

#: the 8 ordered turns at a crossing of lines i and j: orientations o_i, o_j and i->j or j->i
_O_I = np.array([0, 0, 1, 1, 0, 0, 1, 1])
_O_J = np.array([0, 1, 0, 1, 0, 1, 0, 1])
_FORWARD = np.array([True] * 4 + [False] * 4)
#: pairs of lines evaluated at once (elements of the dense blocks)
_BLOCK = 1 << 18


@dataclass(frozen=True)
class Lines:
    """The routes as lines: point ``pt``, direction class ``cls`` (headings 2c and 2c + 1 of D~),
    orientation mask ``mask`` (bit o: route 2L + o exists) and unit vector ``unit``."""

    pt: NDArray[np.float64]
    cls: NDArray[np.int64]
    mask: NDArray[np.int64]
    unit: NDArray[np.float64]


@dataclass(frozen=True)
class CrossingTurns:
    """The ordered turns kept: source / destination route, positions on them, turn types (ka, kb)
    and points Q, T_in, T_out; ``full_turns`` counts the turns of the unbounded graph."""

    full_turns: int
    src: NDArray[np.int64]
    dst: NDArray[np.int64]
    t_in: NDArray[np.float64]
    t_out: NDArray[np.float64]
    ka: NDArray[np.int64]
    kb: NDArray[np.int64]
    q: NDArray[np.float64]
    p_in: NDArray[np.float64]
    p_out: NDArray[np.float64]


def _dubins_lower(
    xy: NDArray[np.float64],
    heading_rad: float,
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    headings: NDArray[np.float64],
    radius: float,
) -> NDArray[np.float64]:
    """A lower bound (m) of every flyable path from the pose (xy, heading_rad) to the poses
    (x, y, headings): the obstacle-free Dubins distance (every flyable path has curvature
    <= 1/R), shaded down for rounding. From the poses to a pose P, pass both reversed: the
    Dubins distance from Q to P equals that from reversed P to reversed Q."""
    d = dubins_distance(xy[0], xy[1], heading_rad, x, y, headings, radius)
    return d * (1.0 - 1e-9) - 1e-6


def reaching(
    pt: NDArray[np.float64],
    unit: NDArray[np.float64],
    a_xy: NDArray[np.float64],
    b_xy: NDArray[np.float64],
    bound: float,
) -> NDArray[np.bool_]:
    """Which lines p + t u (points ``pt``, unit vectors ``unit``) may meet the ellipse
    {x : |A - x| + |x - B| <= bound}; the others carry no turn that a search under ``bound``
    keeps, so leaving them out changes neither the turns nor their order.

    min over the line of |A - x| + |x - B| is |AB| when A and B are not strictly on one side,
    else |A - B'| (B' the mirror image of B: the reflection rule). A turn with its T_in or T_out
    on such a line has |A - T_in| + L + |T_out - B| >= |A - T| + |T - B| (the turn, of length L,
    joins T_in to T_out), above ``bound``: :func:`crossing_turns` drops it. Lines are kept up to
    a margin above ``bound`` (1e-3 m + 1e-9 of it) so that rounding never drops one it keeps."""
    d_a = a_xy - pt
    d_b = b_xy - pt
    s_a = unit[:, 0] * d_a[:, 1] - unit[:, 1] * d_a[:, 0]
    s_b = unit[:, 0] * d_b[:, 1] - unit[:, 1] * d_b[:, 0]
    ab = b_xy - a_xy
    along = unit[:, 0] * ab[0] + unit[:, 1] * ab[1]
    mirrored = np.hypot(along, np.abs(s_a) + np.abs(s_b))
    lowest = np.where(s_a * s_b > 0.0, mirrored, float(np.hypot(ab[0], ab[1])))
    return np.asarray(~(lowest > bound * (1.0 + 1e-9) + 1e-3), dtype=bool)


def _pairs(
    lines: Lines, box: tuple[float, float, float, float], grow_m: float
) -> tuple[NDArray[Any], ...]:
    """(i, j, t_i, t_j, Q_x, Q_y) of every pair of lines i < j of different directions that cross
    inside ``box`` grown by ``grow_m``, in the order of numpy.triu_indices: rows of dense (B, L)
    blocks by broadcasting, each figure by the same expression as for one pair."""
    px, py = lines.pt[:, 0].copy(), lines.pt[:, 1].copy()
    ux, uy = lines.unit[:, 0].copy(), lines.unit[:, 1].copy()
    cls = lines.cls
    n = px.size
    rows = max(1, _BLOCK // max(n, 1))
    out: list[tuple[NDArray[Any], ...]] = []
    for r0 in range(0, n, rows):
        r = slice(r0, min(n, r0 + rows))
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = ux[r, None] * uy[None, :] - uy[r, None] * ux[None, :]
            dpx = px[None, :] - px[r, None]
            dpy = py[None, :] - py[r, None]
            t_i = (dpx * uy[None, :] - dpy * ux[None, :]) / cross
            qx = px[r, None] + t_i * ux[r, None]
            qy = py[r, None] + t_i * uy[r, None]
            inside = (
                (np.arange(r.start, r.stop)[:, None] < np.arange(n)[None, :])
                & (cls[r, None] != cls[None, :])
                & (qx >= box[0] - grow_m)
                & (qx <= box[2] + grow_m)
                & (qy >= box[1] - grow_m)
                & (qy <= box[3] + grow_m)
            )
        bi, jj = np.nonzero(inside)
        ii = bi + r0
        t_j = (dpx[bi, jj] * uy[ii] - dpy[bi, jj] * ux[ii]) / cross[bi, jj]
        out.append((ii, jj, t_i[bi, jj], t_j, qx[bi, jj], qy[bi, jj]))
    if not out:
        e = np.zeros(0)
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), e, e, e, e
    ii, jj, t_i, t_j, qx, qy = (np.concatenate(parts) for parts in zip(*out, strict=True))
    return ii, jj, t_i, t_j, qx, qy


def crossing_turns(
    lines: Lines,
    table: TurnTable,
    box: tuple[float, float, float, float],
    radius: float,
    start: tuple[float, float, float],
    goal: tuple[float, float, float],
    goal_route: int,
    bound: float | None,
) -> CrossingTurns:
    """All pairwise intersections Q of non-parallel lines inside the box grown by two turn radii,
    and at each the ordered turns between the routes on the two lines; with a ``bound`` U, those
    whose lower bound exceeds U are left out (see :mod:`clotho_mission.planning.planner`)."""
    a_xy, psi_a = np.array(start[:2]), start[2]
    b_xy, psi_b = np.array(goal[:2]), goal[2]
    heads = table.headings
    n_dirs = heads.size
    n_classes = n_dirs // 2
    cos_k, sin_k = np.cos(heads), np.sin(heads)
    cls, mask = lines.cls, lines.mask
    ii, jj, t_i, t_j, q_x, q_y = _pairs(lines, box, 2.0 * radius)
    # ordered turns of the full graph (before any bound), for the reports: per pair of line
    # directions and orientation masks, how many of the 8 turns exist
    v4 = table.valid.reshape(n_classes, 2, n_classes, 2).astype(np.int64)  # [c1, o1, c2, o2]
    both_ways = v4 + np.transpose(v4, (2, 3, 0, 1))
    bits = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=np.int64)  # mask -> orientations
    count = np.einsum("aobp,mo,np->ambn", both_ways, bits, bits).reshape(4 * n_classes, -1)
    group = 4 * cls + mask
    full_turns = int(count[group[ii], group[jj]].sum())
    slack = table.slack()
    if bound is not None:
        # |A - T_in| + L + |T_out - B| >= |AQ| + |QB| - (2 offset - L): drop whole crossings
        # whose every turn is bounded out before expanding them
        s4 = slack.reshape(n_classes, 2, n_classes, 2).max(axis=(1, 3))
        pair_slack = np.maximum(s4, s4.T)[cls[ii], cls[jj]]
        reach = np.hypot(q_x - a_xy[0], q_y - a_xy[1]) + np.hypot(q_x - b_xy[0], q_y - b_xy[1])
        keep = np.flatnonzero(reach - pair_slack <= bound)
        reach = reach[keep]
        ii, jj, q_x, q_y = ii[keep], jj[keep], q_x[keep], q_y[keep]
        t_i, t_j = t_i[keep], t_j[keep]

    # -- the 8 turns per crossing, from per-direction tables ---------------------------------------
    c = np.arange(n_classes)
    head_i = 2 * c[:, None, None] + _O_I  # [ci, cj, v]
    head_j = 2 * c[None, :, None] + _O_J
    ka_t = np.where(_FORWARD, head_i, head_j).reshape(n_classes * n_classes, 8)
    kb_t = np.where(_FORWARD, head_j, head_i).reshape(n_classes * n_classes, 8)
    m = np.arange(4)
    has_t = ((m[:, None, None] >> _O_I) & (m[None, :, None] >> _O_J) & 1).astype(bool)
    pair_cls = cls[ii] * n_classes + cls[jj]
    exists = has_t.reshape(16, 8)[mask[ii] * 4 + mask[jj]] & table.valid[ka_t, kb_t][pair_cls]
    if bound is not None:
        # the same bound per turn, from the crossing alone (one gather of its slack)
        exists &= reach[:, None] - slack[ka_t, kb_t][pair_cls] <= bound
    sel = np.flatnonzero(exists)
    pair, variant = np.divmod(sel, 8)
    ka, kb = ka_t[pair_cls[pair], variant], kb_t[pair_cls[pair], variant]
    if bound is not None:
        # the lower bounds of the turns that remain, cheapest first, each on what the previous
        # one kept: |A - T_in| + L + |T_out - B|, then the Dubins distance A -> T_in in place of
        # the first term, then the Dubins distance T_out -> B in place of the last
        off, turn_m = table.offset_m[ka, kb], table.length_m[ka, kb]
        sx, sy = q_x[pair], q_y[pair]
        in_x, in_y = sx - off * cos_k[ka], sy - off * sin_k[ka]
        out_x, out_y = sx + off * cos_k[kb], sy + off * sin_k[kb]
        to_b = np.hypot(out_x - b_xy[0], out_y - b_xy[1])
        lower = np.hypot(in_x - a_xy[0], in_y - a_xy[1]) + turn_m + to_b
        kept = np.flatnonzero(lower <= bound)
        head = turn_m[kept] + _dubins_lower(
            a_xy, psi_a, in_x[kept], in_y[kept], heads[ka[kept]], radius
        )
        keep = head + to_b[kept] <= bound
        kept, head = kept[keep], head[keep]
        tail = _dubins_lower(
            b_xy, psi_b + math.pi, out_x[kept], out_y[kept], heads[kb[kept]] + math.pi, radius
        )
        last = kept[head + tail <= bound]
        pair, variant, ka, kb = pair[last], variant[last], ka[last], kb[last]
    fwd = _FORWARD[variant]
    route_i = 2 * ii[pair] + _O_I[variant]
    route_j = 2 * jj[pair] + _O_J[variant]
    src = np.where(fwd, route_i, route_j)
    dst = np.where(fwd, route_j, route_i)
    ti = t_i[pair] * (1.0 - 2.0 * _O_I[variant])
    tj = t_j[pair] * (1.0 - 2.0 * _O_J[variant])
    off = table.offset_m[ka, kb]
    t_in = np.where(fwd, ti, tj) - off
    t_out = np.where(fwd, tj, ti) + off
    # A turn that would have to start before A on the start route, or end after B on the goal
    # route, can never be on a path from A to B.
    ok = np.flatnonzero(~((src == 0) & (t_in < 0.0)) & ~((dst == goal_route) & (t_out > 0.0)))
    pair, ka, kb, off = pair[ok], ka[ok], kb[ok], off[ok]
    sx, sy = q_x[pair], q_y[pair]
    return CrossingTurns(
        full_turns=full_turns,
        src=src[ok],
        dst=dst[ok],
        t_in=t_in[ok],
        t_out=t_out[ok],
        ka=ka,
        kb=kb,
        q=np.stack([sx, sy], axis=-1),
        p_in=np.stack([sx - off * cos_k[ka], sy - off * sin_k[ka]], axis=-1),
        p_out=np.stack([sx + off * cos_k[kb], sy + off * sin_k[kb]], axis=-1),
    )
