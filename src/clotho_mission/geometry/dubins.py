"""Obstacle-free Dubins distance, vectorised: the lower bound of every curvature-bounded path.

A path whose curvature never exceeds 1/R (every clothoid-arc-clothoid turn of the planner, every
straight line) is at least as long as the shortest Dubins path between the same two poses (Dubins
1957: the shortest curve with bounded curvature is one of the six words LSL, RSR, LSR, RSL, RLR,
LRL). The planner prunes its graph with this bound, and the peer benchmark reports it.

The six words follow Shkel & Lumelsky, "Classification of the Dubins set" (2001), in the
normalised frame (distance in turn radii, the start-goal line along the x axis).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

_TAU = 2.0 * np.pi
#: a turn within this of a full circle (rad) is rounding of no turn at all, and counts as 0
_FULL_TURN_EPS = 1e-9
#: closer than this (in turn radii) the six words lose their precision (the angle of a
#: vanishing chord is noise); the straight-line distance, a lower bound too, is used instead
_NEAR = 1e-3


def _mod2pi(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """x modulo 2 pi in [0, 2 pi), where a value a rounding error below 2 pi is 0. That can only
    lower a word's length, so the result stays a lower bound of the true distance."""
    y = np.mod(x, _TAU)
    return np.where(y > _TAU - _FULL_TURN_EPS, 0.0, y)


def dubins_distance(
    x0: ArrayLike,
    y0: ArrayLike,
    heading0_rad: ArrayLike,
    x1: ArrayLike,
    y1: ArrayLike,
    heading1_rad: ArrayLike,
    radius_m: float,
) -> NDArray[np.float64]:
    """Length (m) of the shortest Dubins path from each start pose to each goal pose.

    Arguments broadcast (ENU metres, ENU math headings in radians, 0 = east, counter-clockwise).
    Rounding never raises a result: within 1e-3 radii the straight-line distance is returned, and
    a turn a rounding error short of a full circle counts as none (both only lower the value, so
    it stays a lower bound of every curvature-bounded path; elsewhere it is the exact distance).
    """
    if not radius_m > 0:
        raise ValueError(f"radius_m must be positive, got {radius_m}")
    dx = (np.asarray(x1, dtype=float) - np.asarray(x0, dtype=float)) / radius_m
    dy = (np.asarray(y1, dtype=float) - np.asarray(y0, dtype=float)) / radius_m
    d = np.hypot(dx, dy)
    theta = np.arctan2(dy, dx)
    a = _mod2pi(np.asarray(heading0_rad, dtype=float) - theta)
    b = _mod2pi(np.asarray(heading1_rad, dtype=float) - theta)
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    cab = np.cos(a - b)
    d2 = d * d
    best = np.full(np.broadcast(d, a, b).shape, np.inf)

    with np.errstate(invalid="ignore"):
        # LSL
        p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sa - sb)
        tmp = np.arctan2(cb - ca, d + sa - sb)
        length = _mod2pi(tmp - a) + np.sqrt(p2) + _mod2pi(b - tmp)
        best = np.where(p2 >= 0, np.minimum(best, length), best)
        # RSR
        p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sb - sa)
        tmp = np.arctan2(ca - cb, d - sa + sb)
        length = _mod2pi(a - tmp) + np.sqrt(p2) + _mod2pi(tmp - b)
        best = np.where(p2 >= 0, np.minimum(best, length), best)
        # LSR
        p2 = -2.0 + d2 + 2.0 * cab + 2.0 * d * (sa + sb)
        p = np.sqrt(p2)
        tmp = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
        length = _mod2pi(tmp - a) + p + _mod2pi(tmp - b)
        best = np.where(p2 >= 0, np.minimum(best, length), best)
        # RSL
        p2 = -2.0 + d2 + 2.0 * cab - 2.0 * d * (sa + sb)
        p = np.sqrt(p2)
        tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        length = _mod2pi(a - tmp) + p + _mod2pi(b - tmp)
        best = np.where(p2 >= 0, np.minimum(best, length), best)
        # RLR
        c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
        p = _mod2pi(_TAU - np.arccos(np.clip(c, -1.0, 1.0)))
        t = _mod2pi(a - np.arctan2(ca - cb, d - sa + sb) + 0.5 * p)
        length = t + p + _mod2pi(a - b - t + p)
        best = np.where(np.abs(c) <= 1.0, np.minimum(best, length), best)
        # LRL
        c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
        p = _mod2pi(_TAU - np.arccos(np.clip(c, -1.0, 1.0)))
        t = _mod2pi(-a - np.arctan2(ca - cb, d + sa - sb) + 0.5 * p)
        length = t + p + _mod2pi(b - a - t + p)
        best = np.where(np.abs(c) <= 1.0, np.minimum(best, length), best)
    best = np.where(d < _NEAR, d, best)
    return np.asarray(best * radius_m, dtype=float)
