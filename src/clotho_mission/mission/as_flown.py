"""What a mission commands, rebuilt as timed positions: the as-commanded check (pure).

From the items alone: the route from its first waypoint A (t = 0, as in the plan) through the
consecutive NAV_WAYPOINTs to the last one before the end items, flown as straight legs; the
speed starts at the DO_CHANGE_SPEED in effect at A and each later DO_CHANGE_SPEED takes effect
when the waypoint before it is reached (that is when ArduPilot and PX4 run it); the aircraft
then accelerates at ``accel.max_ms2`` or decelerates at ``accel.min_ms2`` to the new speed.
Waypoints are taken as passed at the vertex (acceptance radii and the autopilot's own turn
anticipation are not modelled: this measures what densification and speed quantisation cost,
not the controller). Comparing this against the planned trajectories gives the separation and
zone clearance the mission itself guarantees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_DO_LAND_START,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    MissionItem,
)

FloatArray = NDArray[np.float64]

#: MAV_CMD values below this are NAV commands (MAV_CMD_NAV_LAST = 95)
_NAV_LAST = 95


class EnuFrameLike(Protocol):
    def to_enu(self, lat_deg: Any, lon_deg: Any, alt_m: Any = 0.0) -> tuple[Any, Any, Any]: ...

    def to_geodetic(self, east_m: Any, north_m: Any, up_m: Any = 0.0) -> tuple[Any, Any, Any]: ...


class AccelLike(Protocol):
    @property
    def min_ms2(self) -> float: ...
    @property
    def max_ms2(self) -> float: ...


class AsCommanded(NamedTuple):
    """Timed positions of the commanded flight: east/north in ENU metres, up = altitude above
    home (m), t = 0 at A."""

    t_s: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    up_m: FloatArray


@dataclass(frozen=True)
class CommandedRoute:
    """The straight-leg route the items command: vertices (ENU m), and the commanded speed
    from each vertex on (NaN where it does not change)."""

    east_m: FloatArray
    north_m: FloatArray
    up_m: FloatArray
    initial_speed_ms: float
    speed_from_vertex_ms: FloatArray

    @property
    def distance_m(self) -> FloatArray:
        return np.concatenate(
            [[0.0], np.cumsum(np.hypot(np.diff(self.east_m), np.diff(self.north_m)))]
        )


def _origin_alt(frame: EnuFrameLike) -> float:
    origin = getattr(frame, "origin", None)
    if origin is not None:
        return float(origin.alt_m)
    return float(np.asarray(frame.to_geodetic(0.0, 0.0, 0.0)[2]))


def commanded_route(
    items: Sequence[MissionItem], frame: EnuFrameLike, *, start_seq: int | None = None
) -> CommandedRoute:
    """The route and speed changes the items command (see the module docstring)."""
    items = list(items)
    index = {item.seq: i for i, item in enumerate(items)}
    if start_seq is None:
        begin = 0
        if (
            len(items) > 1
            and items[0].seq == 0
            and items[0].command == CMD_NAV_WAYPOINT
            and items[0].frame in (FRAME_GLOBAL, FRAME_GLOBAL_INT)
        ):
            begin = 1  # ArduPilot's home item
        while begin < len(items) and items[begin].command != CMD_NAV_WAYPOINT:
            begin += 1
    else:
        if start_seq not in index:
            raise ValueError(f"no item with seq {start_seq}")
        begin = index[start_seq]
    if begin >= len(items) or items[begin].command != CMD_NAV_WAYPOINT:
        raise ValueError("the mission has no NAV_WAYPOINT to start the route at")
    initial = math.nan
    for item in items[:begin]:
        if item.command == CMD_DO_CHANGE_SPEED and item.param2 > 0:
            initial = float(item.param2)
    vertices: list[MissionItem] = []
    changes: list[float] = []
    for item in items[begin:]:
        if item.command == CMD_NAV_WAYPOINT:
            vertices.append(item)
            changes.append(math.nan)
        elif item.command == CMD_DO_CHANGE_SPEED:
            if item.param2 > 0:
                if math.isnan(initial) and not vertices:
                    initial = float(item.param2)
                else:
                    changes[-1] = float(item.param2)
        elif item.command < _NAV_LAST or item.command == CMD_DO_LAND_START:
            break  # the end items (loiter, RTL, landing) are not part of the timed route
    if math.isnan(initial):
        initial = next((c for c in changes if not math.isnan(c)), math.nan)
    if math.isnan(initial):
        raise ValueError("the mission commands no speed (no DO_CHANGE_SPEED)")
    home_alt = _origin_alt(frame)
    lat = np.array([v.lat_deg for v in vertices])
    lon = np.array([v.lon_deg for v in vertices])
    relative = np.array(
        [v.frame in (FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT) for v in vertices]
    )
    z = np.array([v.z for v in vertices], dtype=float)
    alt = np.where(relative, home_alt + z, z)
    e, n, _ = frame.to_enu(lat, lon, alt)
    # up is the altitude above home, as a plan's altitude_m is (the topocentric u of a point at
    # constant height drops by d^2 / 2R away from the origin: 8 cm at 1 km)
    return CommandedRoute(
        np.asarray(e, float).ravel(),
        np.asarray(n, float).ravel(),
        alt - home_alt,
        initial,
        np.array(changes, dtype=float),
    )


def speed_profile(
    route: CommandedRoute, accel: AccelLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Constant-acceleration pieces (t0, s0, v0, a) covering the route, plus its end time last.

    Returns arrays of piece starts ``t0``, ``s0``, ``v0``, ``a``; the final entry is the arrival
    (its ``a`` is 0).
    """
    d = route.distance_m
    v = route.initial_speed_ms
    target = v
    t = 0.0
    pieces: list[tuple[float, float, float, float]] = []
    for k in range(len(d) - 1):
        if not math.isnan(route.speed_from_vertex_ms[k]):
            target = float(route.speed_from_vertex_ms[k])
        s = float(d[k])
        remaining = float(d[k + 1] - d[k])
        if abs(target - v) > 1e-12:
            a = accel.max_ms2 if target > v else accel.min_ms2
            needed = (target * target - v * v) / (2.0 * a)
            if needed <= remaining:
                duration = (target - v) / a
                pieces.append((t, s, v, a))
                t += duration
                s += needed
                remaining -= needed
                v = target
            else:
                v_end = math.sqrt(max(v * v + 2.0 * a * remaining, 0.0))
                duration = (v_end - v) / a
                pieces.append((t, s, v, a))
                t += duration
                v = v_end
                remaining = 0.0
        if remaining > 0:
            pieces.append((t, s, v, 0.0))
            t += remaining / v
    pieces.append((t, float(d[-1]), v, 0.0))
    arr = np.array(pieces, dtype=float)
    return arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]


def as_commanded_trajectory(
    items: Sequence[MissionItem],
    frame: EnuFrameLike,
    accel: AccelLike,
    *,
    dt_s: float = 0.1,
    start_seq: int | None = None,
) -> AsCommanded:
    """Timed ENU positions (``dt_s`` apart, arrival included) of what ``items`` command."""
    route = commanded_route(items, frame, start_seq=start_seq)
    t0, s0, v0, a = speed_profile(route, accel)
    end = float(t0[-1])
    n = max(1, int(math.ceil(end / dt_s - 1e-9)))
    t = np.minimum(np.arange(n + 1) * dt_s, end)
    k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, len(t0) - 1)
    tau = t - t0[k]
    s = np.minimum(s0[k] + v0[k] * tau + 0.5 * a[k] * tau * tau, route.distance_m[-1])
    d = route.distance_m
    return AsCommanded(
        t,
        np.interp(s, d, route.east_m),
        np.interp(s, d, route.north_m),
        np.interp(s, d, route.up_m),
    )
