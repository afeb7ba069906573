"""The clothoid / arc / clothoid turn between two crossing routes (paper Procedure 1).

A turn from route heading ``psi_in`` to ``psi_out`` is built once per ordered pair of directions
with the crossing point Q at the origin, then translated to every crossing (Algorithm 1). Its
entry T_in lies on the incoming route at distance ``offset_m`` before Q, its exit T_out on the
outgoing route at the same distance after Q (the turn is symmetric about the bisector).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.geometry.segments import Segment

#: heading changes this close to 0 or pi are refused: parallel routes do not cross, and a reversal
#: would put T_in and T_out infinitely far from Q
MIN_TURN_RAD = 1e-9
MAX_TURN_RAD = math.pi - 1e-6


def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    a = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


@dataclass(frozen=True)
class TurnPrimitive:
    """A flyable turn, placed with the crossing Q at the origin.

    ``segments`` start at T_in = -offset * u_in and end at T_out = +offset * u_out.
    ``arc_length_m`` is Procedure 1's l (negative when the clothoids do not reach kappa_max).
    """

    heading_in: float
    heading_out: float
    delta: float  # signed heading change, rad, in (-pi, pi)
    limits: TurnLimits
    arc_length_m: float  # Procedure 1 step 3's l
    offset_m: float
    length_m: float
    segments: tuple[Segment, ...]

    @property
    def entry(self) -> tuple[float, float]:
        return (
            -self.offset_m * math.cos(self.heading_in),
            -self.offset_m * math.sin(self.heading_in),
        )

    @property
    def exit(self) -> tuple[float, float]:
        return (
            self.offset_m * math.cos(self.heading_out),
            self.offset_m * math.sin(self.heading_out),
        )

    @property
    def peak_curvature(self) -> float:
        return max(abs(s.kappa0) for s in self.segments) if len(self.segments) > 1 else 0.0

    def placed_at(self, east: float, north: float) -> tuple[Segment, ...]:
        """The turn's segments with Q at (east, north)."""
        return tuple(s.translated(east, north) for s in self.segments)

    @cached_property
    def outline(self) -> NDArray[np.float64]:
        """A polyline (N, 2) along the turn relative to Q, for clearance checks.

        Chord spacing keeps the sagitta below 0.05 m, so a test against zones is conservative
        once the zones are grown by that much.
        """
        step = math.sqrt(8.0 * 0.05 / self.limits.kappa_max)
        points = [self.segments[0].position_at(np.array([0.0]))]
        for seg in self.segments:
            n = max(2, int(math.ceil(seg.length_m / step)) + 1)
            points.append(seg.position_at(np.linspace(0.0, seg.length_m, n))[1:])
        return np.concatenate(points)


def make_turn(heading_in: float, heading_out: float, limits: TurnLimits) -> TurnPrimitive:
    """Procedure 1: the shortest symmetric clothoid(-arc-)clothoid turn from ``heading_in`` to
    ``heading_out`` (ENU radians) within ``limits``.

    Step 2: Delta s_max = 2 kappa_max / sigma_max. Step 3: l = Delta psi / kappa_max - Delta s_max / 2;
    l > 0 gives an arc of length l between two full clothoids, l <= 0 two clothoids of length
    sqrt(Delta psi / sigma_max) peaking at sigma_max * sqrt(Delta psi / sigma_max) <= kappa_max.
    Step 5: the curve is translated so it is tangent to both routes.
    """
    delta = wrap_angle(heading_out - heading_in)
    turn = abs(delta)
    if turn < MIN_TURN_RAD or turn > MAX_TURN_RAD:
        raise ValueError(f"heading change {math.degrees(delta):.6f} deg cannot be turned")
    sign = 1.0 if delta > 0 else -1.0
    kappa_max, sigma_max = limits.kappa_max, limits.sigma_max
    arc = turn / kappa_max - kappa_max / sigma_max
    if arc > 0:
        clothoid_len = kappa_max / sigma_max
        peak = kappa_max
    else:
        clothoid_len = math.sqrt(turn / sigma_max)
        peak = sigma_max * clothoid_len
    # Build at the origin with heading_in, then place.
    pieces: list[Segment] = []
    first = Segment.clothoid(0.0, 0.0, heading_in, 0.0, sign * sigma_max, clothoid_len)
    pieces.append(first)
    e, n, h, _ = first.end
    if arc > 0:
        middle = Segment.arc(e, n, h, sign * peak, arc)
        pieces.append(middle)
        e, n, h, _ = middle.end
    pieces.append(Segment.clothoid(e, n, h, sign * peak, -sign * sigma_max, clothoid_len))
    end_e, end_n, _, _ = pieces[-1].end
    # T_out - T_in = d (u_in + u_out): solve for d along the bisector.
    bis = np.array(
        [math.cos(heading_in) + math.cos(heading_out), math.sin(heading_in) + math.sin(heading_out)]
    )
    offset = float(np.dot([end_e, end_n], bis) / np.dot(bis, bis))
    t_in = (-offset * math.cos(heading_in), -offset * math.sin(heading_in))
    placed = tuple(p.translated(*t_in) for p in pieces)
    length = 2.0 * clothoid_len + max(arc, 0.0)
    return TurnPrimitive(
        heading_in=heading_in,
        heading_out=heading_out,
        delta=delta,
        limits=limits,
        arc_length_m=turn / kappa_max - kappa_max / sigma_max,
        offset_m=offset,
        length_m=length,
        segments=placed,
    )
