"""An independent peer for path lengths: the Dubins distance (shortest path with curvature at most
1/R between two poses, no zones), written from the six words of Shkel & Lumelsky (2001). A clothoid
path within the same curvature bound can never be shorter, so it is a lower bound for the planner.
Cross-checked against OMPL 2.0.1's DubinsStateSpace.distance (the README lists the figures)."""

from __future__ import annotations

import math


def _mod(x: float) -> float:
    return x % (2.0 * math.pi)


def dubins_length(
    start: tuple[float, float, float], goal: tuple[float, float, float], radius: float
) -> float:
    """Length (m) of the shortest Dubins path from (east, north, heading_rad) to another."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy) / radius
    theta = math.atan2(dy, dx)
    a, b = _mod(start[2] - theta), _mod(goal[2] - theta)
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    cab = math.cos(a - b)
    best = math.inf
    # LSL
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
    if p2 >= 0:
        t = _mod(-a + math.atan2(cb - ca, d + sa - sb))
        best = min(best, t + math.sqrt(p2) + _mod(b - math.atan2(cb - ca, d + sa - sb)))
    # RSR
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
    if p2 >= 0:
        t = _mod(a - math.atan2(ca - cb, d - sa + sb))
        best = min(best, t + math.sqrt(p2) + _mod(-b + math.atan2(ca - cb, d - sa + sb)))
    # LSR
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        w = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        best = min(best, _mod(-a + w) + p + _mod(-_mod(b) + w))
    # RSL
    p2 = d * d - 2 + 2 * cab - 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        w = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        best = min(best, _mod(a - w) + p + _mod(_mod(b) - w))
    # RLR
    c = (6.0 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8.0
    if abs(c) <= 1:
        p = _mod(2 * math.pi - math.acos(c))
        t = _mod(a - math.atan2(ca - cb, d - sa + sb) + p / 2)
        best = min(best, t + p + _mod(a - b - t + p))
    # LRL
    c = (6.0 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8.0
    if abs(c) <= 1:
        p = _mod(2 * math.pi - math.acos(c))
        t = _mod(-a - math.atan2(ca - cb, d + sa - sb) + p / 2)
        best = min(best, t + p + _mod(_mod(b) - a - t + p))
    return best * radius
