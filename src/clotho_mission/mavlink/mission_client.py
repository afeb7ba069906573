"""The MAVLink mission protocol, ground side: upload, download, clear, set current, verify.

One :class:`MissionClient` per vehicle; several may share one :class:`~.link.Link`. Everything it
sends names the vehicle's system and component, and everything it reads comes from that source
only (the Link demultiplexes). The protocol follows the MAVLink mission service
(formats.md §3) and copes with the quirks of real vehicles (§4.6, autopilot-sitl.md):

* ArduPilot requests items with MISSION_REQUEST (40), MAVSDK and PX4 with MISSION_REQUEST_INT
  (51): both are answered with MISSION_ITEM_INT;
* a request for a seq lower than the highest one seen is a stale duplicate and is skipped;
  ArduPilot's MISSION_ACK INVALID_SEQUENCE (after a duplicate item) is not final;
* MISSION_ACK NO_SPACE right after a vehicle's boot ("Only 0 items are supported") is retried;
* lost datagrams: MISSION_COUNT is re-sent until the first request, the last item is re-sent once
  when the next request is slow, and the transfer restarts (a new MISSION_COUNT) when the vehicle
  has gone quiet mid-transfer; a lost final ACK is settled by reading the mission back;
* ArduPilot truncates its stored mission on MISSION_COUNT, so a failed upload says loudly that
  the vehicle now holds an incomplete mission.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from clotho_mission.errors import UploadError
from clotho_mission.mission.items import MissionItem

from .link import Link, mavlink

Progress = Callable[[int, int], None]
Clock = Callable[[], float]

MISSION_TYPE_MISSION = 0
_REQUESTS = ("MISSION_REQUEST_INT", "MISSION_REQUEST")
_MAX_RESTARTS = 2  # whole-transfer restarts after the vehicle went quiet mid-upload

#: every MAV_MISSION_RESULT as a sentence for the person at the ground station
RESULT_SENTENCES: dict[int, str] = {
    0: "the vehicle accepted the mission",
    1: "the vehicle reported a generic error (see its messages)",
    2: "the vehicle does not support a coordinate frame used by an item",
    3: "the vehicle does not support a command used by an item",
    4: "the mission has more items than the vehicle can store",
    5: "an item has an invalid parameter",
    6: "param1 of an item is invalid for its command",
    7: "param2 of an item is invalid for its command",
    8: "param3 of an item is invalid for its command",
    9: "param4 of an item is invalid for its command",
    10: "x (param5, latitude) of an item is invalid",
    11: "y (param6, longitude) of an item is invalid",
    12: "z (param7, altitude) of an item is invalid",
    13: "an item arrived out of sequence",
    14: "the vehicle refused the transfer (another transfer in progress, or not allowed now)",
    15: "the transfer was cancelled",
}

_NO_SPACE = mavlink.MAV_MISSION_NO_SPACE
_INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE
_ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
_INCOMPLETE = "now holds an incomplete mission: do not fly it; re-run upload"

#: commands whose x/y/z are a position (ArduPilot stores them as a Location: AP_Mission
#: ``stored_in_location``); for every other command the frame is meaningless to ArduPilot
POSITIONAL_COMMANDS = frozenset(
    {16, 17, 18, 19, 21, 22, 30, 31, 82, 84, 85, 92, 94, 179, 189, 191, 201}
)
#: MAV_FRAME *_INT variants and their non-INT meaning (same semantics)
_FRAME_CANON = {5: 0, 6: 3, 11: 10}
#: commands whose param4 may be NaN ("unset") and which ArduPilot may hand back as 0
_NAN_P4_COMMANDS = frozenset({16, 17, 21, 22, 84})


def result_name(result: int) -> str:
    """MAV_MISSION_RESULT name without the MAV_MISSION_ prefix (``NO_SPACE``)."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name.removeprefix("MAV_MISSION_") if entry is not None else f"RESULT_{result}"


def result_sentence(result: int) -> str:
    return RESULT_SENTENCES.get(result, f"the vehicle answered with unknown result {result}")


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
class TransferReport:
    """What an upload took: items sent, wall seconds, retries (re-sent messages), plan id.

    ``opaque_id`` is the vehicle's plan id from its MISSION_ACK, 0 when it reports none.
    ``acknowledged`` is False when the final ACK was lost and the upload was confirmed by reading
    the mission back instead. ``restarts`` counts whole-transfer restarts.
    """

    items: int
    seconds: float
    retries: int
    opaque_id: int = 0
    acknowledged: bool = True
    restarts: int = 0
    warnings: tuple[str, ...] = ()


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


class MissionClient:
    """Mission transfers with one vehicle (``target_system``/``target_component``) over a Link.

    ``timeout_s`` is how long to wait for the vehicle's next message, ``retries`` how many such
    waits in a row may pass without progress before the operation fails (MAVLink's recommended
    1.5 s and 5). ``item_timeout_s`` is the quicker re-send of the last item (and of download
    requests) on a lossy link. ``boot_retries`` / ``boot_retry_delay_s`` bound the retries of a
    NO_SPACE answer right after boot. ``autopilot`` (ardupilot | px4 | generic) selects the read-back
    rules used when a lost final ACK is settled by downloading.
    """

    def __init__(
        self,
        link: Link,
        target_system: int,
        target_component: int = 1,
        *,
        timeout_s: float = 1.5,
        retries: int = 5,
        clock: Clock = time.monotonic,
        vehicle_name: str = "",
        item_timeout_s: float = 0.25,
        download_window: int = 8,
        boot_retries: int = 3,
        boot_retry_delay_s: float = 1.0,
        autopilot: str = "generic",
        mission_type: int = MISSION_TYPE_MISSION,
    ) -> None:
        if timeout_s <= 0 or retries < 0:
            raise ValueError("timeout_s must be > 0 and retries >= 0")
        self.link = link
        self.target_system = target_system
        self.target_component = target_component
        self.timeout_s = timeout_s
        self.retries = retries
        self.item_timeout_s = min(item_timeout_s, timeout_s)
        self.download_window = max(1, download_window)
        self.boot_retries = boot_retries
        self.boot_retry_delay_s = boot_retry_delay_s
        self.autopilot = autopilot
        self.mission_type = mission_type
        self.vehicle = vehicle_name or f"system {target_system}"
        self._clock = clock
        self._statustext: list[str] = []
        #: plan id the vehicle reported with its MISSION_COUNT on the last download (0: none;
        #: pymavlink 2.4.50's common dialect does not carry the field yet, so 0 until it does)
        self.last_download_opaque_id = 0

    # ---- helpers ------------------------------------------------------------------------------

    def _recv(self, types: Sequence[str], timeout_s: float) -> Any:
        """Next message of ``types`` from our vehicle; STATUSTEXTs on the way are remembered."""
        deadline = self._clock() + timeout_s
        while True:
            msg = self.link.recv(
                (*types, "STATUSTEXT"),
                source_system=self.target_system,
                source_component=self.target_component,
                timeout_s=max(0.0, deadline - self._clock()),
            )
            if msg is None or msg.get_type() != "STATUSTEXT":
                return msg
            self._statustext.append(str(msg.text))
            del self._statustext[:-5]

    def _drain(self) -> None:
        self.link.drain(source_system=self.target_system, source_component=self.target_component)
        self._statustext.clear()

    def _vehicle_says(self) -> str:
        return f'; the vehicle said "{self._statustext[-1]}"' if self._statustext else ""

    def _wait(self, seconds: float) -> None:
        """Let time pass on our clock while the link keeps reading (used before a retry)."""
        end = self._clock() + seconds
        while (left := end - self._clock()) > 0:
            self.link.wait_activity(min(left, 0.1))

    def _ack_ours(self, msg: Any) -> bool:
        return int(getattr(msg, "mission_type", 0)) == self.mission_type

    # ---- upload -------------------------------------------------------------------------------

    def upload(
        self, items: Sequence[MissionItem], progress: Progress | None = None
    ) -> TransferReport:
        """Send a mission; returns when the vehicle has acknowledged it (MISSION_ACK ACCEPTED).

        ``items[i].seq`` must be ``i``. An empty mission is sent as MISSION_CLEAR_ALL (MAVSDK wedges
        on MISSION_COUNT 0). ``progress(sent, total)`` is called as items go out.
        Raises UploadError naming the vehicle and the reason.
        """
        items = tuple(items)
        for i, item in enumerate(items):
            if item.seq != i:
                raise ValueError(f"{self.vehicle}: item {i} has seq {item.seq}; expected {i}")
        start = self._clock()
        if not items:
            self.clear()
            return TransferReport(items=0, seconds=self._clock() - start, retries=0)
        n = len(items)
        ts, tc = self.target_system, self.target_component
        self._drain()
        self.link.send_mission_count(ts, tc, n, self.mission_type)
        retries = 0
        restarts = 0
        boot_retries = 0
        warnings: list[str] = []
        highest = -1  # highest seq requested (and answered) in this transfer
        restart_pending = False
        quiet = 0  # consecutive timeouts without progress
        deadline = self._clock() + self.timeout_s
        quick_resend_at: float | None = None
        reported = 0

        def fail(result: str, why: str, incomplete: bool = True) -> UploadError:
            msg = why + self._vehicle_says()
            if incomplete:
                msg += f"; {self.vehicle} {_INCOMPLETE}"
            return UploadError(self.vehicle, result, "upload", msg)

        while True:
            now = self._clock()
            wake = deadline if quick_resend_at is None else min(deadline, quick_resend_at)
            msg = self._recv((*_REQUESTS, "MISSION_ACK"), max(0.0, wake - now))
            now = self._clock()
            if msg is None:
                if quick_resend_at is not None and now >= quick_resend_at:
                    # the item (or the next request) may have been lost: one quick re-send
                    quick_resend_at = None
                    if now < deadline and highest >= 0:
                        self.link.send_mission_item_int(ts, tc, items[highest])
                        retries += 1
                        continue
                if now < deadline:
                    continue
                quiet += 1
                if quiet > self.retries:
                    if highest < 0:
                        raise fail(
                            "TIMEOUT",
                            f"no item request after {quiet} x {self.timeout_s:g} s "
                            "(is the vehicle connected, and is its system id right?)",
                        )
                    raise fail(
                        "TIMEOUT",
                        f"the vehicle stopped answering after requesting item {highest} of {n}",
                    )
                retries += 1
                deadline = now + self.timeout_s
                if highest < 0 or restart_pending:
                    self.link.send_mission_count(ts, tc, n, self.mission_type)
                elif highest == n - 1:
                    # every item went out: the final ACK may have been lost. Settle it by
                    # reading the mission back rather than by a full restart.
                    confirmed = self._confirm_by_download(items)
                    if confirmed:
                        return TransferReport(
                            items=n,
                            seconds=self._clock() - start,
                            retries=retries,
                            acknowledged=False,
                            restarts=restarts,
                            warnings=(*warnings, "final MISSION_ACK lost; confirmed by read-back"),
                        )
                    deadline = self._clock() + self.timeout_s
                    restart_pending, restarts = True, restarts + 1
                    self.link.send_mission_count(ts, tc, n, self.mission_type)
                elif quiet == 1:
                    self.link.send_mission_item_int(ts, tc, items[highest])
                else:
                    # the vehicle has given up on this transfer (MAVSDK does so silently): restart
                    if restarts >= _MAX_RESTARTS:
                        raise fail(
                            "TIMEOUT",
                            f"the vehicle stopped requesting at item {highest} of {n}, "
                            f"{restarts} restarts",
                        )
                    restarts += 1
                    restart_pending, quick_resend_at = True, None
                    self.link.send_mission_count(ts, tc, n, self.mission_type)
                continue

            mtype = msg.get_type()
            if not self._ack_ours(msg):
                continue  # fence / rally traffic is not ours
            if mtype == "MISSION_ACK":
                result = int(msg.type)
                if result == _ACCEPTED:
                    if highest == n - 1 and not restart_pending:
                        return TransferReport(
                            items=n,
                            seconds=self._clock() - start,
                            retries=retries,
                            opaque_id=int(getattr(msg, "opaque_id", 0) or 0),
                            restarts=restarts,
                            warnings=tuple(warnings),
                        )
                    continue  # a stale or duplicated ACK from an earlier transfer
                if result == _INVALID_SEQUENCE:
                    # ArduPilot after a duplicate item: not final while requests keep coming
                    warnings.append(f"vehicle reported INVALID_SEQUENCE after item {highest}")
                    continue
                if result == _NO_SPACE and highest < 0 and boot_retries < self.boot_retries:
                    # ArduPilot refuses uploads right after boot ("Only 0 items are supported")
                    boot_retries += 1
                    retries += 1
                    self._wait(self.boot_retry_delay_s)
                    self._drain()
                    self.link.send_mission_count(ts, tc, n, self.mission_type)
                    deadline = self._clock() + self.timeout_s
                    continue
                raise fail(
                    result_name(result),
                    f"{result_sentence(result)} (after item {highest} of {n})",
                    incomplete=highest >= 0
                    or result not in (_NO_SPACE, mavlink.MAV_MISSION_DENIED),
                )

            seq = int(msg.seq)
            if restart_pending:
                if seq == 0:
                    highest = -1  # the vehicle took the new MISSION_COUNT: a fresh transfer
                elif seq < highest:
                    continue  # a late request of the abandoned transfer
                # else the old transfer is alive after all (MAVSDK ignores a second COUNT
                # while it receives): carry on with it
                restart_pending = False
            if seq >= n or seq < highest:
                continue  # beyond the mission, or a stale duplicate: answering twice confuses ArduPilot
            self.link.send_mission_item_int(ts, tc, items[seq])
            if seq == highest:
                retries += 1  # the vehicle re-requested: our item was lost or late
            highest = seq
            quiet = 0
            deadline = now + self.timeout_s
            quick_resend_at = now + self.item_timeout_s
            if progress is not None and seq + 1 > reported:
                reported = seq + 1
                progress(reported, n)

    def _confirm_by_download(self, items: Sequence[MissionItem]) -> bool:
        try:
            received = self.download()
        except UploadError:
            return False
        return not verify_mission(items, received, self.autopilot)

    # ---- download -----------------------------------------------------------------------------

    def download(self, progress: Progress | None = None) -> tuple[MissionItem, ...]:
        """Read the vehicle's stored mission (MISSION_REQUEST_LIST, then MISSION_REQUEST_INT).

        Requests go out in bursts of ``download_window`` (ArduPilot answers any order; MAVSDK only
        its next seq, which the bursts follow); what does not arrive within ``item_timeout_s`` is
        asked for again; fails after ``retries`` x ``timeout_s`` without progress.
        """
        ts, tc = self.target_system, self.target_component
        self._drain()

        def fail(result: str, why: str) -> UploadError:
            return UploadError(self.vehicle, result, "download", why + self._vehicle_says())

        count = self._request_count(fail)
        received: list[MissionItem | None] = [None] * count
        done = 0
        last_seen = -1  # seq of the latest item that arrived (duplicates included)
        last_progress = last_heard = self._clock()
        while done < count:
            lowest = received.index(None)
            # A strictly sequential server (MAVSDK) answers only its next seq or an earlier one
            # (which rewinds it); a stale duplicate request rewinds it behind what we have. Start
            # the burst where it stands, walking it forward over items we already have.
            start = min(lowest, last_seen + 1)
            burst = list(range(start, lowest))[:64]
            burst += [i for i in range(lowest, count) if received[i] is None][
                : self.download_window
            ]
            for seq in burst:
                self.link.send_mission_request_int(ts, tc, seq, self.mission_type)
            wanted = {i for i in burst if received[i] is None}
            burst_deadline = self._clock() + self.item_timeout_s
            new_items = 0
            while wanted and (left := burst_deadline - self._clock()) > 0:
                msg = self._recv(("MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"), left)
                if msg is None:
                    break
                if not self._ack_ours(msg):
                    continue
                if msg.get_type() == "MISSION_ACK":
                    if int(msg.type) in (_ACCEPTED, _INVALID_SEQUENCE):
                        continue
                    raise fail(result_name(int(msg.type)), result_sentence(int(msg.type)))
                seq = int(msg.seq)
                if not 0 <= seq < count:
                    continue
                last_seen, last_heard = seq, self._clock()
                if received[seq] is None:
                    received[seq] = item_from_message(msg)
                    wanted.discard(seq)
                    done += 1
                    new_items += 1
                    if progress is not None:
                        progress(done, count)
            now = self._clock()
            if new_items:
                last_progress = now
            elif now - last_progress > self.timeout_s * max(1, self.retries):
                raise fail("TIMEOUT", f"read {done} of {count} items, then nothing")
            elif now - last_heard > self.timeout_s:
                # no item at all for a while: the vehicle has given up this transfer (MAVSDK
                # does so silently after 2.5 s); open a new one and walk it from the start
                if self._request_count(fail) != count:
                    raise fail("CHANGED", "the vehicle's mission changed during the download")
                last_seen, last_heard = -1, self._clock()
        # the vehicle waits for this ACK (MAVSDK blocks its transfers for 2.5 s without it):
        # sent twice, as a lost one costs more than a duplicate
        for _ in range(2):
            self.link.send_mission_ack(ts, tc, _ACCEPTED, self.mission_type)
        return tuple(item for item in received if item is not None)

    def _request_count(self, fail: Callable[[str, str], UploadError]) -> int:
        """MISSION_REQUEST_LIST until MISSION_COUNT arrives; returns the count."""
        ts, tc = self.target_system, self.target_component
        for _attempt in range(self.retries + 1):
            self.link.drain(
                source_system=ts, source_component=tc, types=("MISSION_COUNT", "MISSION_ITEM_INT")
            )
            self.link.send_mission_request_list(ts, tc, self.mission_type)
            deadline = self._clock() + self.timeout_s
            while (left := deadline - self._clock()) > 0:
                msg = self._recv(("MISSION_COUNT", "MISSION_ACK"), left)
                if msg is None:
                    break
                if not self._ack_ours(msg):
                    continue
                if msg.get_type() == "MISSION_COUNT":
                    self.last_download_opaque_id = int(getattr(msg, "opaque_id", 0) or 0)
                    return int(msg.count)
                if int(msg.type) not in (_ACCEPTED, _INVALID_SEQUENCE):
                    raise fail(result_name(int(msg.type)), result_sentence(int(msg.type)))
        raise fail("TIMEOUT", f"no MISSION_COUNT after {self.retries + 1} requests")

    # ---- clear and set current ------------------------------------------------------------------

    def clear(self) -> None:
        """Delete the vehicle's mission (MISSION_CLEAR_ALL, acknowledged)."""
        ts, tc = self.target_system, self.target_component
        self._drain()
        for _attempt in range(self.retries + 1):
            self.link.send_mission_clear_all(ts, tc, self.mission_type)
            msg = self._recv(("MISSION_ACK",), self.timeout_s)
            if msg is None or not self._ack_ours(msg):
                continue
            if int(msg.type) == _ACCEPTED:
                return
            raise UploadError(
                self.vehicle,
                result_name(int(msg.type)),
                "clear",
                result_sentence(int(msg.type)) + self._vehicle_says(),
            )
        raise UploadError(self.vehicle, "TIMEOUT", "clear", "no MISSION_ACK for MISSION_CLEAR_ALL")

    def set_current(self, seq: int) -> None:
        """Make ``seq`` the current mission item (MAV_CMD_DO_SET_MISSION_CURRENT, acknowledged).

        Falls back to the older MISSION_SET_CURRENT message, confirmed by MISSION_CURRENT, when the
        vehicle answers the command UNSUPPORTED or not at all.
        """
        ts, tc = self.target_system, self.target_component
        command = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
        self._drain()
        # One try of the command (ArduPilot and PX4 answer it at once); a vehicle that ignores it
        # (MAVSDK) or says UNSUPPORTED gets the older message instead, so a fleet release is not
        # held up for several timeouts.
        self.link.send_command_long(ts, tc, command, (float(seq),))
        deadline = self._clock() + self.timeout_s
        while (left := deadline - self._clock()) > 0:
            msg = self._recv(("COMMAND_ACK", "MISSION_CURRENT"), left)
            if msg is None:
                break
            if msg.get_type() == "MISSION_CURRENT":
                if int(msg.seq) == seq:
                    return
                continue
            if int(msg.command) != command:
                continue
            result = int(msg.result)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                return
            if result == mavlink.MAV_RESULT_UNSUPPORTED:
                break
            if result == mavlink.MAV_RESULT_IN_PROGRESS:
                continue
            entry = mavlink.enums["MAV_RESULT"].get(result)
            name = entry.name.removeprefix("MAV_RESULT_") if entry else str(result)
            raise UploadError(
                self.vehicle,
                name,
                "set_current",
                f"the vehicle refused to make item {seq} current" + self._vehicle_says(),
            )
        for _attempt in range(self.retries + 1):
            self.link.send_mission_set_current(ts, tc, seq)
            deadline = self._clock() + self.timeout_s
            while (left := deadline - self._clock()) > 0:
                msg = self._recv(("MISSION_CURRENT",), left)
                if msg is None:
                    break
                if int(msg.seq) == seq:
                    return
        raise UploadError(
            self.vehicle,
            "TIMEOUT",
            "set_current",
            f"the vehicle did not confirm item {seq} as current" + self._vehicle_says(),
        )

    # ---- verification -------------------------------------------------------------------------

    verify = staticmethod(verify_mission)

    def upload_verified(
        self, items: Sequence[MissionItem], progress: Progress | None = None
    ) -> TransferReport:
        """Upload, read back and compare (rules of ``self.autopilot``); only then return.

        Raises UploadError(result "MISMATCH", operation "verify") listing the first differences.
        """
        report = self.upload(items, progress)
        try:
            received = self.download()
        except UploadError as exc:
            raise UploadError(
                self.vehicle,
                exc.result,
                "verify",
                f"uploaded, but could not read the mission back ({exc}); "
                f"treat it as unverified: {self.vehicle} may hold an incomplete mission: "
                "do not fly it; re-run upload",
            ) from exc
        diffs = verify_mission(items, received, self.autopilot)
        if report.opaque_id and self.last_download_opaque_id not in (0, report.opaque_id):
            diffs.append(
                Difference(None, "plan id", report.opaque_id, self.last_download_opaque_id)
            )
        if diffs:
            shown = "; ".join(str(d) for d in diffs[:5])
            more = f" (and {len(diffs) - 5} more)" if len(diffs) > 5 else ""
            raise UploadError(
                self.vehicle,
                "MISMATCH",
                "verify",
                f"read-back differs: {shown}{more}; {self.vehicle} {_INCOMPLETE}",
            )
        return report
