"""Where each aircraft can be over its whole flight, as its mission commands it (pure).

One :class:`Occupancy` per aircraft, on the fleet's common clock (t = 0 when every aircraft
passes its start point A), read from its mission items, not from the planner's intentions:

* ``takeoff`` (when the mission has a NAV_TAKEOFF): the climb from home to the hold (or to A),
  a corridor one turn radius wide from the ground to the hold altitude, at a time the operator
  chooses (before the release).
* ``hold``: the NAV_LOITER_UNLIM before A, an annulus (radius +- :func:`loiter_band_m`, out to
  the radius ArduPlane circles: :mod:`.loiter_ring`) at its altitude +- :data:`ALTITUDE_BAND_M`,
  occupied until the earliest release.
* ``run-in``: the release leg from the hold into A as ArduPlane flies it (L1 tracking of the line
  from the hold centre to A, :func:`clotho_mission.flight.release_model.release_tracks`), from
  :data:`RUNIN_PHASES` release points spread round the hold circle as flown, each timed to pass A at t = 0
  (what the timed release does); the altitude moves from the hold's to the route's in proportion
  to the progress along the leg, as ArduPlane's ``set_target_altitude_proportion`` does.
* ``route``: the timed flight from A to the last route waypoint (the caller's track: the planned
  trajectory, or what the items command).
* the end, from the arrival on: ``end loiter`` (an annulus, entered from the last waypoint),
  ``rtl`` (the line home at the RTL altitude and the loiter over home) or ``landing`` (the approach
  legs down to the ground).

Phases whose timing is known are :class:`TimedPhase` (positions over time, with several
alternatives for the run-in); the others are :class:`Volume` (a footprint, an altitude band and the
window of time in which it is occupied). :mod:`clotho_mission.safety.separation` compares them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from clotho_mission.flight.release_model import SITL_MODEL, PursuitModel
from clotho_mission.geometry.limits import G0 as G_MS2  # standard gravity, one definition
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_DO_LAND_START,
    CMD_NAV_LAND,
    CMD_NAV_LAST,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    MissionItem,
)
from clotho_mission.safety.footprint import Part, footprint_geometry, lane, part_distance_m
from clotho_mission.safety.loiter_ring import LoiterScaling, flown_hold, loiter_ring
from clotho_mission.safety.runin import RunInKey, runin_legs

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: a loiter is flown within this fraction of its radius either side (ArduPlane SITL held a 100 m
#: loiter at 89-118 m: shared/reference/autopilot-sitl.md) ...
LOITER_BAND_FRACTION = 0.2
#: ... and never tighter than this (m)
LOITER_BAND_MIN_M = 10.0
#: the wind's widening of a loiter band, in W (V + W)^2 / (g R) (see :func:`loiter_band_m`)
WIND_BAND_GAIN = 1.25
#: altitude-keeping error allowed in holds, loiters and corridors (m, either way)
ALTITUDE_BAND_M = 5.0
#: release points spread round a hold circle for the run-in
RUNIN_PHASES = 16
#: integration step of the run-in model here (s): positions, not the release's sub-second timing
RUNIN_DT_S = 0.2
#: sampling of timed phases (s)
SAMPLE_DT_S = 0.1
#: ArduPlane's defaults: ALT_HOLD_RTL 100 m (RTL_ALTITUDE in 4.7), WP_LOITER_RAD 80 m (plane.parm)
DEFAULT_RTL_ALTITUDE_M = 100.0
DEFAULT_RTL_RADIUS_M = 80.0


class EnuFrameLike(Protocol):
    def to_enu(self, lat_deg: Any, lon_deg: Any, alt_m: Any = 0.0) -> tuple[Any, Any, Any]: ...


class Track(NamedTuple):
    """Timed positions (s, ENU m, up = m above home) of one flight: one alternative."""

    t_s: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    up_m: FloatArray


@dataclass(frozen=True)
class TimedPhase:
    """Positions over time; ``K`` alternatives (rows), each valid where ``valid`` says."""

    vehicle: str
    phase: str
    t_s: FloatArray  # (T,)
    east_m: FloatArray  # (K, T)
    north_m: FloatArray
    up_m: FloatArray
    valid: BoolArray  # (K, T)

    @cached_property
    def extent(self) -> tuple[float, float, float, float, float, float]:
        """East, north and up minima and maxima over every alternative (computed once: the
        placement search and the broad phases ask for it again and again)."""
        return (
            float(self.east_m.min()), float(self.east_m.max()), float(self.north_m.min()),
            float(self.north_m.max()), float(self.up_m.min()), float(self.up_m.max()),
        )  # fmt: skip


@dataclass(frozen=True)
class Volume:
    """A footprint (rings and lanes, ENU m) between two altitudes, occupied from ``t_from_s`` to
    ``t_to_s`` (either may be infinite). ``operator_timed``: when it is flown is the operator's
    choice (a takeoff), so a conflict between two such volumes is advice, not a violation."""

    vehicle: str
    phase: str
    parts: tuple[Part, ...]
    floor_m: float
    ceiling_m: float
    t_from_s: float
    t_to_s: float
    operator_timed: bool = False

    @property
    def footprint(self) -> Any:
        """The footprint as one shapely geometry."""
        return footprint_geometry(self.parts)

    def horizontal_distance_m(self, east_m: FloatArray, north_m: FloatArray) -> FloatArray:
        """Distance (m) of points from the footprint, 0 inside (closed form, vectorised)."""
        return np.min([part_distance_m(p, east_m, north_m) for p in self.parts], axis=0)


@dataclass(frozen=True)
class Occupancy:
    vehicle: str
    timed: tuple[TimedPhase, ...]
    volumes: tuple[Volume, ...]

    def phases(self) -> list[str]:
        return [p.phase for p in self.timed] + [v.phase for v in self.volumes]


@dataclass(frozen=True)
class MissionShape:
    """The parts of a mission that decide where the aircraft goes (ENU m, up above home)."""

    home_en: tuple[float, float]
    takeoff_alt_m: float | None
    hold: tuple[float, float, float, float] | None  # east, north, up, signed radius (+ = clockwise)
    route_first: int  # index (in items) of A
    route_last: int  # index of the last consecutive route waypoint
    end: MissionItem | None  # the item after the route (loiter, RTL, DO_LAND_START), if any
    landing: tuple[tuple[float, float, float], ...] = ()  # approach and touchdown, after B
    #: the hold's commanded airspeed over the run-in's (the DO_CHANGE_SPEED before the hold over
    #: the one between it and A; 1 without the second): the hold flies faster in wind
    hold_speed_ratio: float = 1.0


def loiter_band_m(radius_m: float, wind_ms: float = 0.0, airspeed_ms: float = 0.0) -> float:
    """How far either side of its radius a loiter is taken to be flown (m): the still-air band,
    widened in a wind of ``wind_ms`` at airspeeds up to ``airspeed_ms`` by
    :data:`WIND_BAND_GAIN` x W (V + W)^2 / (g R). The L1 loiter holds its ground centre, but
    downwind it needs (V + W)^2 / R of lateral acceleration against V^2 / R in still air and
    runs wide while its bank builds; W times that excess load factor is the excursion's scale.
    Measured in the simulated vehicle's L1 loiter (15 s period, 65 deg roll limit, radii 80 and
    150 m, V 18 and 25 m/s, W 6 and 10 m/s): 1.6..14.7 m outward, within the gain's bound in
    every case. Not measured in ArduPlane SITL; a loiter whose downwind bank (V + W)^2 / (g R)
    passes the autopilot's roll limit is blown wider than this."""
    base = max(LOITER_BAND_FRACTION * abs(radius_m), LOITER_BAND_MIN_M)
    if wind_ms <= 0.0:
        return base
    return base + WIND_BAND_GAIN * wind_ms * (airspeed_ms + wind_ms) ** 2 / (G_MS2 * abs(radius_m))


def mission_shape(items: Sequence[MissionItem], frame: EnuFrameLike) -> MissionShape:
    """Home, takeoff, hold, route and end of a mission (ArduPilot or PX4 numbering)."""
    items = list(items)
    origin = getattr(frame, "origin", None)
    home_alt = float(origin.alt_m) if origin is not None else 0.0
    begin = 0
    home_en = (0.0, 0.0)
    if (
        items
        and items[0].command == CMD_NAV_WAYPOINT
        and items[0].frame
        in (
            FRAME_GLOBAL,
            FRAME_GLOBAL_INT,
        )
    ):
        e, n, _ = frame.to_enu(items[0].lat_deg, items[0].lon_deg, items[0].z)
        home_en = (float(e), float(n))
        home_alt = float(items[0].z)
        begin = 1

    def enu(item: MissionItem) -> tuple[float, float]:
        e, n, _ = frame.to_enu(item.lat_deg, item.lon_deg, home_alt + item.z)
        return float(e), float(n)

    takeoff = None
    hold = None
    first = None
    speeds: dict[bool, float] = {}  # the last airspeed item before (False) and after the hold
    for i in range(begin, len(items)):
        it = items[i]
        if it.command == CMD_NAV_TAKEOFF and first is None and hold is None:
            takeoff = float(it.z)
        elif it.command == CMD_NAV_LOITER_UNLIM and first is None:
            e, n = enu(it)
            hold = (e, n, float(it.z), float(it.param3))
        elif it.command == CMD_DO_CHANGE_SPEED and it.param1 == 0 and it.param2 > 0:
            speeds[hold is not None] = float(it.param2)
        elif it.command == CMD_NAV_WAYPOINT:
            first = i
            break
    if first is None:
        raise ValueError("the mission has no NAV_WAYPOINT route")
    last = first
    end = None
    for i in range(first + 1, len(items)):
        it = items[i]
        if it.command == CMD_NAV_WAYPOINT:
            last = i
        elif (
            it.command < CMD_NAV_LAST or it.command == CMD_DO_LAND_START
        ):  # a NAV command, or a landing
            end = it
            break
    landing: list[tuple[float, float, float]] = []
    if end is not None and end.command == CMD_DO_LAND_START:
        for it in items[items.index(end) + 1 :]:
            if it.command in (CMD_NAV_WAYPOINT, CMD_NAV_LAND):
                e, n = enu(it)
                landing.append((e, n, float(it.z)))
            if it.command == CMD_NAV_LAND:
                break
    ratio = speeds[False] / speeds[True] if hold and False in speeds and True in speeds else 1.0
    return MissionShape(home_en, takeoff, hold, first, last, end, tuple(landing), ratio)


def occupancy(
    vehicle_id: str,
    items: Sequence[MissionItem],
    frame: EnuFrameLike,
    route: Track,
    *,
    turn_radius_m: float,
    runin_speed_ms: float,
    release_model: PursuitModel = SITL_MODEL,
    rtl_altitude_m: float = DEFAULT_RTL_ALTITUDE_M,
    rtl_radius_m: float = DEFAULT_RTL_RADIUS_M,
    wind_ms: float = 0.0,
    loiter_airspeed_ms: float = 0.0,
    loiter_scaling: LoiterScaling | None = None,
) -> Occupancy:
    """The whole flight of one aircraft (module docstring). ``route`` runs from A (t = 0) to the
    mission's last route waypoint; ``runin_speed_ms`` is the true airspeed flown into A (the
    hold's is in the same ratio to it as their commands, :attr:`MissionShape.hold_speed_ratio`); ``turn_radius_m`` sets the width of corridors the autopilot flies its own way.
    ``wind_ms`` widens the loiter rings flown at up to ``loiter_airspeed_ms``
    (:func:`loiter_band_m`); ``loiter_scaling``: the site's, where the autopilot circles loiters
    wider than commanded (:mod:`.loiter_ring`; None: as commanded)."""
    winds = (wind_ms, loiter_airspeed_ms)
    shape = mission_shape(items, frame)
    timed: list[TimedPhase] = []
    volumes: list[Volume] = []
    a_en = (float(route.east_m[0]), float(route.north_m[0]))
    a_up = float(route.up_m[0])
    release_by = 0.0  # the latest the aircraft is still before its run-in
    if shape.hold is not None:
        he, hn, hu, hr = shape.hold
        runin = runin_phase(
            vehicle_id, flown_hold(shape.hold, loiter_scaling), a_en, a_up, runin_speed_ms,
            release_model,
            hold_speed_ms=runin_speed_ms * shape.hold_speed_ratio,
        )  # fmt: skip
        timed.append(runin)
        starts = np.array([runin.t_s[np.argmax(row)] for row in runin.valid])
        release_by = float(np.max(starts))  # the release that comes last (closest to A)
        band = loiter_band_m(hr, *winds)
        volumes.append(
            Volume(
                vehicle_id,
                "hold",
                (loiter_ring(he, hn, hr, band, hu, loiter_scaling),),
                hu - ALTITUDE_BAND_M,
                hu + ALTITUDE_BAND_M,
                -math.inf,
                release_by,
            )
        )
    if shape.takeoff_alt_m is not None:
        to = (shape.hold[0], shape.hold[1]) if shape.hold is not None else a_en
        top = max(shape.takeoff_alt_m, shape.hold[2] if shape.hold is not None else a_up)
        volumes.append(
            Volume(
                vehicle_id,
                "takeoff",
                (lane([shape.home_en, to], turn_radius_m),),
                0.0,
                top + ALTITUDE_BAND_M,
                -math.inf,
                release_by,
                operator_timed=True,
            )
        )
    timed.append(_single(vehicle_id, "route", route))
    t_end = float(route.t_s[-1])
    end_en = (float(route.east_m[-1]), float(route.north_m[-1]))
    end_up = float(route.up_m[-1])
    end = shape.end
    if end is not None and end.command == CMD_NAV_LOITER_UNLIM:
        e, n, _ = frame.to_enu(end.lat_deg, end.lon_deg, 0.0)
        volumes.append(
            end_loiter_volume(
                vehicle_id,
                (float(e), float(n)),
                float(end.param3),
                float(end.z),
                end_en,
                end_up,
                t_end,
                *winds,
                scaling=loiter_scaling,
            )
        )
    elif end is not None and end.command == CMD_NAV_RETURN_TO_LAUNCH:
        low, high = min(end_up, rtl_altitude_m), max(end_up, rtl_altitude_m)
        volumes.append(
            Volume(
                vehicle_id,
                "rtl",
                (lane([end_en, shape.home_en], turn_radius_m),),
                low - ALTITUDE_BAND_M,
                high + ALTITUDE_BAND_M,
                t_end,
                math.inf,
            )
        )
        volumes.append(
            Volume(
                vehicle_id,
                "rtl loiter",
                (
                    loiter_ring(
                        *shape.home_en,
                        rtl_radius_m,
                        loiter_band_m(rtl_radius_m, *winds),
                        rtl_altitude_m,
                        loiter_scaling,
                    ),
                ),
                rtl_altitude_m - ALTITUDE_BAND_M,
                rtl_altitude_m + ALTITUDE_BAND_M,
                t_end,
                math.inf,
            )
        )
    elif shape.landing:
        line = [end_en] + [(e, n) for e, n, _ in shape.landing]
        volumes.append(
            Volume(
                vehicle_id,
                "landing",
                (lane(line, turn_radius_m),),
                0.0,
                end_up + ALTITUDE_BAND_M,
                t_end,
                math.inf,
            )
        )
    return Occupancy(vehicle_id, tuple(timed), tuple(volumes))


def end_loiter_volume(
    vehicle_id: str,
    centre_en: tuple[float, float],
    signed_radius_m: float,
    altitude_m: float,
    entry_en: tuple[float, float],
    entry_up_m: float,
    t_from_s: float,
    wind_ms: float = 0.0,
    airspeed_ms: float = 0.0,
    *,
    scaling: LoiterScaling | None = None,
) -> Volume:
    """The end loiter from ``t_from_s`` on: its annulus (widened in wind: :func:`loiter_band_m`;
    out to the radius circled at the higher of the two altitudes: :mod:`.loiter_ring`), plus the
    way from the last waypoint onto the circle when that waypoint is not on it; the band spans the
    climb or descent from the route's altitude, which ArduPlane flies while circling."""
    band = loiter_band_m(signed_radius_m, wind_ms, airspeed_ms)
    low, high = min(entry_up_m, altitude_m), max(entry_up_m, altitude_m)
    ring = loiter_ring(*centre_en, signed_radius_m, band, high, scaling)
    shape: tuple[Part, ...] = (ring,)
    dist = math.hypot(entry_en[0] - centre_en[0], entry_en[1] - centre_en[1])
    if not ring.inner_m <= dist <= ring.outer_m:
        shape += (lane([entry_en, centre_en], band),)
    return Volume(
        vehicle_id,
        "end loiter",
        shape,
        low - ALTITUDE_BAND_M,
        high + ALTITUDE_BAND_M,
        t_from_s,
        math.inf,
    )


def runin_key(
    hold: tuple[float, float, float, float],
    a_en: tuple[float, float],
    speed_ms: float,
    model: PursuitModel = SITL_MODEL,
    phases: int = RUNIN_PHASES,
    hold_speed_ms: float | None = None,
) -> RunInKey:
    """What :func:`runin_phase`'s legs depend on: pass many to :func:`.runin.runin_legs` to fly
    them in one batch before building the phases (the hold's altitude is not part of it).
    ``hold_speed_ms``: the hold's true airspeed, when another than the run-in's ``speed_ms``."""
    he, hn, _, hr = hold
    faster = hold_speed_ms is not None and abs(hold_speed_ms - speed_ms) > 1e-6
    return RunInKey(
        float(he), float(hn), float(hr), (float(a_en[0]), float(a_en[1])), float(speed_ms),
        replace(model, dt_s=RUNIN_DT_S), phases, SAMPLE_DT_S,
        float(hold_speed_ms) if faster and hold_speed_ms is not None else 0.0,
    )  # fmt: skip


def runin_phase(
    vehicle_id: str,
    hold: tuple[float, float, float, float],
    a_en: tuple[float, float],
    a_up: float,
    speed_ms: float,
    model: PursuitModel = SITL_MODEL,
    phases: int = RUNIN_PHASES,
    hold_speed_ms: float | None = None,
) -> TimedPhase:
    """The release legs from ``phases`` points of the hold circle, each passing A at t = 0
    (remembered: :mod:`.runin`); the hold flown at ``hold_speed_ms`` when given (:func:`runin_key`)."""
    he, hn, hu, hr = hold
    key = runin_key(hold, a_en, speed_ms, model, phases, hold_speed_ms)
    grid, east_k, north_k, pass_s = runin_legs([key])[0]
    valid = grid[None, :] >= -pass_s[:, None] - 1e-9
    leg = max(math.hypot(a_en[0] - he, a_en[1] - hn), 1e-6)
    ux, uy = (a_en[0] - he) / leg, (a_en[1] - hn) / leg
    progress = np.clip(((east_k - he) * ux + (north_k - hn) * uy) / leg, 0.0, 1.0)
    up = hu + (a_up - hu) * progress
    return TimedPhase(vehicle_id, "run-in", grid, east_k, north_k, up, valid)


def _single(vehicle_id: str, phase: str, track: Track) -> TimedPhase:
    t = np.asarray(track.t_s, dtype=float)
    return TimedPhase(
        vehicle_id,
        phase,
        t,
        np.asarray(track.east_m, dtype=float)[None, :],
        np.asarray(track.north_m, dtype=float)[None, :],
        np.asarray(track.up_m, dtype=float)[None, :],
        np.ones((1, len(t)), dtype=bool),
    )


def planned_track(path: Any, trajectory: Any, altitude_m: float) -> Track:
    """The planned flight from A (t = 0) to B, sampled every :data:`SAMPLE_DT_S`."""
    t = trajectory.times(SAMPLE_DT_S)
    xy = trajectory.positions(path, t).xy
    return Track(t, xy[:, 0], xy[:, 1], np.full(len(t), float(altitude_m)))


def extend_track(track: Track, to: tuple[float, float, float], speed_ms: float) -> Track:
    """``track`` continued in a straight line to ``to`` (ENU m, up) at ``speed_ms``, the altitude
    changing in proportion (a run-out leg past the goal B)."""
    e0, n0, u0 = float(track.east_m[-1]), float(track.north_m[-1]), float(track.up_m[-1])
    dist = math.hypot(to[0] - e0, to[1] - n0)
    if dist < 1e-6:
        return track
    duration = dist / speed_ms
    steps = max(1, int(math.ceil(duration / SAMPLE_DT_S)))
    f = np.arange(1, steps + 1) / steps
    return Track(
        np.concatenate([track.t_s, track.t_s[-1] + f * duration]),
        np.concatenate([track.east_m, e0 + f * (to[0] - e0)]),
        np.concatenate([track.north_m, n0 + f * (to[1] - n0)]),
        np.concatenate([track.up_m, u0 + f * (to[2] - u0)]),
    )
