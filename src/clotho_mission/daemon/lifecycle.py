"""The daemon's lifecycle: states, events and ONE table of transitions; no I/O, no clock.

Like h11's ``_state.py``: everything that changes the daemon's state happens here, by feeding an
:class:`Event` to :func:`apply`, which returns the next :class:`Status` (a frozen value) or raises
:class:`TransitionRefused` naming the state, the event and why. The adapters (inbox, HTTP API,
the vehicle link, the loop) only turn the world into events and act on the state they get back.

    idle -> plan_received -> uploaded -> waiting_t0 -> releasing -> released -> keeping_time
         -> arrived | aborted
    plan_received -(upload failed)-> upload_failed ; releasing -(release failed)-> release_failed

What each state obliges the loop to do (and nothing else is ever sent to the vehicle):

* ``plan_received``: upload the plan's mission with the verified client (read back, compared).
* ``waiting_t0``: nothing until the release window opens (RELEASE_DUE, the brief's "T0 reached":
  the timed release sends DO_SET_MISSION_CURRENT a little *before* T0 so that the aircraft passes
  its start point A at T0).
* ``releasing``: the release (DO_SET_MISSION_CURRENT to A), the only mode-like change it makes.
* ``released`` / ``keeping_time``: watch MISSION_CURRENT; airspeed commands from the time keeper.
* ``aborted`` after a release: DO_SET_MISSION_CURRENT to the end item (see :mod:`.vehicle`).

An abort before the release sends nothing: the start is cancelled and the vehicle keeps circling
its hold (back to ``uploaded``). A daemon stopped (or killed) before its release went out waits
for T0 again after its restart (RELEASE_INTERRUPTED: back to ``waiting_t0``). Link loss and regain change only ``link_up``: the vehicle keeps
flying its mission and its last commanded airspeed, and the loop resumes when the link returns.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace
from typing import Any


class State(str, enum.Enum):
    IDLE = "idle"
    PLAN_RECEIVED = "plan_received"
    UPLOAD_FAILED = "upload_failed"
    UPLOADED = "uploaded"
    WAITING_T0 = "waiting_t0"
    RELEASING = "releasing"
    RELEASE_FAILED = "release_failed"
    RELEASED = "released"
    KEEPING_TIME = "keeping_time"
    ARRIVED = "arrived"
    ABORTED = "aborted"


class Kind(str, enum.Enum):
    PLAN_POSTED = "plan_posted"  # plan_id, release_seq, end_seq (from the inbox or POST /plan)
    UPLOAD_OK = "upload_ok"
    UPLOAD_FAILED = "upload_failed"  # reason
    START_REQUESTED = "start_requested"  # t0_utc_s (POST /start, clocks already agreed)
    RELEASE_DUE = "release_due"  # the release window opened
    RELEASED_OK = "released_ok"
    RELEASE_FAILED = "release_failed"  # reason
    RELEASE_INTERRUPTED = "release_interrupted"  # the daemon stopped before the release went out
    PROGRESS = "progress"  # seq: the vehicle's current mission item (MISSION_CURRENT)
    ARRIVAL = "arrival"  # the time keeper (or the loop) says B is passed
    ABORT = "abort"  # POST /abort
    ABORT_SENT = "abort_sent"  # the vehicle acknowledged the end item after an abort in flight
    LINK_LOST = "link_lost"
    LINK_REGAINED = "link_regained"
    RESTART = "restart"  # seq: the daemon started again; the vehicle's current item (or None)


@dataclass(frozen=True)
class Event:
    kind: Kind
    plan_id: str | None = None
    release_seq: int | None = None
    end_seq: int | None = None
    t0_utc_s: float | None = None
    seq: int | None = None
    reason: str | None = None


@dataclass(frozen=True)
class Status:
    """Everything the daemon must remember across a restart (persisted as :meth:`to_dict`)."""

    state: State = State.IDLE
    plan_id: str | None = None
    #: the first route item A (the release target) and the end item (end loiter / RTL)
    release_seq: int | None = None
    end_seq: int | None = None
    t0_utc_s: float | None = None
    current_seq: int | None = None
    link_up: bool = True
    #: why the last failure / cancellation happened (None when all went well)
    reason: str | None = None
    #: after an abort in flight: the end item must still be commanded (cleared once it is)
    abort_pending: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {
            "state": self.state.value,
            "plan_id": self.plan_id,
            "release_seq": self.release_seq,
            "end_seq": self.end_seq,
            "t0_utc_s": self.t0_utc_s,
            "current_seq": self.current_seq,
            "link_up": self.link_up,
            "reason": self.reason,
            "abort_pending": self.abort_pending,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Status:
        """The inverse of :meth:`to_dict`; raises ValueError / KeyError / TypeError if malformed."""
        status = cls(
            state=State(data["state"]),
            plan_id=_opt(data.get("plan_id"), str),
            release_seq=_opt(data.get("release_seq"), int),
            end_seq=_opt(data.get("end_seq"), int),
            t0_utc_s=_opt(data.get("t0_utc_s"), float),
            current_seq=_opt(data.get("current_seq"), int),
            link_up=bool(data.get("link_up", True)),
            reason=_opt(data.get("reason"), str),
            abort_pending=bool(data.get("abort_pending", False)),
        )
        return status

    @property
    def in_flight(self) -> bool:
        """Released and not yet arrived or aborted: the vehicle is flying its route."""
        return self.state in (State.RELEASED, State.KEEPING_TIME)


def _opt(value: Any, kind: type) -> Any:
    if value is None:
        return None
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise TypeError(f"expected {kind.__name__}, got {value!r}")
    return value


class TransitionRefused(Exception):
    """An event the table does not allow in the current state. Nothing changed."""

    def __init__(self, state: State, kind: Kind, reason: str):
        self.state = state
        self.kind = kind
        self.reason = reason
        super().__init__(f"{kind.value} refused in state {state.value}: {reason}")


S = State
K = Kind
_ANY = tuple(State)
_REPLANNABLE = (S.IDLE, S.UPLOAD_FAILED, S.UPLOADED, S.RELEASE_FAILED, S.ARRIVED, S.ABORTED)

#: (state, event) -> next state. Everything not listed is refused (with :data:`_WHY` or a default).
TABLE: dict[tuple[State, Kind], State] = {
    **{(s, K.PLAN_POSTED): S.PLAN_RECEIVED for s in _REPLANNABLE},
    (S.PLAN_RECEIVED, K.UPLOAD_OK): S.UPLOADED,
    (S.PLAN_RECEIVED, K.UPLOAD_FAILED): S.UPLOAD_FAILED,
    (S.UPLOADED, K.START_REQUESTED): S.WAITING_T0,
    (S.RELEASE_FAILED, K.START_REQUESTED): S.WAITING_T0,
    (S.WAITING_T0, K.RELEASE_DUE): S.RELEASING,
    (S.WAITING_T0, K.ABORT): S.UPLOADED,  # start cancelled, nothing sent
    (S.RELEASING, K.ABORT): S.UPLOADED,  # the release was cancelled before it was sent
    (S.RELEASING, K.RELEASED_OK): S.RELEASED,
    (S.RELEASING, K.RELEASE_FAILED): S.RELEASE_FAILED,
    (S.RELEASING, K.RELEASE_INTERRUPTED): S.WAITING_T0,  # waits for T0 again (if still ahead)
    (S.RELEASED, K.PROGRESS): S.KEEPING_TIME,  # or ARRIVED: see apply()
    (S.KEEPING_TIME, K.PROGRESS): S.KEEPING_TIME,
    (S.RELEASED, K.ARRIVAL): S.ARRIVED,
    (S.KEEPING_TIME, K.ARRIVAL): S.ARRIVED,
    (S.RELEASED, K.ABORT): S.ABORTED,
    (S.KEEPING_TIME, K.ABORT): S.ABORTED,
    (S.ABORTED, K.ABORT_SENT): S.ABORTED,
    (S.ARRIVED, K.PROGRESS): S.ARRIVED,
    (S.ABORTED, K.PROGRESS): S.ABORTED,
    **{(s, K.LINK_LOST): s for s in _ANY},
    **{(s, K.LINK_REGAINED): s for s in _ANY},
    **{(s, K.RESTART): s for s in _ANY},  # in flight: KEEPING_TIME or ARRIVED, see apply()
}

#: the reason given for refusals a user is likely to meet
_WHY: dict[tuple[State, Kind], str] = {
    **{
        (s, K.PLAN_POSTED): "an upload is under way; wait for it to finish"
        for s in (S.PLAN_RECEIVED,)
    },
    **{
        (s, K.PLAN_POSTED): "a start is pending; POST /abort first"
        for s in (S.WAITING_T0, S.RELEASING)
    },
    **{
        (s, K.PLAN_POSTED): "the vehicle is flying its route; POST /abort first"
        for s in (S.RELEASED, S.KEEPING_TIME)
    },
    (S.IDLE, K.START_REQUESTED): "no plan: POST /plan or drop a fleet_plan.json in the inbox",
    (S.PLAN_RECEIVED, K.START_REQUESTED): "the plan is not uploaded yet",
    (S.UPLOAD_FAILED, K.START_REQUESTED): "the upload failed; post the plan again",
    (S.WAITING_T0, K.START_REQUESTED): "a start is already pending; POST /abort to cancel it",
    (S.RELEASING, K.START_REQUESTED): "the release is under way",
    **{
        (s, K.START_REQUESTED): "already released"
        for s in (S.RELEASED, S.KEEPING_TIME, S.ARRIVED, S.ABORTED)
    },
    **{(s, K.ABORT): "nothing to abort: no start is pending" for s in (S.IDLE, S.UPLOADED)},
    (
        S.PLAN_RECEIVED,
        K.ABORT,
    ): "nothing to abort: the upload is under way (the vehicle is not released)",
    (S.UPLOAD_FAILED, K.ABORT): "nothing to abort: no start is pending",
    (
        S.RELEASE_FAILED,
        K.ABORT,
    ): "nothing to abort: the release failed (the vehicle is in its hold)",
    (S.ARRIVED, K.ABORT): "the vehicle has arrived",
    (S.ABORTED, K.ABORT): "already aborted",
}


def apply(status: Status, event: Event) -> Status:
    """The status after ``event``; raises :class:`TransitionRefused` if the table forbids it."""
    key = (status.state, event.kind)
    target = TABLE.get(key)
    if target is None:
        reason = _WHY.get(key, f"not allowed while {status.state.value}")
        raise TransitionRefused(status.state, event.kind, reason)
    kind = event.kind
    if kind is K.PLAN_POSTED:
        if event.plan_id is None or event.release_seq is None or event.end_seq is None:
            raise TransitionRefused(status.state, kind, "a plan needs its id, release and end item")
        return Status(
            S.PLAN_RECEIVED,
            plan_id=event.plan_id,
            release_seq=event.release_seq,
            end_seq=event.end_seq,
            link_up=status.link_up,
        )
    if kind is K.START_REQUESTED:
        if event.t0_utc_s is None:
            raise TransitionRefused(status.state, kind, "a start needs t0_utc")
        return replace(status, state=target, t0_utc_s=event.t0_utc_s, reason=None)
    if kind in (K.UPLOAD_FAILED, K.RELEASE_FAILED):
        return replace(status, state=target, reason=event.reason or kind.value)
    if kind is K.ABORT:
        if target is S.ABORTED:  # in flight: the end item must be commanded
            return replace(status, state=target, abort_pending=True, reason=event.reason)
        return replace(
            status, state=target, t0_utc_s=None, reason=event.reason or "start cancelled"
        )
    if kind in (K.LINK_LOST, K.LINK_REGAINED):
        return replace(status, link_up=kind is K.LINK_REGAINED)
    if kind is K.ABORT_SENT:
        return replace(status, abort_pending=False)
    if kind in (K.PROGRESS, K.RESTART):
        seq = event.seq if event.seq is not None else status.current_seq
        if kind is K.RESTART and not status.in_flight:
            return replace(status, current_seq=seq)
        if target in (S.ARRIVED, S.ABORTED):
            return replace(status, current_seq=seq)
        if not _on_route(status, seq):
            # the release has not taken effect yet (or, after a restart, the vehicle is not on
            # its route): stay released and say so; nothing is sent until it is
            why = (
                None
                if kind is K.PROGRESS
                else f"after the restart the vehicle reports item {seq}, before its route"
            )
            return replace(status, state=S.RELEASED, current_seq=seq, reason=why)
        target = S.ARRIVED if _arrived(status, seq) else S.KEEPING_TIME
        return replace(status, state=target, current_seq=seq, reason=None)
    return replace(status, state=target)


def _on_route(status: Status, seq: int | None) -> bool:
    return seq is not None and (status.release_seq is None or seq >= status.release_seq)


def _arrived(status: Status, seq: int | None) -> bool:
    """The vehicle's current item is its end item (or later): B and its run-out are behind it."""
    return seq is not None and status.end_seq is not None and seq >= status.end_seq
