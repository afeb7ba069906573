"""The MAVLink mission protocol, ground side, as explicit states and transitions: the vocabulary.

Two machines, :class:`~.mission_upload.UploadProtocol` and
:class:`~.mission_download.DownloadProtocol`, follow the MAVLink mission service
(https://mavlink.io/en/services/mission.html; summarised in the project's
shared/reference/formats.md §3). Each consumes events (a message received, or a :class:`Timeout`:
nothing arrived by its ``wake_at``) with the time they happened, and answers with a :class:`Step`:
the commands to carry out, in order, and the outcome once there is one. They open no socket, start
no thread and read no clock: :class:`~.mission_client.MissionClient` brings the link and the clock.
An event a phase does not allow raises :class:`ProtocolStateError` at once.

This module holds what both share: the events, the commands, the outcomes, and the
MAV_MISSION_RESULT sentences.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.mission.items import MissionItem

ACCEPTED: int = mavlink.MAV_MISSION_ACCEPTED
INVALID_SEQUENCE: int = mavlink.MAV_MISSION_INVALID_SEQUENCE
NO_SPACE: int = mavlink.MAV_MISSION_NO_SPACE
DENIED: int = mavlink.MAV_MISSION_DENIED

#: every MAV_MISSION_RESULT as a sentence for the person at the ground station
RESULT_SENTENCES: dict[int, str] = {
    mavlink.MAV_MISSION_ACCEPTED: "the vehicle accepted the mission",
    mavlink.MAV_MISSION_ERROR: "the vehicle reported a generic error (see its messages)",
    mavlink.MAV_MISSION_UNSUPPORTED_FRAME: (
        "the vehicle does not support a coordinate frame used by an item"
    ),
    mavlink.MAV_MISSION_UNSUPPORTED: "the vehicle does not support a command used by an item",
    mavlink.MAV_MISSION_NO_SPACE: "the mission has more items than the vehicle can store",
    mavlink.MAV_MISSION_INVALID: "an item has an invalid parameter",
    mavlink.MAV_MISSION_INVALID_PARAM1: "param1 of an item is invalid for its command",
    mavlink.MAV_MISSION_INVALID_PARAM2: "param2 of an item is invalid for its command",
    mavlink.MAV_MISSION_INVALID_PARAM3: "param3 of an item is invalid for its command",
    mavlink.MAV_MISSION_INVALID_PARAM4: "param4 of an item is invalid for its command",
    mavlink.MAV_MISSION_INVALID_PARAM5_X: "x (param5, latitude) of an item is invalid",
    mavlink.MAV_MISSION_INVALID_PARAM6_Y: "y (param6, longitude) of an item is invalid",
    mavlink.MAV_MISSION_INVALID_PARAM7: "z (param7, altitude) of an item is invalid",
    mavlink.MAV_MISSION_INVALID_SEQUENCE: "an item arrived out of sequence",
    mavlink.MAV_MISSION_DENIED: (
        "the vehicle refused the transfer (another transfer in progress, or not allowed now)"
    ),
    mavlink.MAV_MISSION_OPERATION_CANCELLED: "the transfer was cancelled",
}


def result_name(result: int) -> str:
    """MAV_MISSION_RESULT name without the MAV_MISSION_ prefix (``NO_SPACE``)."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name.removeprefix("MAV_MISSION_") if entry is not None else f"RESULT_{result}"


def result_sentence(result: int) -> str:
    return RESULT_SENTENCES.get(result, f"the vehicle answered with unknown result {result}")


@dataclass(frozen=True)
class TransferTiming:
    """How long a transfer waits, and how often it tries again.

    ``timeout_s``: how long the vehicle may stay silent (MAVLink recommends 1.5 s); ``retries``:
    such silences in a row before the transfer fails (5); ``item_timeout_s``: the quicker re-send
    of the last item, and of download requests, on a lossy link (at most ``timeout_s``);
    ``boot_retries`` / ``boot_retry_delay_s``: NO_SPACE answers retried right after a boot.
    """

    timeout_s: float = 1.5
    retries: int = 5
    item_timeout_s: float = 0.25
    boot_retries: int = 3
    boot_retry_delay_s: float = 1.0

    def __post_init__(self) -> None:
        if self.timeout_s <= 0 or self.retries < 0:
            raise ValueError("timeout_s must be > 0 and retries >= 0")

    @property
    def resend_s(self) -> float:
        """``item_timeout_s``, never longer than ``timeout_s``."""
        return min(self.item_timeout_s, self.timeout_s)


#: MAVLink's recommended waits and retries
DEFAULT_TIMING = TransferTiming()


class ProtocolStateError(RuntimeError):
    """An event the machine's phase does not allow: a fault of the driver, not of the vehicle."""


# ---- events (what happened) -------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Timeout:
    """Nothing arrived until the ``now`` this event is handled with (the machine's ``wake_at``)."""


@dataclass(frozen=True, slots=True)
class AckReceived:
    """MISSION_ACK with a MAV_MISSION_RESULT (and the vehicle's plan id, 0 for none)."""

    result: int
    opaque_id: int = 0


@dataclass(frozen=True, slots=True)
class ItemRequested:
    """MISSION_REQUEST_INT, or ArduPilot's legacy MISSION_REQUEST: both want MISSION_ITEM_INT."""

    seq: int


@dataclass(frozen=True, slots=True)
class ReadBackResult:
    """Whether the mission read back from the vehicle matches the one sent."""

    matches: bool


@dataclass(frozen=True, slots=True)
class CountReceived:
    """MISSION_COUNT: how many items the vehicle holds (and its plan id, 0 for none)."""

    count: int
    opaque_id: int = 0


@dataclass(frozen=True, slots=True)
class ItemReceived:
    """MISSION_ITEM_INT (or legacy MISSION_ITEM), already decoded."""

    seq: int
    item: MissionItem


UploadEvent = Timeout | AckReceived | ItemRequested | ReadBackResult
DownloadEvent = Timeout | AckReceived | CountReceived | ItemReceived


# ---- commands (what to do) --------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SendCount:
    count: int


@dataclass(frozen=True, slots=True)
class SendItem:
    seq: int


@dataclass(frozen=True, slots=True)
class ReadBack:
    """Download the mission, compare it with the one sent, and hand back a ReadBackResult."""


@dataclass(frozen=True, slots=True)
class Discard:
    """Forget every message queued from the vehicle, and what it said (STATUSTEXT)."""


@dataclass(frozen=True, slots=True)
class DiscardReplies:
    """Forget queued MISSION_COUNT / MISSION_ITEM_INT replies to earlier requests."""


@dataclass(frozen=True, slots=True)
class SendRequestList:
    pass


@dataclass(frozen=True, slots=True)
class SendRequest:
    """MISSION_REQUEST_INT for one seq."""

    seq: int


@dataclass(frozen=True, slots=True)
class SendAck:
    result: int


Command = (
    SendCount
    | SendItem
    | ReadBack
    | Discard
    | DiscardReplies
    | SendRequestList
    | SendRequest
    | SendAck
)


# ---- outcomes ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Failed:
    """The transfer failed: ``result`` (a MAV_MISSION_RESULT name, TIMEOUT, CHANGED), why.

    ``incomplete``: the vehicle may now hold a partial mission (ArduPilot truncates its mission
    on MISSION_COUNT), so the person must not fly it.
    """

    result: str
    reason: str
    incomplete: bool = True


@dataclass(frozen=True, slots=True)
class Uploaded:
    """The vehicle holds the mission. ``resent``: messages sent again; ``restarts``: transfers
    begun again; ``acknowledged`` False when the final ACK was lost and a read-back settled it."""

    resent: int
    restarts: int
    opaque_id: int = 0
    acknowledged: bool = True
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class Downloaded:
    items: tuple[MissionItem, ...]
    opaque_id: int = 0


class Step(NamedTuple):
    """What one event asks for: ``send`` in order, then ``outcome`` when the transfer is over.

    (A named tuple rather than a dataclass: one is made for every message, and it is a pair.)
    """

    send: tuple[Command, ...] = ()
    outcome: Failed | Uploaded | Downloaded | None = None


#: the answer to an event that asks for nothing
NOTHING = Step()
