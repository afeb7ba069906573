"""The clothoid / arc / clothoid turn between two crossing routes (paper Procedure 1).

A turn from route heading ``psi_in`` to ``psi_out`` is built once per ordered pair of directions
with the crossing point Q at the origin, then translated to every crossing (Algorithm 1). Its
entry T_in lies on the incoming route at distance ``offset_m`` before Q, its exit T_out on the
outgoing route at the same distance after Q (the turn is symmetric about the bisector).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.special import fresnel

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


@lru_cache(maxsize=64)
def arc_centre(limits: TurnLimits) -> tuple[float, float]:
    """(x_c, r_eff): where the circular arc of every Procedure 1 turn that reaches kappa_max is
    centred, relative to its entry T_in (incoming heading 0, left turn): x_c along the incoming
    route, r_eff to its left. The same for every heading change >= kappa_max^2 / sigma_max, since
    the entry clothoid is always the full one; r_eff = R + ~L^2 / (24 R) (the clothoid's shift)."""
    radius = limits.min_turn_radius_m
    first = Segment.clothoid(0.0, 0.0, 0.0, 0.0, limits.sigma_max, limits.clothoid_length_m)
    e, n, h, _ = first.end
    return (e - radius * math.sin(h), n + radius * math.cos(h))


def turn_metrics(
    delta_abs: NDArray[np.float64], limits: TurnLimits
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(offset_m, length_m) of :func:`make_turn` for heading changes ``|dpsi|`` (rad), vectorised.

    A turn is symmetric about the bisector at Q, and its midpoint M (end of the first half, heading
    dpsi / 2) lies on it, so offset = x_M + y_M tan(dpsi / 2): with an arc, M = C + R (sin, -cos)
    (dpsi / 2) gives offset = x_c + r_eff tan(dpsi / 2) (:func:`arc_centre`), length
    dpsi / kappa_max + kappa_max / sigma_max; without, M is the end of a clothoid of length
    sqrt(dpsi / sigma_max) (Fresnel integrals), length twice that."""
    d = np.asarray(delta_abs, dtype=float)
    kappa, sigma = limits.kappa_max, limits.sigma_max
    x_c, r_eff = arc_centre(limits)
    half = 0.5 * d
    with_arc = d / kappa - kappa / sigma > 0
    ell = np.sqrt(d / sigma)
    scale = math.sqrt(math.pi / sigma)
    s_f, c_f = fresnel(ell / scale)
    off_clothoid = scale * c_f + scale * s_f * np.tan(half)
    offset = np.where(with_arc, x_c + r_eff * np.tan(half), off_clothoid)
    length = np.where(with_arc, d / kappa + kappa / sigma, 2.0 * ell)
    return offset, length


def turn_points(
    delta_abs: NDArray[np.float64], limits: TurnLimits, n_points: int
) -> NDArray[np.float64]:
    """Points (N, n_points, 2) evenly spaced in arc length along :func:`make_turn`'s curve for
    each heading change ``|dpsi|``, as a left turn from heading 0 with T_in at the origin (mirror
    and rotate for others). The first half is the Fresnel clothoid, the arc is exact, the second
    half the first mirrored about the bisector (the turn is symmetric), so it is vectorised."""
    d = np.asarray(delta_abs, dtype=float)[:, None]
    kappa, sigma = limits.kappa_max, limits.sigma_max
    radius = 1.0 / kappa
    x_c, r_eff = arc_centre(limits)
    offset, length = turn_metrics(d[:, 0], limits)
    with_arc = (d / kappa - kappa / sigma > 0)[:, 0]
    ell = np.where(with_arc, kappa / sigma, np.sqrt(d[:, 0] / sigma))[:, None]
    s = np.linspace(0.0, 1.0, n_points)[None, :] * length[:, None]
    scale = math.sqrt(math.pi / sigma)

    def clothoid(u: NDArray[np.float64]) -> NDArray[np.float64]:
        s_f, c_f = fresnel(u / scale)
        return np.stack([scale * c_f, scale * s_f], axis=-1)

    first = clothoid(np.minimum(s, ell))
    theta = 0.5 * sigma * ell * ell + (s - ell) / radius
    arc = np.stack([x_c + radius * np.sin(theta), r_eff - radius * np.cos(theta)], axis=-1)
    back = clothoid(np.clip(length[:, None] - s, 0.0, None))
    w = np.stack([-np.sin(0.5 * d), np.cos(0.5 * d)], axis=-1)  # (N, 1, 2) bisector direction
    q = np.stack([offset, np.zeros_like(offset)], axis=-1)[:, None, :]
    rel = back - q
    second = q + 2.0 * np.sum(rel * w, axis=-1, keepdims=True) * w - rel
    in_arc = (s < length[:, None] - ell)[..., None]
    return np.where((s <= ell)[..., None], first, np.where(in_arc, arc, second))
