"""The MAVLink mission protocol, ground side: upload, download, clear, set current, verify.

One :class:`MissionClient` per vehicle; several may share one :class:`~.link.Link`. Everything it
sends names the vehicle's system and component, and everything it reads comes from that source
only (the Link demultiplexes). The client is the thin driver of two pure state machines,
:class:`~.mission_upload.UploadProtocol` and :class:`~.mission_download.DownloadProtocol`: it turns
the vehicle's messages and the passing of time into their events, and carries out what they ask
(send, forget queued messages, read back, report progress). The protocol and the quirks of real
vehicles it copes with (ArduPilot's legacy MISSION_REQUEST, duplicate requests, INVALID_SEQUENCE,
NO_SPACE after boot, MAVSDK's silent give-up, lost datagrams and a lost final ACK) are described
there, after the MAVLink mission service (shared/reference/formats.md §3, §4.6) and
shared/reference/autopilot-sitl.md.

ArduPilot truncates its stored mission on MISSION_COUNT, so a failed upload says loudly that the
vehicle now holds an incomplete mission.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from clotho_mission.errors import UploadError
from clotho_mission.mission.items import MissionItem

from .link import Link, mavlink
from .mission_download import DownloadProtocol
from .mission_protocol import (
    ACCEPTED,
    NOTHING,
    RESULT_SENTENCES,
    AckReceived,
    CountReceived,
    Discard,
    DiscardReplies,
    Downloaded,
    Failed,
    ItemReceived,
    ItemRequested,
    ReadBack,
    ReadBackResult,
    SendAck,
    SendCount,
    SendItem,
    SendRequest,
    SendRequestList,
    Step,
    Timeout,
    TransferTiming,
    Uploaded,
    result_name,
    result_sentence,
)
from .mission_upload import UploadProtocol
from .readback import (
    POSITIONAL_COMMANDS,
    Difference,
    as_transmitted,
    item_from_message,
    verify_mission,
)

__all__ = [
    "POSITIONAL_COMMANDS",
    "RESULT_SENTENCES",
    "Difference",
    "MissionClient",
    "TransferReport",
    "as_transmitted",
    "item_from_message",
    "result_name",
    "result_sentence",
    "verify_mission",
]

ProgressCallback = Callable[[int, int], None]
Clock = Callable[[], float]

MISSION_TYPE_MISSION: int = mavlink.MAV_MISSION_TYPE_MISSION
#: what each operation reads; STATUSTEXT always, to quote the vehicle's words in an error
_UPLOAD_TYPES = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "STATUSTEXT")
_DOWNLOAD_TYPES = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK", "STATUSTEXT")
_CLEAR_TYPES = ("MISSION_ACK", "STATUSTEXT")
_SET_CURRENT_TYPES = ("COMMAND_ACK", "MISSION_CURRENT", "STATUSTEXT")
_CURRENT_TYPES = ("MISSION_CURRENT", "STATUSTEXT")
_TIMEOUT = Timeout()
_INCOMPLETE = "now holds an incomplete mission: do not fly it; re-run upload"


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
        self.link = link
        self.target_system = target_system
        self.target_component = target_component
        self.timing = TransferTiming(
            timeout_s, retries, item_timeout_s, boot_retries, boot_retry_delay_s
        )
        self.download_window = max(1, download_window)
        self.autopilot = autopilot
        self.mission_type = mission_type
        self.vehicle = vehicle_name or f"system {target_system}"
        self._clock = clock
        self._statustext: list[str] = []
        #: plan id the vehicle reported with its MISSION_COUNT on the last download (0: none;
        #: pymavlink 2.4.50's common dialect does not carry the field yet, so 0 until it does)
        self.last_download_opaque_id = 0

    # ---- helpers ------------------------------------------------------------------------------

    def _recv(self, types: tuple[str, ...], timeout_s: float) -> Any:
        """Next message of ``types`` (one of the tuples above, STATUSTEXT among them) from our
        vehicle, within ``timeout_s``; STATUSTEXTs on the way are remembered."""
        return self._recv_until(types, self._clock() + timeout_s)

    def _recv_until(self, types: tuple[str, ...], deadline: float) -> Any:
        """:meth:`_recv` until ``deadline`` on our clock."""
        while True:
            msg = self.link.recv(
                types,
                source_system=self.target_system,
                source_component=self.target_component,
                timeout_s=deadline - self._clock(),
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

    def _ack_ours(self, msg: Any) -> bool:
        return int(getattr(msg, "mission_type", 0)) == self.mission_type

    # ---- upload -------------------------------------------------------------------------------

    def upload(
        self, items: Sequence[MissionItem], progress: ProgressCallback | None = None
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
        machine = UploadProtocol(len(items), self.timing)
        self._drain()
        step = machine.start(self._clock())
        reported = 0
        while True:
            if step.send:
                step = self._carry_out_upload(machine, step, items)
            if progress is not None and machine.items_sent > reported:
                reported = machine.items_sent
                progress(reported, len(items))
            outcome = step.outcome
            if outcome is not None:
                if isinstance(outcome, Failed):
                    raise self._error(outcome, "upload")
                assert isinstance(outcome, Uploaded)
                return TransferReport(
                    items=len(items),
                    seconds=self._clock() - start,
                    retries=outcome.resent,
                    opaque_id=outcome.opaque_id,
                    acknowledged=outcome.acknowledged,
                    restarts=outcome.restarts,
                    warnings=outcome.warnings,
                )
            msg = self._recv_until(_UPLOAD_TYPES, machine.wake_at)
            now = self._clock()
            if msg is None:
                step = machine.handle(_TIMEOUT, now)
            elif self._ack_ours(msg):
                if msg.get_type() == "MISSION_ACK":
                    event = AckReceived(int(msg.type), int(getattr(msg, "opaque_id", 0) or 0))
                    step = machine.handle(event, now)
                else:
                    step = machine.handle(ItemRequested(int(msg.seq)), now)
            else:
                step = NOTHING  # fence / rally traffic is not ours

    def _carry_out_upload(
        self, machine: UploadProtocol, step: Step, items: tuple[MissionItem, ...]
    ) -> Step:
        """Do what the machine asked (a read-back hands its result straight back); the last step."""
        ts, tc = self.target_system, self.target_component
        while True:
            then: Step | None = None
            for command in step.send:
                if isinstance(command, SendItem):
                    self.link.send_mission_item_int(ts, tc, items[command.seq])
                elif isinstance(command, SendCount):
                    self.link.send_mission_count(ts, tc, command.count, self.mission_type)
                elif isinstance(command, Discard):
                    self._drain()
                elif isinstance(command, ReadBack):
                    then = machine.handle(
                        ReadBackResult(self._confirm_by_download(items)), self._clock()
                    )
            if then is None:
                return step
            step = then

    def _confirm_by_download(self, items: Sequence[MissionItem]) -> bool:
        try:
            received = self.download()
        except UploadError:
            return False
        return not verify_mission(items, received, self.autopilot)

    # ---- download -----------------------------------------------------------------------------

    def download(self, progress: ProgressCallback | None = None) -> tuple[MissionItem, ...]:
        """Read the vehicle's stored mission (MISSION_REQUEST_LIST, then MISSION_REQUEST_INT).

        Requests go out in bursts of ``download_window`` (ArduPilot answers any order; MAVSDK only
        its next seq, which the bursts follow); what does not arrive within ``item_timeout_s`` is
        asked for again; fails after ``retries`` x ``timeout_s`` without progress.
        """
        machine = DownloadProtocol(self.timing, window=self.download_window)
        self._drain()
        step = machine.start(self._clock())
        reported = 0
        while True:
            if step.send:
                self._carry_out_download(step)
            if progress is not None and machine.done > reported:
                reported = machine.done
                progress(reported, machine.count)
            outcome = step.outcome
            if outcome is not None:
                if isinstance(outcome, Failed):
                    raise self._error(outcome, "download")
                assert isinstance(outcome, Downloaded)
                self.last_download_opaque_id = outcome.opaque_id
                return outcome.items
            msg = self._recv_until(_DOWNLOAD_TYPES, machine.wake_at)
            now = self._clock()
            if msg is None:
                step = machine.handle(_TIMEOUT, now)
            elif self._ack_ours(msg):
                mtype = msg.get_type()
                if mtype == "MISSION_ITEM_INT" or mtype == "MISSION_ITEM":
                    event = ItemReceived(int(msg.seq), item_from_message(msg))
                    step = machine.handle(event, now)
                elif mtype == "MISSION_COUNT":
                    opaque_id = int(getattr(msg, "opaque_id", 0) or 0)
                    step = machine.handle(CountReceived(int(msg.count), opaque_id), now)
                else:
                    step = machine.handle(AckReceived(int(msg.type)), now)
            else:
                step = NOTHING

    def _carry_out_download(self, step: Step) -> None:
        ts, tc = self.target_system, self.target_component
        for command in step.send:
            if isinstance(command, SendRequest):
                self.link.send_mission_request_int(ts, tc, command.seq, self.mission_type)
            elif isinstance(command, SendAck):
                self.link.send_mission_ack(ts, tc, command.result, self.mission_type)
            elif isinstance(command, SendRequestList):
                self.link.send_mission_request_list(ts, tc, self.mission_type)
            elif isinstance(command, DiscardReplies):
                self.link.drain(
                    source_system=ts,
                    source_component=tc,
                    types=("MISSION_COUNT", "MISSION_ITEM_INT"),
                )

    def _error(self, failed: Failed, operation: str) -> UploadError:
        message = failed.reason + self._vehicle_says()
        if failed.incomplete:
            message += f"; {self.vehicle} {_INCOMPLETE}"
        return UploadError(self.vehicle, failed.result, operation, message)

    # ---- clear and set current ------------------------------------------------------------------

    def clear(self) -> None:
        """Delete the vehicle's mission (MISSION_CLEAR_ALL, acknowledged)."""
        ts, tc = self.target_system, self.target_component
        self._drain()
        for _attempt in range(self.timing.retries + 1):
            self.link.send_mission_clear_all(ts, tc, self.mission_type)
            msg = self._recv(_CLEAR_TYPES, self.timing.timeout_s)
            if msg is None or not self._ack_ours(msg):
                continue
            if int(msg.type) == ACCEPTED:
                return
            raise UploadError(
                self.vehicle,
                result_name(int(msg.type)),
                "clear",
                result_sentence(int(msg.type)) + self._vehicle_says(),
            )
        raise UploadError(self.vehicle, "TIMEOUT", "clear", "no MISSION_ACK for MISSION_CLEAR_ALL")

    def set_current(self, seq: int, reported_seq: int | None = None) -> None:
        """Make ``seq`` the current mission item (MAV_CMD_DO_SET_MISSION_CURRENT, acknowledged).

        Falls back to the older MISSION_SET_CURRENT message, confirmed by MISSION_CURRENT, when the
        vehicle answers the command UNSUPPORTED or not at all. ``reported_seq``: the item that
        MISSION_CURRENT shows afterwards when it is not ``seq`` (a DO item: ArduPilot runs it and
        reports the NAV item after it).
        """
        shown = {seq} if reported_seq is None else {seq, reported_seq}
        ts, tc = self.target_system, self.target_component
        command = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
        self._drain()
        # One try of the command (ArduPilot and PX4 answer it at once); a vehicle that ignores it
        # (MAVSDK) or says UNSUPPORTED gets the older message instead, so a fleet release is not
        # held up for several timeouts.
        self.link.send_command_long(ts, tc, command, (float(seq),))
        deadline = self._clock() + self.timing.timeout_s
        while (left := deadline - self._clock()) > 0:
            msg = self._recv(_SET_CURRENT_TYPES, left)
            if msg is None:
                break
            if msg.get_type() == "MISSION_CURRENT":
                if int(msg.seq) in shown:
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
        for _attempt in range(self.timing.retries + 1):
            self.link.send_mission_set_current(ts, tc, seq)
            deadline = self._clock() + self.timing.timeout_s
            while (left := deadline - self._clock()) > 0:
                msg = self._recv(_CURRENT_TYPES, left)
                if msg is None:
                    break
                if int(msg.seq) in shown:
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
        self, items: Sequence[MissionItem], progress: ProgressCallback | None = None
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
