"""The plain values the plots are drawn from: numpy arrays, floats and strings, made from the
planned paths, the zones and the schedules.

No matplotlib here: the ``plan`` command makes these in its main process and hands them to its
plot process (cli.plan_plots), which then needs no module of the planner (unpickling a Path or a
Trajectory would import scipy, shapely and OR-Tools there).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from clotho_mission.geometry.path import Path
    from clotho_mission.timing.trajectory import Trajectory

    #: (id, path, trajectory, altitude_m)
    Flight = tuple[str, Path, Trajectory, float]

#: samples along a path at most this far apart (m)
_STEP_M = 5.0
#: a break between two pieces of one line
_GAP = np.full((1, 2), np.nan)

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class PathDrawing:
    """What the figure draws of one aircraft's path (ENU m, rad)."""

    vehicle_id: str
    length_m: float
    #: (n, 2) east, north samples along the path, at most 5 m apart
    track: NDArray[np.float64]
    #: (m, 2) the curved pieces, a NaN row between two ((0, 2): none)
    turns: NDArray[np.float64]
    start_pose: Pose
    end_pose: Pose
    #: the routes the path uses: east, north, heading (rad)
    routes: tuple[Pose, ...]


@dataclass(frozen=True)
class ZoneDrawing:
    """A no-fly zone's outline: the exterior ring first, then its holes ((k, 2) arrays)."""

    rings: tuple[NDArray[np.float64], ...]


def path_drawing(vehicle_id: str, path: Path, routes: Sequence[Any]) -> PathDrawing:
    """The drawing of ``path``; a route is anything with east_m, north_m, heading_rad
    (planning.Route)."""
    s = path.sample_spacing(_STEP_M)
    pieces = []
    for seg in path.segments:
        if seg.kind == "line":
            continue
        local = np.linspace(0.0, seg.length_m, max(2, int(seg.length_m / 2.0) + 1))
        pieces += [seg.position_at(local)[:, :2], _GAP]
    turns = np.concatenate(pieces[:-1]) if pieces else np.empty((0, 2))
    return PathDrawing(
        vehicle_id,
        float(path.length_m),
        np.column_stack([s.east_m, s.north_m]),
        turns,
        tuple(float(x) for x in path.start_pose),  # type: ignore[arg-type]
        tuple(float(x) for x in path.end_pose),  # type: ignore[arg-type]
        tuple((float(r.east_m), float(r.north_m), float(r.heading_rad)) for r in routes),
    )


def zone_drawing(zone: Any) -> ZoneDrawing:
    """The drawing of a zone (anything with ``exterior`` and ``holes`` rings of (x, y))."""
    return ZoneDrawing(
        tuple(np.asarray(ring, dtype=np.float64)[:, :2] for ring in (zone.exterior, *zone.holes))
    )


def drawings(
    vehicles: Sequence[tuple[str, Path, Sequence[Any]]], zones: Sequence[Any]
) -> tuple[tuple[PathDrawing, ...], tuple[ZoneDrawing, ...]]:
    """:func:`path_drawing` of every (id, Path, routes_used) and :func:`zone_drawing` of every
    zone."""
    return tuple(path_drawing(*v) for v in vehicles), tuple(zone_drawing(z) for z in zones)


def mutual_distances(
    flights: Sequence[Flight], step_s: float = 0.05
) -> tuple[np.ndarray, dict[tuple[str, str], np.ndarray]]:
    """Times and every pair's 3-D distance (NaN once either aircraft has arrived)."""
    t_end = max(f[2].arrival_s for f in flights)
    t = np.arange(0.0, t_end + step_s, step_s)
    xy = [f[2].positions(f[1], t).xy for f in flights]
    out: dict[tuple[str, str], np.ndarray] = {}
    for i in range(len(flights)):
        for j in range(i + 1, len(flights)):
            d = np.sqrt(np.sum((xy[i] - xy[j]) ** 2, axis=1) + (flights[i][3] - flights[j][3]) ** 2)
            d[t > min(flights[i][2].arrival_s, flights[j][2].arrival_s)] = np.nan
            out[(flights[i][0], flights[j][0])] = d
    return t, out


def speed_curves(
    trajectories: Mapping[str, Trajectory],
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each trajectory's speed, sampled at most 0.1 s apart."""
    out = {}
    for vid, tr in trajectories.items():
        t = tr.times(0.1)
        out[vid] = (t, tr.v_at(t))
    return out


def acceleration_curves(
    trajectories: Mapping[str, Trajectory],
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each trajectory's zero-order-hold acceleration: its knots and the value held after each."""
    return {vid: (tr.t_s, tr.a_ms2) for vid, tr in trajectories.items()}
