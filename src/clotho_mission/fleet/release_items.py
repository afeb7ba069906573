"""What a timed release reads of the mission on board, and which item it makes current (pure).

The hold is the NAV_LOITER_UNLIM before the route, A the first NAV_WAYPOINT after it; the hold's
airspeed is the DO_CHANGE_SPEED before it, and a DO_CHANGE_SPEED between the hold and A is the
run-in's, which the release runs (:mod:`clotho_mission.mission.hold_speed`).
"""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.errors import MissionError
from clotho_mission.fleet.release_core import ReleaseGeometry
from clotho_mission.mission.hold_speed import release_target
from clotho_mission.mission.items import MissionItem

__all__ = ["release_geometry", "release_item", "release_target"]


def release_geometry(
    items: Sequence[MissionItem], seq: int, vehicle: str = "vehicle"
) -> ReleaseGeometry:
    """The hold (the last NAV_LOITER_UNLIM before ``seq``), its airspeed (the last
    DO_CHANGE_SPEED airspeed before the hold, None if none), the run-in's (a DO_CHANGE_SPEED
    between the hold and A, which the release runs) and A (item ``seq``)."""
    hold_index = max(
        (i for i in range(seq) if items[i].command == mavlink.MAV_CMD_NAV_LOITER_UNLIM),
        default=None,
    )
    if hold_index is None:
        raise MissionError(vehicle, f"no NAV_LOITER_UNLIM hold before item {seq}")
    hold = items[hold_index]
    speeds: list[float | None] = [None, None]  # before the hold, between it and A
    for i, it in enumerate(items[:seq]):
        if it.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0 and it.param1 == 0:
            speeds[i > hold_index] = float(it.param2)
    radius = float(hold.param3)
    if radius == 0:
        raise MissionError(vehicle, f"the hold (item {hold_index}) has no loiter radius (param3)")
    a = items[seq]
    return ReleaseGeometry(
        hold.lat_deg, hold.lon_deg, abs(radius), radius > 0, speeds[0], a.lat_deg, a.lon_deg,
        speeds[1],
    )  # fmt: skip


def release_item(items: Sequence[MissionItem], vehicle: str = "vehicle") -> int:
    """Index of the first route item: the first NAV_WAYPOINT after the first NAV_LOITER_UNLIM.

    Raises MissionError when the mission has no hold (it would start on its own) or nothing after
    the hold to release to.
    """
    hold = next(
        (i for i, it in enumerate(items) if it.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM), None
    )
    if hold is None:
        raise MissionError(
            vehicle,
            "its mission has no NAV_LOITER_UNLIM hold, so there is nothing to release "
            "(plan with `mission: {start: hold}`)",
        )
    for index in range(hold + 1, len(items)):
        if items[index].command == mavlink.MAV_CMD_NAV_WAYPOINT:
            return index
    raise MissionError(vehicle, f"its mission has no NAV_WAYPOINT after the hold (item {hold})")
