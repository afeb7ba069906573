"""The simulated autopilot's mission executor, vectorised over runs (pure).

Missions (lists of :class:`~clotho_mission.mission.items.MissionItem`) are compiled once into
arrays of shape (missions, items); every run has its own current item and flies one of them.

Behaviour, after ArduPlane's (commands_logic.cpp, AP_Mission):

- one item per navigation tick at most: a DO item is executed, a NAV item verified. Measured in
  SITL: a mission of micro-legs each followed by a DO_CHANGE_SPEED advanced about 22 items in
  2 s at 10 Hz (autopilot-sitl.md), i.e. one item per tick; this is what lets the aircraft
  outrun such a mission and loop back (the L1 "3 s past B" rule).
- NAV_WAYPOINT completes when the aircraft is within its acceptance radius (param2; 0 means
  ``min(WP_RADIUS, L1) * turn / 90 deg``, the turn to the next waypoint, WP_RADIUS when none)
  or has crossed its finish line (the line through it perpendicular to the leg). The completed
  waypoint becomes the next leg's start, unless the aircraft is already past the next
  waypoint's finish line when that one starts: then the leg starts at the aircraft
  (``set_next_WP``), and it turns back.
- NAV_LOITER_UNLIM circles its position at |param3| (0: WP_LOITER_RAD), counter-clockwise when
  param3 < 0, for ever: a release sets the current item (DO_SET_MISSION_CURRENT); the leg after
  it starts from the loiter centre, as ArduPlane's ``set_next_WP`` copies it.
- DO_CHANGE_SPEED with param1 0 (airspeed) sets the demand to ``eas_to_tas(param2, altitude)``
  (ArduPlane's airspeed is EAS; the default conversion is the identity, i.e. TAS). A speed
  outside the airframe's airspeed range, or param2 <= 0, is ignored, as ArduPlane does.
- NAV_RETURN_TO_LAUNCH, and the end of the mission (Plane switches to RTL): loiter at home at
  WP_LOITER_RAD, clockwise, at the present altitude.
- Any other item (home at seq 0, NAV_TAKEOFF for an aircraft already airborne, other DO items)
  completes at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    SPEED_TYPE_AIRSPEED,
    MissionItem,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: the command code of a padding slot past the end of a mission
END = -1
#: nav commands the executor flies
NAV_KINDS = (CMD_NAV_WAYPOINT, CMD_NAV_LOITER_UNLIM, CMD_NAV_RETURN_TO_LAUNCH)

#: converts an equivalent airspeed (m/s) at an altitude above home (m) to true airspeed
EasToTas = Callable[[Any, Any], Any]


def identity_eas_to_tas(eas_ms: Any, up_m: Any) -> Any:
    """The default: the commanded airspeed is taken as true airspeed."""
    return eas_ms


class ToEnu(Protocol):
    """What the executor needs of geo.frame.EnuFrame."""

    def to_enu(self, lat_deg: Any, lon_deg: Any, alt_m: Any = 0.0) -> tuple[Any, Any, Any]: ...


@dataclass(frozen=True, eq=False)
class CompiledMissions:
    """Missions as padded arrays (missions, items); positions in the ENU frame (m)."""

    command: IntArray
    east_m: FloatArray
    north_m: FloatArray
    up_m: FloatArray
    param1: FloatArray
    param2: FloatArray
    param3: FloatArray
    turn_factor: FloatArray  # waypoints: turn to the next waypoint / 90 deg (clipped), -1: none
    next_nav: IntArray  # (missions, items + 1): first NAV item at or after k; items = none
    home_east_m: FloatArray
    home_north_m: FloatArray

    @property
    def item_count(self) -> int:
        return int(self.command.shape[1])


def compile_missions(
    missions: Sequence[Sequence[MissionItem]],
    frame: ToEnu,
    home_alt_m: Sequence[float] | None = None,
) -> CompiledMissions:
    """Arrays for ``missions`` (each indexed by seq: item k is ``missions[m][k]``).

    Altitudes are relative to home; items in an absolute frame (the ArduPilot home item) are
    made relative with ``home_alt_m`` (AMSL) when it is given.
    """
    if not missions:
        raise ValueError("compile_missions needs at least one mission")
    m_count = len(missions)
    k_count = max(len(m) for m in missions) or 1
    command = np.full((m_count, k_count), END, dtype=np.int64)
    east = np.zeros((m_count, k_count))
    north = np.zeros((m_count, k_count))
    up = np.zeros((m_count, k_count))
    p1 = np.zeros((m_count, k_count))
    p2 = np.zeros((m_count, k_count))
    p3 = np.zeros((m_count, k_count))
    home_e = np.zeros(m_count)
    home_n = np.zeros(m_count)
    for m, items in enumerate(missions):
        for k, item in enumerate(items):
            if item.seq != k:
                raise ValueError(f"mission {m}: item {k} has seq {item.seq}")
            command[m, k] = item.command
            p1[m, k], p2[m, k], p3[m, k] = (
                _finite(item.param1),
                _finite(item.param2),
                _finite(item.param3),
            )
            if item.is_global and (item.x != 0 or item.y != 0):
                e, n, _ = frame.to_enu(item.lat_deg, item.lon_deg, 0.0)
                east[m, k], north[m, k] = float(e), float(n)
            absolute = item.frame in (FRAME_GLOBAL, FRAME_GLOBAL_INT)
            base = home_alt_m[m] if (absolute and home_alt_m is not None) else 0.0
            up[m, k] = float(item.z) - base
        if items and items[0].is_global:
            home_e[m], home_n[m] = east[m, 0], north[m, 0]
    is_nav = np.isin(command, NAV_KINDS)
    next_nav = np.full((m_count, k_count + 1), k_count, dtype=np.int64)
    for k in range(k_count - 1, -1, -1):
        next_nav[:, k] = np.where(is_nav[:, k], k, next_nav[:, k + 1])
    turn = _turn_factors(command, east, north, next_nav)
    return CompiledMissions(command, east, north, up, p1, p2, p3, turn, next_nav, home_e, home_n)


def _finite(value: float) -> float:
    return float(value) if math.isfinite(value) else 0.0


def _turn_factors(
    command: IntArray, east: FloatArray, north: FloatArray, next_nav: IntArray
) -> FloatArray:
    """For each waypoint, the heading change from its incoming leg to the next waypoint's leg,
    over 90 deg, clipped to [0, 1]; -1 where there is no such pair (WP_RADIUS applies)."""
    m_count, k_count = command.shape
    out = np.full((m_count, k_count), -1.0)
    for m in range(m_count):
        wps = [k for k in range(k_count) if command[m, k] == CMD_NAV_WAYPOINT]
        for i in range(1, len(wps) - 1):
            a, b, c = wps[i - 1], wps[i], wps[i + 1]
            h1 = math.atan2(north[m, b] - north[m, a], east[m, b] - east[m, a])
            h2 = math.atan2(north[m, c] - north[m, b], east[m, c] - east[m, b])
            turn = abs((h2 - h1 + math.pi) % (2 * math.pi) - math.pi)
            out[m, b] = min(math.degrees(turn), 90.0) / 90.0
    return out


def _clip_index(item: IntArray, last: int) -> IntArray:
    # np.minimum/np.maximum: np.clip costs several times more on the few-element arrays here
    return np.minimum(np.maximum(item, 0), last)


def item_at(cm: CompiledMissions, table: NDArray[Any], mission: IntArray, item: IntArray) -> Any:
    """``table[mission, item]`` with items past the end reading the END slot's default."""
    k = _clip_index(item, cm.item_count - 1)
    return table[mission, k]


def command_at(cm: CompiledMissions, mission: IntArray, item: IntArray) -> IntArray:
    cmd = cm.command[mission, _clip_index(item, cm.item_count - 1)]
    return np.where(item >= cm.item_count, END, cmd)


@dataclass(frozen=True, eq=False)
class Tick:
    """What one executor tick changed: the current item, the leg start, the speed demand."""

    item: IntArray
    prev_e: FloatArray
    prev_n: FloatArray
    demand_tas: FloatArray


def tick(
    cm: CompiledMissions,
    mission: IntArray,
    item: IntArray,
    east: FloatArray,
    north: FloatArray,
    up: FloatArray,
    prev_e: FloatArray,
    prev_n: FloatArray,
    demand_tas: FloatArray,
    l1_dist_m: FloatArray,
    wp_radius_m: float,
    airspeed_range_ms: tuple[float, float],
    eas_to_tas: EasToTas = identity_eas_to_tas,
) -> Tick:
    """One navigation tick of the executor for every run (at most one item each)."""
    cmd = command_at(cm, mission, item)
    tx = item_at(cm, cm.east_m, mission, item)
    ty = item_at(cm, cm.north_m, mission, item)

    # waypoints: acceptance radius or finish line
    is_wp = cmd == CMD_NAV_WAYPOINT
    p2 = item_at(cm, cm.param2, mission, item)
    turn = item_at(cm, cm.turn_factor, mission, item)
    auto_r = np.minimum(wp_radius_m, l1_dist_m)
    accept = np.where(p2 > 0, p2, np.where(turn < 0, auto_r, auto_r * turn))
    dist = np.hypot(east - tx, north - ty)
    past = past_finish_line(east, north, prev_e, prev_n, tx, ty)
    reached = is_wp & ((dist <= accept) | past)

    # DO_CHANGE_SPEED (airspeed type): a new demand within the airframe's range
    is_speed = cmd == CMD_DO_CHANGE_SPEED
    p1 = item_at(cm, cm.param1, mission, item)
    lo, hi = airspeed_range_ms
    valid = is_speed & (np.round(p1) == SPEED_TYPE_AIRSPEED) & (p2 >= lo) & (p2 <= hi) & (p2 > 0)
    demand = np.where(valid, np.asarray(eas_to_tas(p2, up), dtype=float), demand_tas)

    # everything that is neither a waiting nav item nor past the end completes at once
    waiting = (cmd == CMD_NAV_LOITER_UNLIM) | (cmd == CMD_NAV_RETURN_TO_LAUNCH) | (cmd == END)
    advance = reached | (~is_wp & ~waiting)
    new_item = np.where(advance, item + 1, item)
    new_e = np.where(reached, tx, prev_e)
    new_n = np.where(reached, ty, prev_n)
    started = advance & (command_at(cm, mission, new_item) == CMD_NAV_WAYPOINT)
    new_e, new_n = start_leg(cm, mission, new_item, started, east, north, new_e, new_n)
    return Tick(new_item, new_e, new_n, demand)


def past_finish_line(
    east: FloatArray,
    north: FloatArray,
    from_e: FloatArray,
    from_n: FloatArray,
    to_e: FloatArray,
    to_n: FloatArray,
) -> NDArray[np.bool_]:
    """Past the line through ``to`` perpendicular to the leg from ``from`` (ArduPilot's
    ``past_interval_finish_line``: the position's proportion along the leg is >= 1)."""
    leg_e, leg_n = to_e - from_e, to_n - from_n
    leg2 = leg_e * leg_e + leg_n * leg_n
    return (leg2 > 1e-12) & (((east - from_e) * leg_e + (north - from_n) * leg_n) >= leg2)


def start_leg(
    cm: CompiledMissions,
    mission: IntArray,
    item: IntArray,
    started: NDArray[np.bool_],
    east: FloatArray,
    north: FloatArray,
    prev_e: FloatArray,
    prev_n: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """The leg start when waypoint ``item`` is started (ArduPlane's ``set_next_WP``): if the
    aircraft is already past the new waypoint's finish line, the leg starts at the aircraft
    instead, so the waypoint is not completed at once; the aircraft turns back to it. This is
    what makes ArduPlane loop when micro-legs fall behind it."""
    te = item_at(cm, cm.east_m, mission, item)
    tn = item_at(cm, cm.north_m, mission, item)
    behind = started & past_finish_line(east, north, prev_e, prev_n, te, tn)
    return np.where(behind, east, prev_e), np.where(behind, north, prev_n)
