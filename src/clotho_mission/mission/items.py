"""The mission item value: one MAVLink MISSION_ITEM_INT, as stored in files and sent over links.

Latitude and longitude are kept as integers in 1e-7 degree (the MISSION_ITEM_INT encoding) so that
files and links round-trip exactly; ``lat_deg`` / ``lon_deg`` give degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as mavlink

#: MAV_FRAME values used by missions
FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL  # 0
FRAME_MISSION = mavlink.MAV_FRAME_MISSION  # 2
FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3
FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT  # 5
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6
FRAME_GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT  # 10
FRAME_GLOBAL_TERRAIN_ALT_INT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT  # 11

#: MAV_CMD values the generator writes (names and numbers from pymavlink's common dialect)
CMD_NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT  # 16
CMD_NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM  # 17
#: MAV_CMD values below this are NAV commands
CMD_NAV_LAST = mavlink.MAV_CMD_NAV_LAST  # 95
CMD_NAV_LOITER_TURNS = mavlink.MAV_CMD_NAV_LOITER_TURNS  # 18
CMD_NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME  # 19
CMD_NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
CMD_NAV_LAND = mavlink.MAV_CMD_NAV_LAND  # 21
CMD_NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF  # 22
CMD_NAV_LOITER_TO_ALT = mavlink.MAV_CMD_NAV_LOITER_TO_ALT  # 31
CMD_DO_JUMP = mavlink.MAV_CMD_DO_JUMP  # 177
CMD_DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED  # 178
CMD_DO_LAND_START = mavlink.MAV_CMD_DO_LAND_START  # 189

#: SPEED_TYPE for DO_CHANGE_SPEED param1
SPEED_TYPE_AIRSPEED = mavlink.SPEED_TYPE_AIRSPEED  # 0

#: commands whose x/y/z are a position with an altitude the vehicle flies to (QGC writes
#: ``Altitude``/``AltitudeMode`` for these; their frame is a global one). DO_LAND_START carries a
#: position too but no altitude, and is written in MAV_FRAME_MISSION like the other DO items.
ALTITUDE_COMMANDS = frozenset(
    {
        CMD_NAV_WAYPOINT,
        CMD_NAV_LOITER_UNLIM,
        CMD_NAV_LOITER_TURNS,
        CMD_NAV_LOITER_TIME,
        CMD_NAV_LAND,
        CMD_NAV_TAKEOFF,
        CMD_NAV_LOITER_TO_ALT,
        mavlink.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
        mavlink.MAV_CMD_NAV_VTOL_TAKEOFF,
        mavlink.MAV_CMD_NAV_VTOL_LAND,
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
    }
)

#: frames whose x/y are latitude/longitude
GLOBAL_FRAMES = frozenset(
    {
        FRAME_GLOBAL,
        FRAME_GLOBAL_RELATIVE_ALT,
        FRAME_GLOBAL_INT,
        FRAME_GLOBAL_RELATIVE_ALT_INT,
        FRAME_GLOBAL_TERRAIN_ALT,
        FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)

DEG_E7 = 1e7


def deg_to_e7(value_deg: float) -> int:
    """Degrees to the integer 1e-7 degree encoding of MISSION_ITEM_INT (nearest, not truncated)."""
    return int(round(value_deg * DEG_E7))


def e7_to_text(value_e7: int) -> str:
    """An integer 1e-7 degree value as an exact decimal string with 7 decimals ("-35.3632620").

    Built from the integer digits, so writing and reading back is exact (no float rounding).
    """
    sign = "-" if value_e7 < 0 else ""
    whole, frac = divmod(abs(int(value_e7)), 10_000_000)
    return f"{sign}{whole}.{frac:07d}"


#: local frames, whose x/y MISSION_ITEM_INT encodes as metres * 1e4
LOCAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_LOCAL_ENU,
        mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_NED,
        mavlink.MAV_FRAME_BODY_OFFSET_NED,
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_LOCAL_FLU,
    }
)


def _scale(frame: int) -> float:
    return 1e4 if frame in LOCAL_FRAMES else DEG_E7


def param_to_x(frame: int, value: float) -> int:
    """A file's param5/param6 (degrees, or metres for local frames) to the integer x/y.

    Global frames (and MAV_FRAME_MISSION, where a DO_LAND_START's position lives) use 1e-7 units,
    as MISSION_ITEM_INT encodes latitude/longitude; local frames use 1e-4 m. NaN (unset) becomes 0.
    """
    if not math.isfinite(value):
        return 0
    return int(round(value * _scale(frame)))


def x_to_param(frame: int, value: int) -> float:
    """The inverse of :func:`param_to_x`."""
    return value / _scale(frame)


@dataclass(frozen=True)
class Home:
    """The home position of a mission: WGS84 degrees, altitude AMSL (m).

    ArduPilot stores it as item 0 (frame GLOBAL, absolute altitude); PX4 has no home item. Files
    always carry it: row 0 of a .waypoints file, ``plannedHomePosition`` of a .plan.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float

    def as_item(self) -> MissionItem:
        """The ArduPilot item 0 for this home (NAV_WAYPOINT, frame GLOBAL, AMSL altitude)."""
        return MissionItem(
            seq=0,
            frame=FRAME_GLOBAL,
            command=CMD_NAV_WAYPOINT,
            x=deg_to_e7(self.lat_deg),
            y=deg_to_e7(self.lon_deg),
            z=float(self.alt_m),
        )

    @staticmethod
    def from_item(item: MissionItem) -> Home:
        return Home(item.lat_deg, item.lon_deg, float(item.z))


@dataclass(frozen=True)
class MissionItem:
    """One mission item. ``x``/``y`` are lat/lon in 1e-7 degree for global frames (and for
    MAV_FRAME_MISSION, see :func:`param_to_x`), 1e-4 m for local frames.

    ``params`` are param1..param4 (NaN allowed where MAVLink allows "unset").
    """

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: bool = True
    current: bool = False
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION

    @property
    def lat_deg(self) -> float:
        return self.x / DEG_E7

    @property
    def lon_deg(self) -> float:
        return self.y / DEG_E7

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    @property
    def command_name(self) -> str:
        entry = mavlink.enums["MAV_CMD"].get(self.command)
        return entry.name if entry is not None else str(self.command)

    @property
    def frame_name(self) -> str:
        entry = mavlink.enums["MAV_FRAME"].get(self.frame)
        return entry.name if entry is not None else str(self.frame)

    @property
    def is_global(self) -> bool:
        """x/y are latitude/longitude (1e-7 degree)."""
        return self.frame in GLOBAL_FRAMES

    @property
    def has_altitude(self) -> bool:
        """The command flies to a position at an altitude (see :data:`ALTITUDE_COMMANDS`)."""
        return self.command in ALTITUDE_COMMANDS

    @property
    def param_list(self) -> tuple[float, float, float, float, float, float, float]:
        """param1..param7 as files write them: x/y decoded with :func:`x_to_param`."""
        return (
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            x_to_param(self.frame, self.x),
            x_to_param(self.frame, self.y),
            self.z,
        )

    @staticmethod
    def from_param_list(
        seq: int,
        frame: int,
        command: int,
        params: Sequence[float],
        *,
        autocontinue: bool = True,
        current: bool = False,
    ) -> MissionItem:
        """The inverse of :attr:`param_list`: param1..param7 as files store them (x/y encoded
        with :func:`param_to_x`)."""
        p = [float(v) for v in params]
        if len(p) != 7:
            raise ValueError(f"expected 7 parameters, got {len(p)}")
        return MissionItem(
            seq=seq,
            frame=frame,
            command=command,
            param1=p[0],
            param2=p[1],
            param3=p[2],
            param4=p[3],
            x=param_to_x(frame, p[4]),
            y=param_to_x(frame, p[5]),
            z=p[6],
            autocontinue=autocontinue,
            current=current,
        )

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    def same_as(
        self, other: MissionItem, *, param_tol: float = 1e-5, z_tol_m: float = 1e-3
    ) -> bool:
        """Equal as a vehicle would store it: NaN equals NaN, floats within tolerances."""

        def close(a: float, b: float, tol: float) -> bool:
            if math.isnan(a) or math.isnan(b):
                return math.isnan(a) and math.isnan(b)
            return abs(a - b) <= tol * max(1.0, abs(a), abs(b))

        return (
            self.seq == other.seq
            and self.frame == other.frame
            and self.command == other.command
            and all(close(a, b, param_tol) for a, b in zip(self.params, other.params))
            and self.x == other.x
            and self.y == other.y
            and close(self.z, other.z, z_tol_m)
            and bool(self.autocontinue) == bool(other.autocontinue)
        )
