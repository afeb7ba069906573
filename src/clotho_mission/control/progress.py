"""Progress along the planned path and the schedule error, vectorised over runs (pure).

The path is sampled once (``step_m`` apart, every junction included) into a polyline. A position
is projected onto the polyline pieces inside a window around the previous estimate,
``[s_prev - back_m, s_prev + ahead_m]``, and the nearest projection wins. The window is what
keeps a path that loops or crosses itself from snapping the estimate to a far part of the path
that passes close by: only a piece reachable since the previous update is a candidate. The
estimate's error against the true arc length is below the polyline's chord error
(``kappa step^2 / 8``: 0.002 m for 2 m steps at a 260 m radius) plus the cross-track offset's
projection.

Schedule error ``e = s_planned(t) - s_est`` (m): positive = behind schedule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.geometry.path import Path
from clotho_mission.timing.trajectory import Trajectory

FloatArray = NDArray[np.float64]


class ToEnu(Protocol):
    """What progress needs of geo.frame.EnuFrame to take latitude/longitude."""

    def to_enu(self, lat_deg: Any, lon_deg: Any, alt_m: Any = 0.0) -> tuple[Any, Any, Any]: ...


@dataclass(frozen=True, eq=False)
class PathTrack:
    """A planned path as a polyline for fast windowed projection."""

    s_m: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    back_m: float
    ahead_m: float

    @staticmethod
    def from_path(
        path: Path, step_m: float = 2.0, back_m: float = 60.0, ahead_m: float = 120.0
    ) -> PathTrack:
        if step_m <= 0 or back_m < 0 or ahead_m <= 0:
            raise ValueError("PathTrack: need step_m > 0, back_m >= 0, ahead_m > 0")
        samples = path.sample_spacing(step_m)
        return PathTrack(samples.s_m, samples.east_m, samples.north_m, back_m, ahead_m)

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    def heading_at(self, s_m: ArrayLike) -> FloatArray:
        """The path's heading (ENU rad) at arc lengths ``s_m`` (clipped to the path), from the
        polyline piece each falls on."""
        pieces = len(self.s_m) - 1
        k = np.clip(np.searchsorted(self.s_m, np.asarray(s_m, dtype=float), side="right") - 1,
                    0, pieces - 1)  # fmt: skip
        de = self.east_m[k + 1] - self.east_m[k]
        dn = self.north_m[k + 1] - self.north_m[k]
        return np.asarray(np.arctan2(dn, de), dtype=float)

    def past_b_m(self, east_m: float, north_m: float) -> float:
        """How far a position is past B's finish line (m; < 0 before it): along the path's end
        tangent, the line through B across it (what a flown arrival is timed at)."""
        de = float(self.east_m[-1] - self.east_m[-2])
        dn = float(self.north_m[-1] - self.north_m[-2])
        d = math.hypot(de, dn) or 1.0
        return ((east_m - float(self.east_m[-1])) * de + (north_m - float(self.north_m[-1])) * dn) / d


@dataclass(frozen=True, eq=False)
class Progress:
    """Per run: arc length (m), distance from the path (m), the path's unit tangent there."""

    s_m: FloatArray
    offset_m: FloatArray
    tangent_e: FloatArray
    tangent_n: FloatArray

    def along(self, east: ArrayLike, north: ArrayLike) -> FloatArray:
        """The component of a vector (e.g. the ground velocity) along the path."""
        return np.asarray(east) * self.tangent_e + np.asarray(north) * self.tangent_n


def estimate(
    track: PathTrack, east_m: ArrayLike, north_m: ArrayLike, s_prev_m: ArrayLike
) -> Progress:
    """Project positions onto the path near ``s_prev_m`` (arrays broadcast to (runs,))."""
    e, n, s_prev = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (east_m, north_m, s_prev_m))
    e, n, s_prev = np.broadcast_arrays(e, n, s_prev)
    pieces = len(track.s_m) - 1
    if pieces < 1:
        raise ValueError("PathTrack needs at least two samples")
    first = np.searchsorted(track.s_m, s_prev - track.back_m, side="right") - 1
    first = np.clip(first, 0, pieces - 1)
    last = np.clip(np.searchsorted(track.s_m, s_prev + track.ahead_m, side="left"), 0, pieces - 1)
    width = int(np.max(last - first)) + 1
    k = first[:, None] + np.arange(width)[None, :]
    inside = k <= last[:, None]
    k = np.clip(k, 0, pieces - 1)
    ax, ay = track.east_m[k], track.north_m[k]
    dx, dy = track.east_m[k + 1] - ax, track.north_m[k + 1] - ay
    length2 = np.maximum(dx * dx + dy * dy, 1e-12)
    u = np.clip(((e[:, None] - ax) * dx + (n[:, None] - ay) * dy) / length2, 0.0, 1.0)
    px, py = ax + u * dx, ay + u * dy
    dist2 = np.where(inside, (e[:, None] - px) ** 2 + (n[:, None] - py) ** 2, np.inf)
    best = np.argmin(dist2, axis=1)
    rows = np.arange(len(e))
    kb = k[rows, best]
    ub = u[rows, best]
    s = track.s_m[kb] + ub * (track.s_m[kb + 1] - track.s_m[kb])
    length = np.sqrt(length2[rows, best])
    return Progress(
        s_m=s,
        offset_m=np.sqrt(dist2[rows, best]),
        tangent_e=dx[rows, best] / length,
        tangent_n=dy[rows, best] / length,
    )


def estimate_latlon(
    track: PathTrack,
    frame: ToEnu,
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    s_prev_m: ArrayLike,
    alt_m: ArrayLike = 0.0,
) -> Progress:
    """:func:`estimate` from WGS84 positions (GLOBAL_POSITION_INT, ``alt_m`` its altitude),
    through the plan's frame."""
    e, n, _ = frame.to_enu(lat_deg, lon_deg, alt_m)
    return estimate(track, e, n, s_prev_m)


def waypoint_arcs_m(track: PathTrack, east_m: ArrayLike, north_m: ArrayLike) -> FloatArray:
    """The arc length of each of a mission's route waypoints (in flight order) on the path.

    Projected one after the other, each onto the path from the previous one's arc length up to
    three times the chord to it (plus 50 m) ahead: waypoints follow the path in order, so a path
    that loops back near itself cannot snap one to a far part."""
    e = np.atleast_1d(np.asarray(east_m, dtype=float))
    n = np.atleast_1d(np.asarray(north_m, dtype=float))
    out = np.empty(len(e))
    s_prev = 0.0
    for i in range(len(e)):
        chord = 0.0 if i == 0 else float(np.hypot(e[i] - e[i - 1], n[i] - n[i - 1]))
        window = PathTrack(
            track.s_m, track.east_m, track.north_m, 0.0, 3.0 * chord + 50.0 if i else track.length_m
        )
        s_prev = float(estimate(window, e[i], n[i], s_prev).s_m[0])
        out[i] = s_prev
    return out


def schedule_error_m(trajectory: Trajectory, t_s: ArrayLike, s_est_m: ArrayLike) -> FloatArray:
    """``s_planned(t) - s_est`` (m; positive = behind), ``t`` in schedule seconds since A."""
    return np.asarray(trajectory.s_at(t_s) - np.asarray(s_est_m, dtype=float), dtype=float)
