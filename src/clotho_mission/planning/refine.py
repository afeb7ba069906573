"""Refinement after the search: a local continuous optimisation of the graph's best path.

The graph's path is a polyline of crossing points A = P_0, Q_1 .. Q_n, P_{n+1} = B whose corners
are flown as Procedure 1 turns (the turn at Q_k between the headings of the legs into and out of
it). Its length is exact in closed form: the legs' lengths minus, per turn, 2 offset - length
(:func:`~clotho_mission.geometry.turns.turn_metrics`). The variables are the points: Q_1 slides
along the start route (the path must leave A with psi_A), Q_n along the goal route, the others
move freely; a move may also drop a point (merge two turns into one). A candidate is kept only if

- every turn is still a Procedure 1 primitive (same turn side, heading change in (0, cap]), so the
  curvature and sharpness bounds hold by construction, and every straight piece between turns
  has non-negative length (T_out of one turn before T_in of the next);
- it passes the graph's own exact clearance tests (turn outlines against the zones grown by the
  outline sagitta, straight pieces against the grown zones), so it is as safe as any graph path;
- it is strictly shorter.

So the result is never longer and never less safe than the input. The search is a compass
(pattern) search with the length's numerical gradient as an extra direction, per point, with
steps halving from ``first_step_m`` to ``last_step_m``: derivative-free where the clearance is
active (the path pressed against a zone corner slides along it), cheap where it is not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.geometry.turns import MIN_TURN_RAD, make_turn, turn_metrics, wrap_angle
from clotho_mission.planning.clearance import ZoneChecker
from clotho_mission.planning.tangents import turns_clear


def _cross(u: NDArray[np.float64], v: NDArray[np.float64]) -> float:
    return float(u[0] * v[1] - u[1] * v[0])


#: a curvature this small (1/m) ends a turn when splitting a path into turns
_FLAT = 1e-9
#: moves shorter than this (m) do not count as a gain
_MIN_GAIN_M = 1e-4


@dataclass(frozen=True)
class Polyline:
    """A path as crossing points: A with psi_A, the points Q (n, 2), B with psi_B, turn sides."""

    a: NDArray[np.float64]
    psi_a: float
    b: NDArray[np.float64]
    psi_b: float
    q: NDArray[np.float64]
    sides: NDArray[np.float64]


def polyline_of(path: Path, limits: TurnLimits) -> Polyline:
    """The crossing points of a path of lines and Procedure 1 turns (as the graph assembles it)."""
    turns: list[list[Segment]] = []
    current: list[Segment] = []
    for seg in path.segments:
        if seg.kind == "line":
            continue
        current.append(seg)
        if abs(seg.kappa1) < _FLAT:
            turns.append(current)
            current = []
    a_e, a_n, psi_a = path.start_pose
    b_e, b_n, psi_b = path.end_pose
    q, sides = [], []
    for turn in turns:
        h_in = turn[0].heading0
        h_out = float(turn[-1].heading_at(turn[-1].length_m))
        delta = wrap_angle(h_out - h_in)
        (offset,), _ = turn_metrics(np.array([abs(delta)]), limits)
        q.append(
            (turn[0].east0 + offset * math.cos(h_in), turn[0].north0 + offset * math.sin(h_in))
        )
        sides.append(math.copysign(1.0, delta))
    return Polyline(
        np.array([a_e, a_n]),
        psi_a,
        np.array([b_e, b_n]),
        psi_b,
        np.array(q, dtype=float).reshape(-1, 2),
        np.array(sides),
    )


def _unseen(
    keys: Sequence[tuple[float, ...]], memo: Mapping[tuple[float, ...], bool]
) -> dict[tuple[float, ...], int]:
    """Each key not in ``memo``, with the index of its first occurrence in ``keys`` (in order)."""
    new: dict[tuple[float, ...], int] = {}
    for i, key in enumerate(keys):
        if key not in memo and key not in new:
            new[key] = i
    return new


class _Problem:
    """Lengths, validity, clearance and the Path of the polyline's variants."""

    def __init__(self, base: Polyline, checker: ZoneChecker, limits: TurnLimits, cap_rad: float):
        self.base = base
        self.checker = checker
        self.limits = limits
        self.cap = cap_rad
        self.u_a = np.array([math.cos(base.psi_a), math.sin(base.psi_a)])
        self.u_b = np.array([math.cos(base.psi_b), math.sin(base.psi_b)])
        self.checks = 0  # clearance tests run
        self.evals = 0  # candidate geometries evaluated
        self._turns: dict[tuple[float, ...], bool] = {}  # clearance by exact turn placement
        self._lines: dict[tuple[float, ...], bool] = {}  # and by exact straight piece

    def geometry(self, q: NDArray[np.float64], sides: NDArray[np.float64]) -> dict | None:
        """Headings, turns and straight pieces of the points ``q``; None if a turn is not a valid
        primitive on its side or a straight piece would be negative."""
        self.evals += 1
        return self.geometries(q[None], sides)[0]

    def geometries(self, qs: NDArray[np.float64], sides: NDArray[np.float64]) -> list[dict | None]:
        """:meth:`geometry` of each of the point sets ``qs`` (m, n, 2) at once (every operation is
        elementwise or per row, so each row's figures are bit for bit those of a lone call); not
        counted in ``evals`` (the caller counts the ones the search would have made)."""
        m, n = qs.shape[0], qs.shape[1]
        legs = qs[:, 1:] - qs[:, :-1]
        heads = np.concatenate(
            [
                np.full((m, 1), self.base.psi_a),
                np.arctan2(legs[..., 1], legs[..., 0]),
                np.full((m, 1), self.base.psi_b),
            ],
            axis=1,
        )
        delta = np.remainder(heads[:, 1:] - heads[:, :-1] + math.pi, 2 * math.pi) - math.pi
        ok = ~(
            np.any(delta * sides <= MIN_TURN_RAD, axis=1) | np.any(np.abs(delta) > self.cap, axis=1)
        )
        offset, length = turn_metrics(np.abs(delta), self.limits)
        d_a = qs[:, 0] - self.base.a
        d_b = self.base.b - qs[:, -1]
        first = d_a[:, 0] * self.u_a[0] + d_a[:, 1] * self.u_a[1]
        last = d_b[:, 0] * self.u_b[0] + d_b[:, 1] * self.u_b[1]
        # Q_1 must lie on the start route, Q_n on the goal route
        if n:
            ok &= np.abs(self.u_a[0] * d_a[:, 1] - self.u_a[1] * d_a[:, 0]) <= 1e-6
            ok &= np.abs(self.u_b[0] * d_b[:, 1] - self.u_b[1] * d_b[:, 0]) <= 1e-6
        spans = np.concatenate(
            [first[:, None], np.hypot(legs[..., 0], legs[..., 1]), last[:, None]], axis=1
        )
        zero = np.zeros((m, 1))
        straight = (
            spans - np.concatenate([zero, offset], axis=1) - np.concatenate([offset, zero], axis=1)
        )
        ok &= ~np.any(straight < 0.0, axis=1)
        total = spans.sum(axis=1) - (2.0 * offset - length).sum(axis=1)
        return [
            {"heads": heads[i], "delta": delta[i], "offset": offset[i], "length": float(total[i])}
            if ok[i]
            else None
            for i in range(m)
        ]

    def clear(self, q: NDArray[np.float64], geo: dict) -> bool:
        """The graph's exact clearance tests on every turn and straight piece (a move changes
        only a few of them: the others are remembered by their exact coordinates)."""
        if self.checker.empty:
            return True
        self.checks += 1
        turns, lines = self._pieces(q[None], geo["heads"][None], geo["offset"][None])
        keys = self._test_turns(turns[0], np.zeros(len(q), dtype=np.int64))
        if not all(self._turns[key] for key in keys):
            return False
        return all(self._lines.get(key, True) for key in self._test_lines(lines[0]))

    def prefetch(self, candidates: Sequence[tuple[NDArray[np.float64], dict]]) -> None:
        """Test, in one batch, every turn and straight piece of ``candidates`` (points, geometry;
        all with the same number of points) not tested yet, and remember the answers:
        :meth:`clear` then finds them. Not counted in ``checks`` (the search counts the tests it
        makes). The turns new to each candidate are outlined as a call of their own would
        outline them (``groups`` of tangents.turns_clear), so prefetching changes no answer,
        only how many calls the tests take (a call cost about 0.5 ms however few turns it
        tested: 706 calls for zone field 1's eight aircraft, 173 with prefetching)."""
        if self.checker.empty or not candidates:
            return
        qs = np.stack([c[0] for c in candidates])
        heads = np.stack([c[1]["heads"] for c in candidates])
        offsets = np.stack([c[1]["offset"] for c in candidates])
        turns, lines = self._pieces(qs, heads, offsets)
        m, n = qs.shape[0], qs.shape[1]
        self._test_turns(turns.reshape(m * n, -1), np.repeat(np.arange(m), n))
        self._test_lines(lines.reshape(m * (n + 1), -1))

    def _pieces(
        self, qs: NDArray[np.float64], heads: NDArray[np.float64], offsets: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Of candidates (m, n, 2) with their headings (m, n + 1) and turn offsets (m, n): each
        turn as (Q, heading in, heading out, T_in, T_out) (m, n, 8), and each straight piece
        as (start, end) (m, n + 1, 4): A to the first turn, between turns, the last to B."""
        h_in, h_out = heads[:, :-1], heads[:, 1:]
        p_in = qs - offsets[..., None] * np.stack([np.cos(h_in), np.sin(h_in)], axis=-1)
        p_out = qs + offsets[..., None] * np.stack([np.cos(h_out), np.sin(h_out)], axis=-1)
        m = qs.shape[0]
        starts = np.concatenate([np.broadcast_to(self.base.a, (m, 1, 2)), p_out], axis=1)
        ends = np.concatenate([p_in, np.broadcast_to(self.base.b, (m, 1, 2))], axis=1)
        turns = np.concatenate([qs, h_in[..., None], h_out[..., None], p_in, p_out], axis=-1)
        return turns, np.concatenate([starts, ends], axis=-1)

    def _test_turns(
        self, rows: NDArray[np.float64], groups: NDArray[np.int64]
    ) -> list[tuple[float, ...]]:
        """Test the turns (rows of :meth:`_pieces`) not remembered yet; their memo keys."""
        keys = [tuple(r[:4]) for r in rows.tolist()]
        new = _unseen(keys, self._turns)
        if new:
            idx = np.fromiter(new.values(), dtype=np.int64, count=len(new))
            r = rows[idx]
            ok = turns_clear(
                self.checker, self.limits, r[:, 2], r[:, 3], r[:, 0:2], r[:, 4:6], r[:, 6:8],
                groups[idx],
            )  # fmt: skip
            self._turns.update(zip(new, ok.tolist()))
        return keys

    def _test_lines(self, rows: NDArray[np.float64]) -> list[tuple[float, ...]]:
        """Test the straight pieces (rows of :meth:`_pieces`) not remembered yet (a piece of
        zero length is none); their memo keys."""
        keys = [tuple(r) for r in rows.tolist()]
        new = _unseen(keys, self._lines)
        if new:
            idx = np.fromiter(new.values(), dtype=np.int64, count=len(new))
            r = rows[idx]
            real = np.hypot(r[:, 2] - r[:, 0], r[:, 3] - r[:, 1]) > 1e-9
            lines = shapely.linestrings(np.stack([r[real, 0:2], r[real, 2:4]], axis=1))
            hit = shapely.intersects(lines, self.checker.line_check)
            self._lines.update(
                (key, not h) for key, h in zip((k for k, f in zip(new, real) if f), hit.tolist())
            )
        return keys

    def path(self, q: NDArray[np.float64], geo: dict) -> Path:
        heads, off = geo["heads"], geo["offset"]
        segments: list[Segment] = []
        pos = self.base.a
        for k in range(len(q)):
            t_in = q[k] - off[k] * np.array([math.cos(heads[k]), math.sin(heads[k])])
            run = float(np.hypot(*(t_in - pos)))
            segments.append(Segment.line(float(pos[0]), float(pos[1]), float(heads[k]), run))
            placed = make_turn(float(heads[k]), float(heads[k + 1]), self.limits).placed_at(
                float(q[k, 0]), float(q[k, 1])
            )
            segments += placed
            e, n, _, _ = placed[-1].end
            pos = np.array([e, n])
        run = float(np.hypot(*(self.base.b - pos)))
        segments.append(Segment.line(float(pos[0]), float(pos[1]), float(heads[-1]), run))
        return Path.from_segments(segments)


def _points(problem: _Problem, x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """The points Q from the variables: Q_1 = A + x_0 u_A, Q_n = B - x_-1 u_B, the rest free."""
    return _points_many(problem, x[None], n)[0]


def _points_many(problem: _Problem, xs: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """:func:`_points` of each row of ``xs`` (m, dim), elementwise: (m, n, 2)."""
    base = problem.base
    first = base.a + xs[:, :1] * problem.u_a
    last = base.b - xs[:, -1:] * problem.u_b
    middle = xs[:, 1:-1].reshape(len(xs), -1, 2)
    return np.concatenate([first[:, None, :], middle, last[:, None, :]], axis=1)


def _variables(problem: _Problem, q: NDArray[np.float64]) -> NDArray[np.float64]:
    base = problem.base
    first = float((q[0] - base.a) @ problem.u_a)
    last = float((base.b - q[-1]) @ problem.u_b)
    return np.concatenate([[first], q[1:-1].ravel(), [last]])


def refine_path(
    path: Path,
    checker: ZoneChecker,
    limits: TurnLimits,
    max_turn_rad: float,
    *,
    first_step_m: float = 16.0,
    last_step_m: float = 0.01,
    max_checks: int = 300,
    max_evals: int = 1500,
) -> Path:
    """The path, locally shortened (module docstring); never longer than ``path``. The search
    stops after ``max_checks`` clearance tests or ``max_evals`` candidate geometries."""
    base = polyline_of(path, limits)
    problem = _Problem(base, checker, limits, max_turn_rad)
    q, sides = base.q, base.sides
    if len(q) < 2:
        return path
    geo = problem.geometry(q, sides)
    if geo is None or abs(geo["length"] - path.length_m) > 1e-3 or not problem.clear(q, geo):
        return path  # not a path of this structure (never expected): leave it alone
    best = geo["length"]
    step = first_step_m
    while step >= last_step_m and problem.checks < max_checks and problem.evals < max_evals:
        improved = False
        # drop a point: merge its two turns into one at the crossing of the neighbouring legs
        for k in range(len(q) - 1):
            merged = _merged(problem, q, sides, k)
            if merged is None:
                continue
            mq, ms, mgeo = merged
            if mgeo["length"] < best - _MIN_GAIN_M and problem.clear(mq, mgeo):
                q, sides, geo, best = mq, ms, mgeo, mgeo["length"]
                improved = True
                break
        if len(q) < 2:
            break
        x = _variables(problem, q)
        directions = _directions(problem, x, sides, len(q))
        # the first candidate of every direction, at once (geometry is pure, so evaluating them
        # ahead changes nothing; only those the search reaches count as evaluations)
        firsts_q = _points_many(problem, x[None, :] + step * np.stack(directions), len(q))
        firsts = problem.geometries(firsts_q, sides)
        # their clearance too, in one batch, for those that would shorten the path
        problem.prefetch(
            [
                (firsts_q[k], g)
                for k, g in enumerate(firsts)
                if g is not None and g["length"] < best - _MIN_GAIN_M
            ]
        )
        for k, direction in enumerate(directions):
            # the first direction that shortens the path is followed while it does, doubling
            # the step; then the directions are recomputed
            scale = step
            while problem.checks < max_checks and problem.evals < max_evals:
                cand_x = x + scale * direction
                if scale == step:  # not moved yet along this direction: x is the sweep's
                    problem.evals += 1
                    cand_q, cand = firsts_q[k], firsts[k]
                else:
                    cand_q = _points(problem, cand_x, len(q))
                    cand = problem.geometry(cand_q, sides)
                if cand is None or cand["length"] >= best - _MIN_GAIN_M:
                    break
                if not problem.clear(cand_q, cand):
                    break
                x, q, geo, best = cand_x, cand_q, cand, cand["length"]
                improved = True
                scale *= 2.0
            if improved:
                break
        if not improved:
            step *= 0.5
    return problem.path(q, geo) if best < path.length_m - _MIN_GAIN_M else path


def _merged(
    problem: _Problem, q: NDArray[np.float64], sides: NDArray[np.float64], k: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], dict] | None:
    """Turns k and k + 1 (same side) replaced by one at the crossing of the legs into k and out of
    k + 1; None where they do not cross ahead."""
    if sides[k] != sides[k + 1]:
        return None
    p0 = problem.base.a if k == 0 else q[k - 1]
    u0 = problem.u_a if k == 0 else (q[k] - p0) / np.hypot(*(q[k] - p0))
    p1 = problem.base.b if k + 1 == len(q) - 1 else q[k + 2]
    u1 = problem.u_b if k + 1 == len(q) - 1 else (p1 - q[k + 1]) / np.hypot(*(p1 - q[k + 1]))
    cross = _cross(u0, u1)
    if abs(cross) < 1e-12:
        return None
    t = _cross(q[k + 1] - q[k], u1) / cross
    point = q[k] + t * u0
    if t < 0 or float((point - q[k + 1]) @ u1) > 0:
        return None
    mq = np.concatenate([q[:k], point[None, :], q[k + 2 :]])
    ms = np.concatenate([sides[:k], sides[k : k + 1], sides[k + 2 :]])
    geo = problem.geometry(mq, ms)
    return None if geo is None else (mq, ms, geo)


def _directions(
    problem: _Problem, x: NDArray[np.float64], sides: NDArray[np.float64], n: int
) -> Sequence[NDArray[np.float64]]:
    """Unit moves: the negative length gradient (numerical, central), per point its gradient and
    the perpendicular, and every coordinate both ways."""
    dim = x.size
    h = 1e-4
    step = h * np.eye(dim)
    geos = problem.geometries(_points_many(problem, np.concatenate([x + step, x - step]), n), sides)
    problem.evals += 2 * dim
    grad = np.zeros(dim)
    for i in range(dim):
        plus, minus = geos[i], geos[dim + i]
        if plus is not None and minus is not None:
            grad[i] = (plus["length"] - minus["length"]) / (2 * h)
    out: list[NDArray[np.float64]] = []
    norm = float(np.linalg.norm(grad))
    if norm > 0:
        out.append(-grad / norm)
    blocks = [[0]] + [[1 + 2 * k, 2 + 2 * k] for k in range(n - 2)] + [[dim - 1]]
    for idx in blocks:
        g = grad[idx]
        gn = float(np.linalg.norm(g))
        if len(idx) == 2 and gn > 0:
            for v in (-g / gn, np.array([-g[1], g[0]]) / gn, np.array([g[1], -g[0]]) / gn):
                d = np.zeros(dim)
                d[idx] = v
                out.append(d)
        for i in idx:
            for s in (-1.0, 1.0):
                d = np.zeros(dim)
                d[i] = s
                out.append(d)
    return out
