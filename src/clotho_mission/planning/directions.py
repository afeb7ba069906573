"""The admissible directions D~ (paper eq. 5) and the turn table built once per ordered pair."""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.geometry.turns import TurnPrimitive, make_turn, wrap_angle

#: headings closer than this (rad, modulo pi) are one line direction
_SAME_RAD = 1e-12


@dataclass(frozen=True)
class DirectionSet:
    """Oriented admissible directions.

    ``headings[k]`` is an ENU heading (rad); ``line[k]`` the index of its undirected line direction
    (two headings share a line when they are opposite). Routes with the same ``line`` are parallel
    and never cross. ``start`` / ``goal`` index the exact start and goal headings.
    """

    headings: NDArray[np.float64]
    line: NDArray[np.int64]
    start: int
    goal: int

    @property
    def count(self) -> int:
        return int(self.headings.size)


def _line_distance(a: float, b: float) -> float:
    """Angle between two undirected directions, in [0, pi/2]."""
    d = abs(math.remainder(a - b, math.pi))
    return d


def admissible_directions(
    n: int,
    edge_headings: Iterable[float],
    psi_start: float,
    psi_goal: float,
    tol_rad: float,
) -> DirectionSet:
    """D~ = prescribed directions k*pi/n (k = 0..n-1) in both orientations, plus both orientations
    of every zone edge and of the start and goal headings (Algorithm 1, eq. 5).

    The start and goal headings are kept exactly (the path must leave A with psi_A and reach B with
    psi_B); every other candidate is dropped when it lies within ``tol_rad`` (modulo pi) of one
    already kept. Priority: start, goal, zone edges, prescribed.
    """
    kept: list[float] = []  # representative heading of each line direction

    def add(heading: float, exact: bool) -> None:
        for h in kept:
            dist = _line_distance(h, heading)
            if dist < _SAME_RAD or (not exact and dist < tol_rad):
                return
        kept.append(heading)

    add(psi_start, True)
    add(psi_goal, True)
    for h in edge_headings:
        add(h, False)
    for k in range(n):
        add(k * math.pi / n, False)

    headings: list[float] = []
    line: list[int] = []
    for i, h in enumerate(kept):
        headings += [wrap_angle(h), wrap_angle(h + math.pi)]
        line += [i, i]
    arr = np.array(headings)
    # The start/goal heading is kept exactly as given: wrap_angle is exact for values in (-pi, pi].
    arr[0] = psi_start if -math.pi < psi_start <= math.pi else wrap_angle(psi_start)
    goal_line = next(i for i, h in enumerate(kept) if _line_distance(h, psi_goal) < _SAME_RAD)
    g0 = 2 * goal_line
    goal = g0 if abs(wrap_angle(arr[g0] - psi_goal)) < 1e-9 else g0 + 1
    arr[goal] = wrap_angle(psi_goal)
    return DirectionSet(headings=arr, line=np.array(line, dtype=np.int64), start=0, goal=goal)


class TurnTable:
    """Procedure 1 turns for every ordered pair (a, b) of admissible directions, built once and
    translated to every crossing (Algorithm 1).

    A turn's offset, length and shape depend only on |dpsi| (Procedure 1 is invariant under rotation
    and mirroring), so :func:`make_turn` runs once per distinct |dpsi| for the table; the exact
    primitive of a pair, placed with its own headings, is made on demand (``primitive``) for the few
    turns a path uses. Pairs that are parallel or turn by more than the cap are not ``valid``.
    """

    def __init__(self, directions: DirectionSet, limits: TurnLimits, max_turn_rad: float):
        h = directions.headings
        delta = np.vectorize(wrap_angle, otypes=[float])(h[None, :] - h[:, None])
        parallel = directions.line[:, None] == directions.line[None, :]
        self.valid: NDArray[np.bool_] = ~parallel & (np.abs(delta) <= max_turn_rad)
        self.delta: NDArray[np.float64] = np.where(self.valid, delta, 0.0)
        mag = np.abs(self.delta)
        # one canonical (left, heading_in = 0) turn per distinct |dpsi|
        keys, first, inverse = np.unique(
            np.round(mag, 12).ravel(), return_index=True, return_inverse=True
        )
        self._canonical: list[TurnPrimitive | None] = []
        offsets = np.zeros(keys.size)
        lengths = np.zeros(keys.size)
        for i in range(keys.size):
            value = float(mag.ravel()[first[i]])
            if keys[i] == 0.0:
                self._canonical.append(None)
                continue
            turn = _canonical_turn(value, limits)
            self._canonical.append(turn)
            offsets[i], lengths[i] = turn.offset_m, turn.length_m
        self._class = inverse.reshape(mag.shape)
        self.offset_m: NDArray[np.float64] = np.where(self.valid, offsets[self._class], np.inf)
        self.length_m: NDArray[np.float64] = np.where(self.valid, lengths[self._class], np.inf)
        self.headings = h
        self.limits = limits
        self._primitives: dict[tuple[int, int], TurnPrimitive] = {}
        self._outlines: dict[tuple[int, int], NDArray[np.float64]] = {}

    def primitive(self, a: int, b: int) -> TurnPrimitive:
        """The exact turn from heading a to heading b (make_turn), Q at the origin."""
        key = (a, b)
        if key not in self._primitives:
            if not self.valid[a, b]:
                raise ValueError(f"no turn from direction {a} to {b}")
            self._primitives[key] = make_turn(
                float(self.headings[a]), float(self.headings[b]), self.limits
            )
        return self._primitives[key]

    def outline(self, a: int, b: int) -> NDArray[np.float64]:
        """The turn's outline polyline relative to Q: the canonical outline mirrored for a right
        turn and rotated to heading a (equal to make_turn's own outline to rounding)."""
        key = (a, b)
        if key not in self._outlines:
            canon = self._canonical[int(self._class[a, b])]
            if canon is None or not self.valid[a, b]:
                raise ValueError(f"no turn from direction {a} to {b}")
            pts = canon.outline.copy()
            if self.delta[a, b] < 0:
                pts[:, 1] = -pts[:, 1]
            c, s = math.cos(self.headings[a]), math.sin(self.headings[a])
            self._outlines[key] = pts @ np.array([[c, s], [-s, c]])
        return self._outlines[key]

    def slack(self) -> NDArray[np.float64]:
        """2 offset - length per pair (0 where invalid): how much shorter than the two tangent
        legs Q - T_in, T_out - Q the turn is, used to bound paths through a crossing."""
        off = np.where(self.valid, self.offset_m, 0.0)
        return np.where(self.valid, 2.0 * off - np.where(self.valid, self.length_m, 0.0), 0.0)


#: memo of canonical turns (|dpsi|, limits) -> primitive, and of whole tables, so that the
#: bounded attempts of one search and the aircraft of one fleet (sharing the zone-edge and
#: prescribed directions) build each Procedure 1 turn once; bounded in size, results unchanged
_CANONICAL: OrderedDict[tuple[float, TurnLimits], TurnPrimitive] = OrderedDict()
_TABLES: OrderedDict[tuple[bytes, bytes, int, int, TurnLimits, float], TurnTable] = OrderedDict()
_CANONICAL_MAX = 20000
_TABLES_MAX = 4


def _remember(memo: OrderedDict[Any, Any], key: Any, value: Any, size: int) -> None:
    memo[key] = value
    if len(memo) > size:
        memo.popitem(last=False)


def _canonical_turn(turn_rad: float, limits: TurnLimits) -> TurnPrimitive:
    """make_turn(0, turn_rad, limits), memoised (a pure function of its arguments)."""
    key = (turn_rad, limits)
    turn = _CANONICAL.get(key)
    if turn is None:
        turn = make_turn(0.0, turn_rad, limits)
        _remember(_CANONICAL, key, turn, _CANONICAL_MAX)
    return turn


def build_turn_table(
    directions: DirectionSet, limits: TurnLimits, max_turn_rad: float
) -> TurnTable:
    """The turn table of Algorithm 1 (paper: "(n~+1)(n~+2)/2 clothoid-based paths ...
    successively translated in any intersection point"), memoised per direction set."""
    key = (
        directions.headings.tobytes(),
        directions.line.tobytes(),
        directions.start,
        directions.goal,
        limits,
        max_turn_rad,
    )
    table = _TABLES.get(key)
    if table is None:
        table = TurnTable(directions, limits, max_turn_rad)
        _remember(_TABLES, key, table, _TABLES_MAX)
    return table
