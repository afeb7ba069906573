"""Mission download, ground side: a pure state machine (vocabulary in :mod:`.mission_protocol`).

Several requests are kept in flight, as MAVProxy's ``wp list`` does (300 items in 1.2 s from
ArduPlane, against 6.0 s one request at a time; shared/reference/autopilot-sitl.md).

Download::

    IDLE       --start--------------------------> LISTING    send MISSION_REQUEST_LIST
    LISTING    --MISSION_COUNT------------------> RECEIVING  request a burst of items
    LISTING    --timeout (<= retries + 1 tries)-> LISTING    send MISSION_REQUEST_LIST again
    RECEIVING  --item---------------------------> RECEIVING  next burst once the burst is in
    RECEIVING  --burst's item_timeout_s over----> RECEIVING  next burst (what is missing again)
    RECEIVING  --nothing heard for timeout_s----> RELISTING  a new MISSION_REQUEST_LIST
    RELISTING  --MISSION_COUNT, same count------> RECEIVING  walk again from the start
    RECEIVING  --last item----------------------> DONE       send MISSION_ACK ACCEPTED twice
    any        --error ACK / no progress--------> FAILED
"""

from __future__ import annotations

import enum
import itertools
import math

from clotho_mission.mission.items import MissionItem

from .mission_protocol import (
    ACCEPTED,
    DEFAULT_TIMING,
    INVALID_SEQUENCE,
    NOTHING,
    AckReceived,
    CountReceived,
    DiscardReplies,
    Downloaded,
    DownloadEvent,
    Failed,
    ItemReceived,
    ProtocolStateError,
    SendAck,
    SendRequest,
    SendRequestList,
    Step,
    Timeout,
    TransferTiming,
    result_name,
    result_sentence,
)

#: at most this many requests walk a strictly sequential server forward over items already held
MAX_WALK = 64


class DownloadPhase(enum.Enum):
    IDLE = "not started"
    LISTING = "MISSION_REQUEST_LIST sent, waiting for MISSION_COUNT"
    RECEIVING = "a burst of item requests in flight"
    RELISTING = "the vehicle went quiet: MISSION_REQUEST_LIST sent again"
    DONE = "mission read"
    FAILED = "failed"


class DownloadProtocol:
    """Ground side of one mission download (see the module's table).

    Requests go out in bursts of ``window`` (ArduPilot answers any order; MAVSDK only its next seq,
    which the bursts follow); what does not arrive within ``item_timeout_s`` is asked for again;
    the download fails after ``retries`` x ``timeout_s`` without a new item (from ``timing``).
    """

    def __init__(
        self,
        timing: TransferTiming = DEFAULT_TIMING,
        *,
        window: int = 8,
    ) -> None:
        self.timeout_s = timing.timeout_s
        self.retries = timing.retries
        self.item_timeout_s = timing.resend_s
        self.window = max(1, window)
        self.phase = DownloadPhase.IDLE
        self.count = 0
        self.opaque_id = 0
        self.received: list[MissionItem | None] = []
        #: items received so far, of ``count`` (for progress reports)
        self.done = 0
        self._lowest = 0  # every seq below it has arrived
        self._attempts = 0  # MISSION_REQUEST_LISTs sent in this listing
        self._deadline = math.inf
        self._wanted: set[int] = set()
        self._new_items = 0  # in the current burst
        self._last_seen = -1  # seq of the latest item that arrived (duplicates included)
        self._last_heard = 0.0
        self._last_progress = 0.0

    @property
    def wake_at(self) -> float:
        """When to hand in a :class:`Timeout` if nothing arrives before."""
        return self._deadline

    def start(self, now: float) -> Step:
        if self.phase is not DownloadPhase.IDLE:
            raise ProtocolStateError(f"download already started ({self.phase.value})")
        return self._list(DownloadPhase.LISTING, now)

    def handle(self, event: DownloadEvent, now: float) -> Step:
        phase = self.phase
        if phase is DownloadPhase.RECEIVING:
            if isinstance(event, ItemReceived):
                return self._on_item(event, now)
            if isinstance(event, Timeout):
                return self._end_burst(now) if now >= self._deadline else NOTHING
        elif phase is DownloadPhase.LISTING or phase is DownloadPhase.RELISTING:
            if isinstance(event, CountReceived):
                return self._on_count(event, now)
            if isinstance(event, Timeout):
                if now < self._deadline:
                    return NOTHING
                if self._attempts > self.retries:
                    reason = f"no MISSION_COUNT after {self._attempts} requests"
                    return self._fail("TIMEOUT", reason)
                return self._list(phase, now)
        else:
            raise ProtocolStateError(f"download {phase.value}: {event!r} not allowed")
        if isinstance(event, AckReceived):
            if event.result in (ACCEPTED, INVALID_SEQUENCE):
                return NOTHING
            return self._fail(result_name(event.result), result_sentence(event.result))
        return NOTHING  # a late MISSION_COUNT while receiving, an item of an earlier burst

    def _fail(self, result: str, reason: str) -> Step:
        self.phase = DownloadPhase.FAILED
        return Step(outcome=Failed(result, reason, incomplete=False))

    def _list(self, phase: DownloadPhase, now: float) -> Step:
        self._attempts = self._attempts + 1 if phase is self.phase else 1
        self.phase = phase
        self._deadline = now + self.timeout_s
        return Step((DiscardReplies(), SendRequestList()))

    def _on_count(self, event: CountReceived, now: float) -> Step:
        self.opaque_id = event.opaque_id
        if self.phase is DownloadPhase.RELISTING:
            if event.count != self.count:
                return self._fail("CHANGED", "the vehicle's mission changed during the download")
        else:
            self.count = event.count
            self.received = [None] * event.count
            self._last_progress = now
        self._last_seen, self._last_heard = -1, now
        return self._burst(now)

    def _on_item(self, event: ItemReceived, now: float) -> Step:
        seq = event.seq
        if not 0 <= seq < self.count:
            return NOTHING
        self._last_seen, self._last_heard = seq, now
        if self.received[seq] is None:
            self.received[seq] = event.item
            self._wanted.discard(seq)
            self.done += 1
            self._new_items += 1
        return NOTHING if self._wanted else self._end_burst(now)

    def _end_burst(self, now: float) -> Step:
        if self._new_items:
            self._last_progress = now
        elif now - self._last_progress > self.timeout_s * max(1, self.retries):
            return self._fail("TIMEOUT", f"read {self.done} of {self.count} items, then nothing")
        elif now - self._last_heard > self.timeout_s:
            # no item at all for a while: the vehicle has given up this transfer (MAVSDK does so
            # silently after 2.5 s); open a new one and walk it from the start
            return self._list(DownloadPhase.RELISTING, now)
        return self._burst(now)

    def _burst(self, now: float) -> Step:
        received = self.received
        if self.done == self.count:
            # the vehicle waits for this ACK (MAVSDK blocks its transfers for 2.5 s without it):
            # sent twice, as a lost one costs more than a duplicate
            self.phase = DownloadPhase.DONE
            items = tuple(item for item in received if item is not None)
            ack = SendAck(ACCEPTED)
            return Step((ack, ack), Downloaded(items, self.opaque_id))
        self.phase = DownloadPhase.RECEIVING
        lowest = self._lowest
        while received[lowest] is not None:
            lowest += 1
        self._lowest = lowest
        # A strictly sequential server (MAVSDK) answers only its next seq or an earlier one (which
        # rewinds it); a stale duplicate request rewinds it behind what we have. Start the burst
        # where it stands, walking it forward over items we already have.
        start = min(lowest, self._last_seen + 1)
        burst = list(range(start, lowest))[:MAX_WALK]
        missing = (i for i in range(lowest, self.count) if received[i] is None)
        burst += itertools.islice(missing, self.window)
        self._wanted = {i for i in burst if received[i] is None}
        self._new_items = 0
        self._deadline = now + self.item_timeout_s
        return Step(tuple(SendRequest(seq) for seq in burst))
