"""The MAVLink mission protocol, vehicle side, for the flying simulated vehicle (pure).

A vehicle-side implementation written apart from the ground client (:mod:`.mission_client`
drives the ground-side machines of :mod:`.mission_upload` / :mod:`.mission_download`), after the
MAVLink mission service (https://mavlink.io/en/services/mission.html) and ArduPilot's
``MissionItemProtocol``:

- upload: MISSION_COUNT starts a transfer (one at a time; a new COUNT restarts it), the vehicle
  asks MISSION_REQUEST_INT for each seq in order, an item out of order is answered by asking
  again for the one it wants, the last item is answered MISSION_ACK ACCEPTED and the mission is
  stored only then (a transfer cut short leaves the old mission). A transfer silent for
  :data:`ITEM_TIMEOUT_S` is asked again, up to :data:`ITEM_RETRIES` times, then dropped;
- download: MISSION_REQUEST_LIST is answered MISSION_COUNT, each MISSION_REQUEST_INT (or the
  legacy MISSION_REQUEST) by its MISSION_ITEM_INT as stored;
- MISSION_CLEAR_ALL empties the mission and is answered ACCEPTED;
- only the mission type MISSION: fence and rally requests are answered MISSION_ACK UNSUPPORTED.

It consumes decoded messages (pymavlink objects, or anything with the same attributes) with the
time they arrived and returns the messages to send (pymavlink message objects, not yet packed).
It opens no socket and reads no clock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.mission.items import MissionItem

#: a transfer with nothing received for this long (vehicle seconds) is asked again
ITEM_TIMEOUT_S = 1.0
#: asked again this many times, then the transfer is dropped (the old mission stays)
ITEM_RETRIES = 5
_MISSION = mavlink.MAV_MISSION_TYPE_MISSION


@dataclass
class VehicleMissionStore:
    """One vehicle's stored mission and its transfer in progress."""

    sysid: int
    compid: int
    items: tuple[MissionItem, ...] = ()
    uploads: int = 0  # missions stored so far
    _incoming: list[MissionItem] = field(default_factory=list)
    _count: int | None = None  # items expected by the transfer in progress
    _peer: tuple[int, int] = (255, 0)
    _last_s: float = 0.0
    _retries: int = 0

    @property
    def receiving(self) -> bool:
        return self._count is not None

    def handle(self, msg: Any, now_s: float) -> tuple[list[Any], bool]:
        """(replies, whether a new mission was stored) for one message addressed to us."""
        name = msg.get_type()
        mission_type = int(getattr(msg, "mission_type", _MISSION))
        if (
            name.startswith("MISSION_")
            and name not in ("MISSION_ACK",)
            and mission_type != _MISSION
        ):
            return [self._ack(mavlink.MAV_MISSION_UNSUPPORTED, mission_type, msg)], False
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if name == "MISSION_COUNT":
            self._peer, self._count, self._incoming = peer, int(msg.count), []
            self._last_s, self._retries = now_s, 0
            if self._count == 0:
                return self._store(msg)
            return [self._request(0)], False
        if name == "MISSION_ITEM_INT":
            return self._item(msg, now_s)
        if name == "MISSION_REQUEST_LIST":
            return [mavlink.MAVLink_mission_count_message(*peer, len(self.items), _MISSION)], False
        if name in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            seq = int(msg.seq)
            if not 0 <= seq < len(self.items):
                return [self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, _MISSION, msg)], False
            return [item_message(self.items[seq], *peer)], False
        if name == "MISSION_CLEAR_ALL":
            self.items, self._count = (), None
            return [self._ack(mavlink.MAV_MISSION_ACCEPTED, _MISSION, msg)], False
        return [], False

    def tick(self, now_s: float) -> list[Any]:
        """Ask again for the item a silent transfer waits for; drop it after the retries."""
        if self._count is None or now_s - self._last_s < ITEM_TIMEOUT_S:
            return []
        self._last_s = now_s
        self._retries += 1
        if self._retries > ITEM_RETRIES:
            self._count, self._incoming = None, []
            return []
        return [self._request(len(self._incoming))]

    def _item(self, msg: Any, now_s: float) -> tuple[list[Any], bool]:
        if self._count is None:
            # a late duplicate of the last item: its ACK was lost, say ACCEPTED again
            if self.items and int(msg.seq) == len(self.items) - 1:
                return [self._ack(mavlink.MAV_MISSION_ACCEPTED, _MISSION, msg)], False
            return [self._ack(mavlink.MAV_MISSION_ERROR, _MISSION, msg)], False
        self._last_s, self._retries = now_s, 0
        want = len(self._incoming)
        if int(msg.seq) != want:
            return [self._request(want)], False  # a duplicate or a gap: ask for the one we want
        self._incoming.append(item_from_message(msg))
        if len(self._incoming) < self._count:
            return [self._request(want + 1)], False
        return self._store(msg)

    def _store(self, msg: Any) -> tuple[list[Any], bool]:
        self.items, self._count = tuple(self._incoming), None
        self._incoming = []
        self.uploads += 1
        return [self._ack(mavlink.MAV_MISSION_ACCEPTED, _MISSION, msg)], True

    def _request(self, seq: int) -> Any:
        return mavlink.MAVLink_mission_request_int_message(*self._peer, seq, _MISSION)

    def _ack(self, result: int, mission_type: int, msg: Any) -> Any:
        return mavlink.MAVLink_mission_ack_message(
            msg.get_srcSystem(), msg.get_srcComponent(), result, mission_type
        )


def item_from_message(msg: Any) -> MissionItem:
    """A MISSION_ITEM_INT as the project's MissionItem (values as they travelled)."""
    return MissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        current=bool(msg.current),
        autocontinue=bool(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=int(msg.x),
        y=int(msg.y),
        z=float(msg.z),
        mission_type=_MISSION,
    )


def item_message(item: MissionItem, target_system: int, target_component: int) -> Any:
    """The MISSION_ITEM_INT that hands ``item`` back, as stored."""
    return mavlink.MAVLink_mission_item_int_message(
        target_system, target_component, item.seq, item.frame, item.command, 0,
        int(item.autocontinue), item.param1, item.param2, item.param3, item.param4,
        item.x, item.y, item.z, _MISSION,
    )  # fmt: skip


def hold_and_release(items: Sequence[MissionItem]) -> tuple[int, int] | None:
    """(seq of the first NAV_LOITER_UNLIM, seq of the first NAV_WAYPOINT after it), or None."""
    hold = next((it.seq for it in items if it.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM), None)
    if hold is None:
        return None
    after = next(
        (it.seq for it in items if it.seq > hold and it.command == mavlink.MAV_CMD_NAV_WAYPOINT),
        None,
    )
    return None if after is None else (hold, after)
