"""The mission item value: one MAVLink MISSION_ITEM_INT, as stored in files and sent over links.

Latitude and longitude are kept as integers in 1e-7 degree (the MISSION_ITEM_INT encoding) so that
files and links round-trip exactly; ``lat_deg`` / ``lon_deg`` give degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as mavlink

#: MAV_FRAME values used by missions
FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL  # 0
FRAME_MISSION = mavlink.MAV_FRAME_MISSION  # 2
FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3
FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT  # 5
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6
FRAME_GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT  # 10

DEG_E7 = 1e7


def deg_to_e7(value_deg: float) -> int:
    """Degrees to the integer 1e-7 degree encoding of MISSION_ITEM_INT (nearest, not truncated)."""
    return int(round(value_deg * DEG_E7))


@dataclass(frozen=True)
class MissionItem:
    """One mission item. ``x``/``y`` are lat/lon in 1e-7 degree for global frames, else raw ints.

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

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    def same_as(self, other: MissionItem, *, param_tol: float = 1e-5, z_tol_m: float = 1e-3) -> bool:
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
