"""Mission upload, ground side: a pure state machine (vocabulary in :mod:`.mission_protocol`).

ArduPilot's and MAVSDK's quirks (shared/reference/autopilot-sitl.md) are transitions here: legacy
MISSION_REQUEST answered like MISSION_REQUEST_INT, stale duplicate requests skipped,
INVALID_SEQUENCE not final, NO_SPACE right after boot retried, a silent give-up restarted, a lost
final ACK settled by a read-back.

Upload (``n`` items)::

    IDLE         --start-------------------------> COUNTING      send MISSION_COUNT
    COUNTING     --request 0..n-1----------------> SENDING       send that item
    COUNTING     --timeout (quiet <= retries)----> COUNTING      send MISSION_COUNT again
    COUNTING     --ACK NO_SPACE (boot retries)---> BOOT_BACKOFF  wait boot_retry_delay_s
    BOOT_BACKOFF --timeout at the end of the wait> COUNTING      forget what came; MISSION_COUNT
    SENDING      --request >= highest seen-------> SENDING       send that item
    SENDING      --request < highest seen--------> SENDING       nothing (a stale duplicate)
    SENDING      --item_timeout_s, no request----> SENDING       send the last item once more
    SENDING      --timeout, all items sent-------> CONFIRMING    read the mission back
    SENDING      --timeout, 2nd in a row---------> RESTARTING    send MISSION_COUNT (<= 2 times)
    CONFIRMING   --read-back matches-------------> DONE          (acknowledged=False)
    CONFIRMING   --read-back differs-------------> RESTARTING    send MISSION_COUNT
    RESTARTING   --request 0 / >= highest seen---> SENDING       a fresh transfer / the old one lives
    SENDING      --ACK ACCEPTED, all items sent--> DONE
    any          --ACK INVALID_SEQUENCE----------> same          a warning (ArduPilot: not final)
    any          --other error ACK---------------> FAILED
    any          --timeout, quiet > retries------> FAILED        TIMEOUT
"""

from __future__ import annotations

import enum
import math

from .mission_protocol import (
    ACCEPTED,
    DEFAULT_TIMING,
    DENIED,
    INVALID_SEQUENCE,
    NO_SPACE,
    NOTHING,
    AckReceived,
    Discard,
    Failed,
    ItemRequested,
    ProtocolStateError,
    ReadBack,
    ReadBackResult,
    SendCount,
    SendItem,
    Step,
    Timeout,
    TransferTiming,
    Uploaded,
    UploadEvent,
    result_name,
    result_sentence,
)

#: whole-transfer restarts after the vehicle went quiet mid-upload
MAX_RESTARTS = 2


class UploadPhase(enum.Enum):
    IDLE = "not started"
    COUNTING = "MISSION_COUNT sent, no item requested yet"
    SENDING = "answering item requests"
    BOOT_BACKOFF = "NO_SPACE right after boot: waiting before the next MISSION_COUNT"
    CONFIRMING = "every item sent, final ACK missing: reading the mission back"
    RESTARTING = "the vehicle went quiet mid-transfer: MISSION_COUNT sent again"
    DONE = "the vehicle holds the mission"
    FAILED = "failed"


#: the phases that take the vehicle's messages and timeouts (CONFIRMING takes a read-back result)
#: (a tuple: membership is by identity, cheaper than hashing an enum for every message)
_LISTENING = (
    UploadPhase.SENDING,
    UploadPhase.COUNTING,
    UploadPhase.RESTARTING,
    UploadPhase.BOOT_BACKOFF,
)


class UploadProtocol:
    """Ground side of one mission upload of ``count`` items (see the module's table), with the
    waits and retries of ``timing``, and at most ``max_restarts`` whole-transfer restarts."""

    def __init__(
        self,
        count: int,
        timing: TransferTiming = DEFAULT_TIMING,
        *,
        max_restarts: int = MAX_RESTARTS,
    ) -> None:
        if count < 1:
            raise ValueError("an upload has at least one item (an empty mission is a clear)")
        self.count = count
        self.timeout_s = timing.timeout_s
        self.retries = timing.retries
        self.item_timeout_s = timing.resend_s
        self.boot_retries = timing.boot_retries
        self.boot_retry_delay_s = timing.boot_retry_delay_s
        self.max_restarts = max_restarts
        self.phase = UploadPhase.IDLE
        self.highest = -1  # highest seq requested (and answered) in this transfer
        self.quiet = 0  # timeouts in a row without progress
        self.resent = 0
        self.restarts = 0
        self.boot_retries_used = 0
        #: items 0 .. items_sent - 1 have gone out at least once (for progress reports)
        self.items_sent = 0
        self.warnings: list[str] = []
        self._deadline = math.inf
        self._quick_resend_at: float | None = None
        self._resume_at = math.inf

    @property
    def wake_at(self) -> float:
        """When to hand in a :class:`Timeout` if nothing arrives before."""
        if self.phase is UploadPhase.BOOT_BACKOFF:
            return self._resume_at
        if self._quick_resend_at is None:
            return self._deadline
        return min(self._deadline, self._quick_resend_at)

    def start(self, now: float) -> Step:
        if self.phase is not UploadPhase.IDLE:
            raise ProtocolStateError(f"upload already started ({self.phase.value})")
        self.phase = UploadPhase.COUNTING
        self._deadline = now + self.timeout_s
        return Step((SendCount(self.count),))

    def handle(self, event: UploadEvent, now: float) -> Step:
        phase = self.phase
        if phase in _LISTENING:
            if isinstance(event, ItemRequested):
                return self._on_request(event.seq, now)
            if isinstance(event, AckReceived):
                return self._on_ack(event, now)
            if isinstance(event, Timeout):
                return self._on_timeout(now)
        elif phase is UploadPhase.CONFIRMING and isinstance(event, ReadBackResult):
            return self._on_read_back(event.matches, now)
        raise ProtocolStateError(f"upload {phase.value}: {event!r} not allowed")

    def _fail(self, result: str, reason: str, incomplete: bool = True) -> Step:
        self.phase = UploadPhase.FAILED
        return Step(outcome=Failed(result, reason, incomplete))

    def _done(self, opaque_id: int = 0, acknowledged: bool = True) -> Step:
        self.phase = UploadPhase.DONE
        outcome = Uploaded(
            self.resent, self.restarts, opaque_id, acknowledged, tuple(self.warnings)
        )
        return Step(outcome=outcome)

    def _on_request(self, seq: int, now: float) -> Step:
        phase = self.phase
        if phase is UploadPhase.BOOT_BACKOFF:
            return NOTHING  # a late request of the refused transfer
        if phase is UploadPhase.RESTARTING:
            if seq == 0:
                self.highest = -1  # the vehicle took the new MISSION_COUNT: a fresh transfer
            elif seq < self.highest:
                return NOTHING  # a late request of the abandoned transfer
            # else the old transfer is alive after all (MAVSDK ignores a second COUNT while it
            # receives): carry on with it
            self.phase = UploadPhase.SENDING
        if seq >= self.count or seq < self.highest:
            return NOTHING  # beyond the mission, or stale: answering twice confuses ArduPilot
        if seq == self.highest:
            self.resent += 1  # the vehicle re-requested: our item was lost or late
        self.phase = UploadPhase.SENDING
        self.highest = seq
        self.quiet = 0
        self._deadline = now + self.timeout_s
        self._quick_resend_at = now + self.item_timeout_s
        if seq >= self.items_sent:
            self.items_sent = seq + 1
        return Step((SendItem(seq),))

    def _on_ack(self, ack: AckReceived, now: float) -> Step:
        if self.phase is UploadPhase.BOOT_BACKOFF:
            return NOTHING
        result = ack.result
        if result == ACCEPTED:
            if self.phase is UploadPhase.SENDING and self.highest == self.count - 1:
                return self._done(ack.opaque_id)
            return NOTHING  # a stale or duplicated ACK from an earlier transfer
        if result == INVALID_SEQUENCE:
            # ArduPilot after a duplicate item: not final while requests keep coming
            self.warnings.append(f"vehicle reported INVALID_SEQUENCE after item {self.highest}")
            return NOTHING
        if result == NO_SPACE and self.highest < 0 and self.boot_retries_used < self.boot_retries:
            # ArduPilot refuses uploads right after boot ("Only 0 items are supported")
            self.boot_retries_used += 1
            self.resent += 1
            self.phase = UploadPhase.BOOT_BACKOFF
            self._resume_at = now + self.boot_retry_delay_s
            return NOTHING
        return self._fail(
            result_name(result),
            f"{result_sentence(result)} (after item {self.highest} of {self.count})",
            incomplete=self.highest >= 0 or result not in (NO_SPACE, DENIED),
        )

    def _on_timeout(self, now: float) -> Step:
        if self.phase is UploadPhase.BOOT_BACKOFF:
            if now < self._resume_at:
                return NOTHING
            self.phase = UploadPhase.COUNTING
            self._deadline = now + self.timeout_s
            return Step((Discard(), SendCount(self.count)))
        if self._quick_resend_at is not None and now >= self._quick_resend_at:
            # the item (or the next request) may have been lost: one quick re-send
            self._quick_resend_at = None
            if now < self._deadline and self.highest >= 0:
                self.resent += 1
                return Step((SendItem(self.highest),))
        if now < self._deadline:
            return NOTHING
        self.quiet += 1
        n = self.count
        if self.quiet > self.retries:
            if self.highest < 0:
                return self._fail(
                    "TIMEOUT",
                    f"no item request after {self.quiet} x {self.timeout_s:g} s "
                    "(is the vehicle connected, and is its system id right?)",
                )
            return self._fail(
                "TIMEOUT",
                f"the vehicle stopped answering after requesting item {self.highest} of {n}",
            )
        self.resent += 1
        self._deadline = now + self.timeout_s
        if self.phase is not UploadPhase.SENDING:  # COUNTING or RESTARTING
            return Step((SendCount(n),))
        if self.highest == n - 1:
            # every item went out: the final ACK may have been lost. Settle it by reading the
            # mission back rather than by a full restart.
            self.phase = UploadPhase.CONFIRMING
            return Step((ReadBack(),))
        if self.quiet == 1:
            return Step((SendItem(self.highest),))
        # the vehicle has given up on this transfer (MAVSDK does so silently): restart
        if self.restarts >= self.max_restarts:
            return self._fail(
                "TIMEOUT",
                f"the vehicle stopped requesting at item {self.highest} of {n}, "
                f"{self.restarts} restarts",
            )
        self.restarts += 1
        self.phase = UploadPhase.RESTARTING
        self._quick_resend_at = None
        return Step((SendCount(n),))

    def _on_read_back(self, matches: bool, now: float) -> Step:
        if matches:
            self.warnings.append("final MISSION_ACK lost; confirmed by read-back")
            return self._done(acknowledged=False)
        self._deadline = now + self.timeout_s
        self.restarts += 1
        self.phase = UploadPhase.RESTARTING
        return Step((SendCount(self.count),))
