"""What a fleet flew, measured against its plan: A passages, arrivals, the closest pair (pure).

The track is what was flown (every navigation tick, from the simulated vehicles' truth, or any
recorder): times (vehicle seconds) and positions in the plan's ENU frame. A vehicle passes a
point P with heading h when it first crosses the line through P perpendicular to h within
:data:`PASS_RADIUS_M` of P (interpolated between samples); B counts only after A. Against the
plan: each vehicle's passage of A is measured from the common instant T0 (vehicle time of the
plan's t = 0), its arrival at B against ``T0 + planned arrival``; the closest pair is the
smallest 3-D distance of any two vehicles over the samples from ``from_s`` on (the whole flight
from the holds on, or a phase of it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: a passage counts within this distance of the point (m)
PASS_RADIUS_M = 150.0


@dataclass(frozen=True, eq=False)
class FlownTrack:
    """Samples (T,) and positions (T, V) in the plan's ENU frame; ``item`` the current seq."""

    sysids: tuple[int, ...]
    t_s: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    up_m: FloatArray
    item: NDArray[np.int64]


@dataclass(frozen=True)
class Pose:
    east_m: float
    north_m: float
    heading_rad: float  # ENU: 0 = east, counter-clockwise


@dataclass(frozen=True)
class FlownFigures:
    ids: tuple[str, ...]
    a_pass_s: tuple[float, ...]  # vehicle time of each passage of A (NaN: never)
    arrival_s: tuple[float, ...]  # vehicle time of each arrival at B (NaN: never)
    a_error_s: tuple[float, ...]  # passage of A minus T0
    arrival_error_s: tuple[float, ...]  # arrival minus (T0 + planned arrival)
    closest: tuple[str, str, float, float]  # (a, b, distance m, vehicle time)

    @property
    def a_spread_s(self) -> float:
        return _spread(self.a_pass_s)

    @property
    def arrival_spread_s(self) -> float:
        return _spread(self.arrival_s)

    @property
    def worst_arrival_error_s(self) -> float:
        errors = [abs(e) for e in self.arrival_error_s]
        return max(errors) if errors and all(math.isfinite(e) for e in errors) else math.inf


def _spread(values: Sequence[float]) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.max(v) - np.min(v)) if np.all(np.isfinite(v)) else math.inf


def passage_s(
    t_s: FloatArray, east_m: FloatArray, north_m: FloatArray, at: Pose, after_s: float = -math.inf
) -> float:
    """The first crossing of ``at``'s finish line after ``after_s`` within the pass radius."""
    f = (east_m - at.east_m) * math.cos(at.heading_rad) + (north_m - at.north_m) * math.sin(
        at.heading_rad
    )
    near = np.hypot(east_m - at.east_m, north_m - at.north_m) <= PASS_RADIUS_M
    ok = near[1:] & near[:-1] & (f[:-1] < 0) & (f[1:] >= 0) & (t_s[1:] > after_s)
    hits = np.nonzero(ok)[0]
    if hits.size == 0:
        return math.nan
    k = int(hits[0])
    frac = -f[k] / max(f[k + 1] - f[k], 1e-12)
    return float(t_s[k] + frac * (t_s[k + 1] - t_s[k]))


def flown_figures(
    track: FlownTrack,
    ids: Sequence[str],
    starts: Sequence[Pose],
    goals: Sequence[Pose],
    planned_arrival_s: Sequence[float],
    t0_s: float,
    from_s: float = -math.inf,
) -> FlownFigures:
    """The figures of one flight (see the module docstring); vehicle ``k`` is column ``k``."""
    a_pass, arrival = [], []
    for k in range(len(ids)):
        e, n = track.east_m[:, k], track.north_m[:, k]
        a = passage_s(track.t_s, e, n, starts[k], from_s)
        b = passage_s(track.t_s, e, n, goals[k], a if math.isfinite(a) else math.inf)
        a_pass.append(a)
        arrival.append(b)
    span = track.t_s >= from_s
    best = (ids[0], ids[0], math.inf, math.nan)
    for i in range(len(ids)):
        for j in range(i + 1, len(ids)):
            d = np.sqrt(
                (track.east_m[span, i] - track.east_m[span, j]) ** 2
                + (track.north_m[span, i] - track.north_m[span, j]) ** 2
                + (track.up_m[span, i] - track.up_m[span, j]) ** 2
            )
            if d.size and float(np.min(d)) < best[2]:
                at = int(np.argmin(d))
                best = (ids[i], ids[j], float(d[at]), float(track.t_s[span][at]))
    return FlownFigures(
        ids=tuple(ids),
        a_pass_s=tuple(a_pass),
        arrival_s=tuple(arrival),
        a_error_s=tuple(a - t0_s for a in a_pass),
        arrival_error_s=tuple(
            b - (t0_s + p) for b, p in zip(arrival, planned_arrival_s, strict=True)
        ),
        closest=best,
    )
