"""What a mission commands, rebuilt as timed positions: the as-commanded check (pure).

From the items alone: the route from its first waypoint A (t = 0, as in the plan) through the
consecutive NAV_WAYPOINTs to the last one before the end items, flown as straight legs.

Speeds: each DO_CHANGE_SPEED airspeed is read back in the autopilot's own convention (EAS for
ArduPlane, CAS ~ EAS for PX4: :mod:`clotho_mission.mission.airspeed`) at the altitude of the
waypoint it follows (home altitude + its relative altitude) and turned into the true airspeed the
aircraft flies. The speed starts at the DO_CHANGE_SPEED in effect at A and each later one is run
when the waypoint before it is reached (that is when ArduPilot and PX4 run it); the airspeed then
follows the autopilot's response (:class:`~clotho_mission.mission.autopilot_speed.
AutopilotSpeedModel`: a delay, then TECS's rate limit dv/dt = k / v), or, with ``response=None``,
the scenario's constant ``accel`` bounds.

Wind (``wind_en_ms``, steady): the airspeed follows the commands in time as above and each leg is
flown at the ground speed that airspeed makes good on the leg's track (crabbing), integrated in
time (:func:`ground_flight`).

Sequencing (:mod:`clotho_mission.mission.sequencing`): the autopilot completes at most one
waypoint per navigation update, when the aircraft is within its acceptance radius or past its
finish line; a waypoint that is already reached when it becomes the target is not flown as a leg
(legs shorter than the minimum spacing at their speed). :func:`sequencing_violations` finds such
waypoints, so a mission the autopilot would skip through or loop on is caught before upload.

The vertices are taken as flown through (turn anticipation cuts corners by at most the
acceptance radius, which the mission's rule keeps within the deviation tolerance). Comparing this
against the planned trajectories gives the separation and zone clearance the mission guarantees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.wind import ground_speed_ms
from clotho_mission.mission.airspeed import true_airspeed_ms
from clotho_mission.mission.autopilot_speed import (
    ARDUPLANE,
    AutopilotSpeedModel,
    SpeedResponseLike,
)
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_DO_LAND_START,
    CMD_NAV_LAST,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    MissionItem,
)
from clotho_mission.mission.sequencing import SequencingViolation, sequence_waypoints

FloatArray = NDArray[np.float64]

#: a rate-limited ramp is integrated in constant-acceleration pieces of this speed change (m/s)
RAMP_STEP_MS = 0.05
#: the flight in a wind is integrated in time steps of this length (s)
WIND_STEP_S = 0.05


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
    """The straight-leg route the items command: vertices (ENU m), and the commanded true
    airspeed from each vertex on (NaN where it does not change); each vertex's item seq and
    acceptance radius (param2)."""

    east_m: FloatArray
    north_m: FloatArray
    up_m: FloatArray
    initial_speed_ms: float
    speed_from_vertex_ms: FloatArray
    seq: tuple[int, ...] = field(default=())
    acceptance_radius_m: FloatArray = field(default_factory=lambda: np.empty(0))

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


def _route_begin(items: list[MissionItem], start_seq: int | None) -> int:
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
        index = {item.seq: i for i, item in enumerate(items)}
        if start_seq not in index:
            raise ValueError(f"no item with seq {start_seq}")
        begin = index[start_seq]
    if begin >= len(items) or items[begin].command != CMD_NAV_WAYPOINT:
        raise ValueError("the mission has no NAV_WAYPOINT to start the route at")
    return begin


def commanded_route(
    items: Sequence[MissionItem],
    frame: EnuFrameLike,
    *,
    start_seq: int | None = None,
    autopilot: str = "ardupilot",
    site_temperature_c: float | None = None,
) -> CommandedRoute:
    """The route and speed changes the items command (see the module docstring).

    ``autopilot`` says how DO_CHANGE_SPEED is read (``mission.autopilot``'s default, ardupilot);
    ``site_temperature_c`` is the air temperature at the home's elevation (ISA when None).
    """
    items = list(items)
    begin = _route_begin(items, start_seq)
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
        elif item.command < CMD_NAV_LAST or item.command == CMD_DO_LAND_START:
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

    def tas(commanded: Any, alt_amsl: Any) -> Any:
        return true_airspeed_ms(
            commanded, autopilot, alt_amsl, site_temperature_c, temperature_alt_amsl_m=home_alt
        )

    # up is the altitude above home, as a plan's altitude_m is (the topocentric u of a point at
    # constant height drops by d^2 / 2R away from the origin: 8 cm at 1 km)
    return CommandedRoute(
        np.asarray(e, float).ravel(),
        np.asarray(n, float).ravel(),
        alt - home_alt,
        float(tas(initial, alt[0])),
        np.asarray(tas(np.array(changes, dtype=float), alt), dtype=float),
        tuple(v.seq for v in vertices),
        np.array([v.param2 for v in vertices], dtype=float),
    )


class _Rates:
    """Acceleration limits as a function of speed: TECS's k / v, or constant bounds."""

    def __init__(self, accel: AccelLike | None, response: SpeedResponseLike | None) -> None:
        self.accel = accel
        self.response = response

    def rate(self, v: float, up: bool) -> float:
        if self.response is not None:
            return self.response.accel_max_ms2(v) if up else -self.response.decel_max_ms2(v)
        if self.accel is None:
            raise ValueError("either accel bounds or a speed response is needed")
        return self.accel.max_ms2 if up else self.accel.min_ms2

    def delay_s(self, up: bool) -> float:
        return 0.0 if self.response is None else self.response.delay_for_s(up)


def _advance(
    state: list[float],
    target: float,
    rates: _Rates,
    pieces: list[tuple[float, float, float, float]],
    until_s: float,
    until_t: float,
) -> None:
    """Fly from ``state`` = [t, s, v] towards speed ``target`` until s = ``until_s`` or
    t = ``until_t``, whichever comes first, appending constant-acceleration pieces."""
    t, s, v = state
    while s < until_s - 1e-9 and t < until_t - 1e-12:
        if abs(target - v) <= 1e-9:
            v = target
            duration = min((until_s - s) / v, until_t - t)
            pieces.append((t, s, v, 0.0))
            t, s = t + duration, s + v * duration
            continue
        up = target > v
        # TECS's rate is taken at the middle speed of a short constant-acceleration piece
        v_next = min(target, v + RAMP_STEP_MS) if up else max(target, v - RAMP_STEP_MS)
        a = rates.rate(0.5 * (v + v_next), up)
        if a == 0.0 or (a > 0) != up:
            raise ValueError("the acceleration bounds cannot reach the commanded speed")
        duration = (v_next - v) / a
        if t + duration > until_t:
            duration = until_t - t
            v_next = v + a * duration
        ds = v * duration + 0.5 * a * duration * duration
        if s + ds > until_s:
            v_next = math.sqrt(max(v * v + 2.0 * a * (until_s - s), 0.0))
            duration = (v_next - v) / a
            ds = until_s - s
        pieces.append((t, s, v, a))
        t, s, v = t + duration, s + ds, v_next
    state[:] = [t, until_s if s > until_s - 1e-9 else s, v]


def _queue(
    pending: list[tuple[float, float]], target: float, rates: _Rates, t: float, speed: float
) -> tuple[list[tuple[float, float]], float]:
    """A speed change issued at ``t``: it takes effect after the response's delay (up or down
    from the last speed asked for), superseding any pending one due no sooner; (queue, delay)."""
    delay = rates.delay_s(speed > (pending[-1][1] if pending else target))
    at = t + delay
    return [p for p in pending if p[0] < at] + [(at, speed)], delay


def speed_profile(
    route: CommandedRoute,
    accel: AccelLike | None,
    response: SpeedResponseLike | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Constant-acceleration pieces (t0, s0, v0, a) covering the route, plus its end time last.

    A speed change issued at a vertex takes effect ``response.delay_for_s(up)`` later (a later
    command that takes effect sooner supersedes an earlier one still pending) and is flown at
    ``response``'s rate limits (constant ``accel`` bounds without a response). Returns arrays of
    piece starts ``t0``, ``s0``, ``v0``, ``a``; the final entry is the arrival (its ``a`` is 0).
    """
    rates = _Rates(accel, response)
    d = route.distance_m
    end = float(d[-1])
    state = [0.0, 0.0, route.initial_speed_ms]
    target = route.initial_speed_ms
    pending: list[tuple[float, float]] = []  # (time it takes effect, speed)
    pieces: list[tuple[float, float, float, float]] = []
    issue = [
        (float(d[k]), float(v))
        for k, v in enumerate(route.speed_from_vertex_ms)
        if not math.isnan(v) and k < len(d) - 1
    ]
    i = 0
    while state[1] < end - 1e-9:
        next_s = issue[i][0] if i < len(issue) else end
        next_t = pending[0][0] if pending else math.inf
        _advance(state, target, rates, pieces, next_s, next_t)
        if pending and state[0] >= next_t - 1e-12:
            target = pending.pop(0)[1]
        elif i < len(issue) and state[1] >= next_s - 1e-9:
            pending, delay = _queue(pending, target, rates, state[0], issue[i][1])
            i += 1
            if delay == 0.0:
                target = pending.pop(0)[1]
    t, _, v = state
    pieces.append((t, end, v, 0.0))
    arr = np.array(pieces, dtype=float)
    return arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]


def ground_flight(
    route: CommandedRoute,
    accel: AccelLike | None,
    response: SpeedResponseLike | None,
    wind_en_ms: tuple[float, float],
    dt_s: float = WIND_STEP_S,
) -> tuple[FloatArray, FloatArray]:
    """(t, s): the commanded flight in a steady wind, integrated in time every ``dt_s``. The
    airspeed follows the commands as in :func:`speed_profile` (issued at their vertices, then the
    response's delay and rate limits, in time); the aircraft advances at the ground speed that
    airspeed makes good on the current leg's track (crabbing: geometry.wind.ground_speed_ms)."""
    rates = _Rates(accel, response)
    d = route.distance_m
    end = float(d[-1])
    track = np.arctan2(np.diff(route.north_m), np.diff(route.east_m))
    issue = [
        (float(d[k]), float(v))
        for k, v in enumerate(route.speed_from_vertex_ms)
        if not math.isnan(v) and k < len(d) - 1
    ]
    t, s, va = 0.0, 0.0, route.initial_speed_ms
    target, i = va, 0
    pending: list[tuple[float, float]] = []  # (time it takes effect, speed)
    ts, ss = [0.0], [0.0]
    while s < end - 1e-9:
        while i < len(issue) and s >= issue[i][0] - 1e-9:
            pending, _ = _queue(pending, target, rates, t, issue[i][1])
            i += 1
        while pending and t >= pending[0][0] - 1e-12:
            target = pending.pop(0)[1]
        if abs(target - va) > 1e-12:
            step = rates.rate(va, target > va) * dt_s
            va = min(target, va + step) if target > va else max(target, va + step)
        leg = min(max(int(np.searchsorted(d, s, side="right")) - 1, 0), len(track) - 1)
        vg = float(ground_speed_ms(va, track[leg], wind_en_ms))
        if not vg > 0.0:
            raise ValueError(f"at {va:.1f} m/s airspeed leg {leg} cannot be held in this wind")
        s_next = s + vg * dt_s
        t_next = t + dt_s if s_next < end else t + (end - s) / vg
        t, s = t_next, min(s_next, end)
        ts.append(t)
        ss.append(s)
    return np.array(ts), np.array(ss)


def _positions(
    route: CommandedRoute,
    profile: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    dt_s: float,
    wind_flight: tuple[FloatArray, FloatArray] | None = None,
) -> AsCommanded:
    t0, s0, v0, a = profile
    d = route.distance_m
    end = float(t0[-1]) if wind_flight is None else float(wind_flight[0][-1])
    n = max(1, int(math.ceil(end / dt_s - 1e-9)))
    t = np.minimum(np.arange(n + 1) * dt_s, end)
    if wind_flight is not None:  # the commanded airspeeds over the ground in the wind
        s = np.interp(t, *wind_flight)
    else:
        k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, len(t0) - 1)
        tau = t - t0[k]
        s = np.minimum(s0[k] + v0[k] * tau + 0.5 * a[k] * tau * tau, route.distance_m[-1])
    return AsCommanded(
        t,
        np.interp(s, d, route.east_m),
        np.interp(s, d, route.north_m),
        np.interp(s, d, route.up_m),
    )


def time_at_distance(
    profile: tuple[FloatArray, FloatArray, FloatArray, FloatArray], s_m: FloatArray
) -> FloatArray:
    """When the commanded flight passes along-route distances ``s_m`` (exact on the pieces)."""
    t0, s0, v0, a = profile
    s_m = np.clip(np.asarray(s_m, dtype=float), 0.0, float(s0[-1]))
    k = np.clip(np.searchsorted(s0, s_m, side="right") - 1, 0, len(s0) - 1)
    ds = s_m - s0[k]
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(np.maximum(v0[k] ** 2 + 2.0 * a[k] * ds, 0.0))
        tau = np.where(np.abs(a[k]) > 1e-12, (root - v0[k]) / a[k], ds / v0[k])
    return np.where(s_m >= s0[-1], t0[-1], t0[k] + tau)


def as_commanded_trajectory(
    items: Sequence[MissionItem],
    frame: EnuFrameLike,
    accel: AccelLike | None = None,
    *,
    dt_s: float = 0.1,
    start_seq: int | None = None,
    autopilot: str = "ardupilot",
    site_temperature_c: float | None = None,
    response: SpeedResponseLike | None = ARDUPLANE,
    wind_en_ms: tuple[float, float] = (0.0, 0.0),
) -> AsCommanded:
    """Timed ENU positions (``dt_s`` apart, arrival included) of what ``items`` command, in a
    steady wind ``wind_en_ms`` (east, north m/s; :func:`ground_flight`).

    ``response`` is the autopilot's speed response (ArduPlane's TECS by default, or any
    :class:`~clotho_mission.mission.autopilot_speed.SpeedResponseLike`, e.g. one measured in
    SITL); None flies speed changes at the constant ``accel`` bounds instead (the plan's model).
    """
    route = commanded_route(
        items,
        frame,
        start_seq=start_seq,
        autopilot=autopilot,
        site_temperature_c=site_temperature_c,
    )
    windy = None if wind_en_ms == (0.0, 0.0) else ground_flight(route, accel, response, wind_en_ms)
    return _positions(route, speed_profile(route, accel, response), dt_s, windy)


def sequencing_violations(
    items: Sequence[MissionItem],
    frame: EnuFrameLike,
    *,
    start_seq: int | None = None,
    autopilot: str = "ardupilot",
    site_temperature_c: float | None = None,
    response: AutopilotSpeedModel = ARDUPLANE,
    wind_en_ms: tuple[float, float] = (0.0, 0.0),
) -> list[SequencingViolation]:
    """Route waypoints the autopilot would not fly as legs (see the module docstring and
    :mod:`clotho_mission.mission.sequencing`); empty when every one is sequenced in time."""
    route = commanded_route(
        items,
        frame,
        start_seq=start_seq,
        autopilot=autopilot,
        site_temperature_c=site_temperature_c,
    )
    profile = speed_profile(route, None, response)
    timed = lambda s: time_at_distance(profile, s)  # noqa: E731
    if wind_en_ms != (0.0, 0.0):  # ground speeds in the wind (the legs' own headings)
        t_w, s_w = ground_flight(route, None, response, wind_en_ms)
        timed = lambda s: np.interp(s, s_w, t_w)  # noqa: E731
    return sequence_waypoints(
        route.distance_m,
        route.acceptance_radius_m,
        route.seq,
        timed,
        response,
        autopilot,
    )
