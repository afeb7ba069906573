"""Test missions shaped like the ones clotho-mission generates, and an exact comparison key."""

from __future__ import annotations

import math
import struct

from clotho_mission.mission.items import MissionItem

NAN = float("nan")


def make_mission(
    n: int, *, seed: int = 0, lat_e7: int = 411155000, lon_e7: int = 141781000
) -> tuple[MissionItem, ...]:
    """n items: home, takeoff, waypoints with a speed change every 20, an unlimited loiter last."""
    if n < 3:
        raise ValueError("at least home, takeoff and a loiter")
    items = [MissionItem(0, 0, 16, x=lat_e7, y=lon_e7, z=50.0)]
    items.append(MissionItem(1, 6, 22, param1=12.0, param4=NAN, x=lat_e7, y=lon_e7, z=40.0 + seed))
    for seq in range(2, n - 1):
        if seq % 20 == 0:
            items.append(
                MissionItem(seq, 2, 178, param1=0.0, param2=14.5 + (seq % 7) * 0.5, param3=-1.0)
            )
        else:
            angle = 0.013 * seq + seed
            items.append(
                MissionItem(
                    seq,
                    6,
                    16,
                    param2=25.0,
                    param4=NAN,
                    x=lat_e7 + int(9000 * math.sin(angle)) + seq * 37,
                    y=lon_e7 + int(12000 * math.cos(angle)) + seed * 101,
                    z=100.0 + 0.25 * (seq % 9),
                )
            )
    items.append(
        MissionItem(n - 1, 6, 17, param3=80.0, param4=NAN, x=lat_e7, y=lon_e7 + 5000, z=100.0)
    )
    return tuple(items)


def wire_key(item: MissionItem) -> tuple[object, ...]:
    """Every field as it travels in MISSION_ITEM_INT (float32 bytes, so NaN == NaN)."""
    floats = struct.pack("<5f", item.param1, item.param2, item.param3, item.param4, item.z)
    return (
        item.seq,
        item.frame,
        item.command,
        bool(item.autocontinue),
        floats,
        item.x,
        item.y,
        item.mission_type,
    )


def wire_keys(items: tuple[MissionItem, ...] | list[MissionItem]) -> list[tuple[object, ...]]:
    return [wire_key(i) for i in items]
