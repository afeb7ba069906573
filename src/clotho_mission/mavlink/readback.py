"""What a vehicle stores and hands back: float32 transit, decoding, and read-back comparison.

A mission read back from a vehicle is compared with the one sent by :func:`verify_mission`, under
the rewrites each autopilot is known to make (shared/reference/autopilot-sitl.md, "Read-back").
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.mission.items import MissionItem

#: commands whose x/y/z are a position (ArduPilot stores them as a Location: AP_Mission
#: ``stored_in_location``); for every other command the frame is meaningless to ArduPilot
POSITIONAL_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TURNS,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_LAND,
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
        mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
        mavlink.MAV_CMD_NAV_VTOL_TAKEOFF,
        mavlink.MAV_CMD_NAV_VTOL_LAND,
        mavlink.MAV_CMD_NAV_GUIDED_ENABLE,
        mavlink.MAV_CMD_NAV_PAYLOAD_PLACE,
        mavlink.MAV_CMD_DO_SET_HOME,
        mavlink.MAV_CMD_DO_LAND_START,
        mavlink.MAV_CMD_DO_GO_AROUND,
        mavlink.MAV_CMD_DO_SET_ROI,
    }
)
#: MAV_FRAME *_INT variants and their non-INT meaning (same semantics)
_FRAME_CANON = {
    mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
#: commands whose param4 may be NaN ("unset") and which ArduPilot may hand back as 0
_NAN_P4_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LAND,
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_NAV_VTOL_TAKEOFF,
    }
)


def _f32(value: float) -> float:
    """The float32 a MAVLink float field carries (NaN kept)."""
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def as_transmitted(item: MissionItem) -> MissionItem:
    """The item as it is after a trip through MISSION_ITEM_INT (params and z are float32)."""
    return replace(
        item,
        param1=_f32(item.param1),
        param2=_f32(item.param2),
        param3=_f32(item.param3),
        param4=_f32(item.param4),
        z=_f32(item.z),
        autocontinue=bool(item.autocontinue),
        current=bool(item.current),
    )


def item_from_message(msg: Any) -> MissionItem:
    """A MissionItem from a received MISSION_ITEM_INT (or legacy float MISSION_ITEM)."""
    if msg.get_type() == "MISSION_ITEM":
        x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
    else:
        x, y = int(msg.x), int(msg.y)
    return MissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=x,
        y=y,
        z=float(msg.z),
        autocontinue=bool(msg.autocontinue),
        current=bool(msg.current),
        mission_type=int(getattr(msg, "mission_type", 0)),
    )


@dataclass(frozen=True)
class Difference:
    """One way the vehicle's stored mission differs from the one sent."""

    seq: int | None
    field: str
    sent: object
    received: object

    def __str__(self) -> str:
        where = f"item {self.seq}" if self.seq is not None else "mission"
        return f"{where}: {self.field} sent {self.sent!r}, vehicle has {self.received!r}"


def _same_float(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    a32, b32 = _f32(a), _f32(b)
    return abs(a32 - b32) <= tol * max(1.0, abs(a32), abs(b32))


def verify_mission(
    sent: Sequence[MissionItem],
    received: Sequence[MissionItem],
    autopilot: str = "generic",
    *,
    param_tol: float = 1e-6,
    z_tol_m: float = 0.011,
) -> list[Difference]:
    """Compare a sent mission with the one read back; empty list = identical as stored.

    Floats are compared as the float32 they travel as, within ``param_tol`` (relative) and
    ``z_tol_m`` (ArduPilot stores altitudes in integer cm). Known autopilot rewrites are not
    differences:

    * ``ardupilot``: item 0 is the vehicle's own home (not compared); positional items come back in
      the non-INT frame (6 -> 3, 5 -> 0, 11 -> 10); for non-positional (DO_) items the frame is
      ignored (sent 2, read back 0) and autocontinue is not stored; an unset (NaN) param4 of a
      waypoint-like item may come back as 0.
    * ``px4``: frames compared by meaning (6 == 3 ...).
    * ``generic`` (MAVSDK and other exact stores): everything compared exactly (as float32).
    """
    if autopilot not in ("ardupilot", "px4", "generic"):
        raise ValueError(f"unknown autopilot {autopilot!r}")
    diffs: list[Difference] = []
    if len(sent) != len(received):
        diffs.append(Difference(None, "item count", len(sent), len(received)))
    for s, r in zip(sent, received, strict=False):
        seq = s.seq
        if r.seq != s.seq:
            diffs.append(Difference(seq, "seq", s.seq, r.seq))
        if autopilot == "ardupilot" and seq == 0:
            continue  # the vehicle's home, whatever was sent
        if r.command != s.command:
            diffs.append(Difference(seq, "command", s.command_name, r.command_name))
            continue  # other fields mean different things now
        positional = s.command in POSITIONAL_COMMANDS
        if autopilot == "generic":
            frames_equal = s.frame == r.frame
        elif autopilot == "ardupilot" and not positional:
            frames_equal = True
        else:
            frames_equal = _FRAME_CANON.get(s.frame, s.frame) == _FRAME_CANON.get(r.frame, r.frame)
        if not frames_equal:
            diffs.append(Difference(seq, "frame", s.frame_name, r.frame_name))
        if autopilot != "ardupilot" and bool(s.autocontinue) != bool(r.autocontinue):
            diffs.append(
                Difference(seq, "autocontinue", bool(s.autocontinue), bool(r.autocontinue))
            )
        for i, (a, b) in enumerate(zip(s.params, r.params, strict=True), start=1):
            if (
                autopilot == "ardupilot"
                and i == 4
                and s.command in _NAN_P4_COMMANDS
                and math.isnan(a)
                and (b == 0.0 or math.isnan(b))
            ):
                continue
            if not _same_float(a, b, param_tol):
                diffs.append(Difference(seq, f"param{i}", a, b))
        if s.x != r.x:
            diffs.append(Difference(seq, "x", s.x, r.x))
        if s.y != r.y:
            diffs.append(Difference(seq, "y", s.y, r.y))
        ztol = z_tol_m if autopilot != "generic" else 0.0
        if math.isnan(s.z) or math.isnan(r.z):
            if not (math.isnan(s.z) and math.isnan(r.z)):
                diffs.append(Difference(seq, "z", s.z, r.z))
        elif abs(_f32(s.z) - _f32(r.z)) > ztol:
            diffs.append(Difference(seq, "z", s.z, r.z))
    return diffs
