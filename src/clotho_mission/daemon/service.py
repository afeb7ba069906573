"""The daemon: the lifecycle machine driven by the inbox, the API and its vehicle.

Requests (a plan, a start, an abort) are turned into lifecycle events at once, under one lock,
and refused with the table's reason; the vehicle I/O a state calls for is done by :meth:`step`,
which the loop (:meth:`run`) calls every ``period_s``. Every status change is persisted before
anything else happens, so a restart (:meth:`resume`) finds where it was; it then re-reads the
vehicle's current mission item (MISSION_CURRENT) and feeds it as the RESTART event.

The release blocks while it waits for its moment; an abort meanwhile cancels it through the clock
it waits on (:class:`_CancellableClock`), so a cancelled release sends nothing.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any

from clotho_mission.daemon.clock_link import SharedClock
from clotho_mission.daemon.config import DaemonConfig
from clotho_mission.daemon.lifecycle import Event, Kind, State, Status, TransitionRefused, apply
from clotho_mission.daemon.plans import AcceptedPlan, accept_plan
from clotho_mission.daemon.store import StateStore
from clotho_mission.daemon.timekeeper import KeeperFactory, TimeKeeper, keep_planned_speeds
from clotho_mission.daemon.vehicle import VehiclePort
from clotho_mission.errors import ClothoError
from clotho_mission.fleet.clock import Clock
from clotho_mission.fleet.keeping import REACHED_POLL_S

LOG = logging.getLogger("clotho_mission.daemon")

#: seconds before T0 at which the release takes over (the timed release needs the run-in time
#: from its hold to A plus its prediction window; it then waits on its own for its instant)
RELEASE_LEAD_S = 600.0
#: between steps, the vehicle's completed items are looked at this often (the clock's seconds:
#: vehicle seconds beside a sped-up sim): `start --keep-time`'s own interval
ITEM_POLL_S = REACHED_POLL_S


class ReleaseCancelled(BaseException):
    """Raised out of a release's wait when an abort came: BaseException so that no
    ``except Exception`` on the way turns it into an ordinary failure."""


class _CancellableClock:
    def __init__(self, clock: Clock, cancel: threading.Event):
        self._clock = clock
        self._cancel = cancel

    def monotonic(self) -> float:
        return self._clock.monotonic()

    def time(self) -> float:
        return self._clock.time()

    def sleep(self, seconds: float) -> None:
        if self._cancel.is_set():
            raise ReleaseCancelled()
        self._clock.sleep(seconds)
        if self._cancel.is_set():
            raise ReleaseCancelled()


class Refused(ClothoError):
    """A request the daemon will not act on (HTTP 409 / 400), with the reason."""

    exit_status = 1

    def __init__(self, reason: str, http_status: int = 409):
        self.reason = reason
        self.http_status = http_status
        super().__init__(reason)


@dataclass
class _Keeping:
    keeper: TimeKeeper
    state: Any


def parse_utc(text: Any) -> float:
    """An ISO 8601 UTC time (``...Z`` or ``+00:00``) to Unix seconds; Refused(400) otherwise."""
    if not isinstance(text, str):
        raise Refused(f'expected "t0_utc": an ISO 8601 UTC time, got {text!r}', 400)
    value = text.strip()
    try:
        moment = datetime.fromisoformat(
            value[:-1] + "+00:00" if value.endswith(("Z", "z")) else value
        )
    except ValueError:
        raise Refused(f'expected "t0_utc" like "2026-12-14T22:30:00Z", got "{text}"', 400) from None
    if moment.tzinfo is None or moment.utcoffset() != timezone.utc.utcoffset(None):
        raise Refused(f'expected "t0_utc" in UTC (ending in Z), got "{text}"', 400)
    return moment.timestamp()


class Daemon:
    def __init__(
        self,
        config: DaemonConfig,
        vehicle: VehiclePort,
        clock: Clock,
        *,
        keeper_factory: KeeperFactory = keep_planned_speeds,
    ):
        self.config = config
        self.vehicle = vehicle
        self.clock = clock
        self.store = StateStore(config.state)
        self.keeper_factory = keeper_factory
        self._lock = threading.RLock()
        #: one conversation with the vehicle at a time (the loop, an abort, a start's clock check)
        self._io = threading.RLock()
        self._cancel = threading.Event()
        self._stop = threading.Event()
        self.status = Status()
        self.plan: AcceptedPlan | None = None
        self._keeping: _Keeping | None = None
        self.last_airspeed_ms: float | None = None
        #: the fleet clock shared with the peers' daemons (time_keeping.shared_clock)
        self.shared: SharedClock | None = None
        if config.shared_clock is not None and config.time_keeping:
            sysid = int(config.vehicle.sysid or 1)
            self.shared = SharedClock(config.shared_clock, sysid, vehicle)  # type: ignore[arg-type]

    # ---- state ---------------------------------------------------------------------------------

    def _apply(self, event: Event) -> Status:
        with self._lock:
            new = apply(self.status, event)
            if new != self.status:
                self.store.save(new)
                if new.state is not self.status.state:
                    LOG.info(
                        "%s -> %s (%s)", self.status.state.value, new.state.value, event.kind.value
                    )
                self.status = new
            return new

    def _try(self, event: Event) -> Status:
        try:
            return self._apply(event)
        except TransitionRefused as exc:
            raise Refused(exc.reason) from None

    def resume(self) -> Status:
        """Start from the persisted state (if any), re-synced with the vehicle's current item."""
        saved = self.store.load()
        if saved is None:
            return self.status
        document = self.store.load_plan()
        if document is not None and saved.plan_id is not None:
            self.plan = accept_plan(document, self.config.fleet(), str(self.store.plan_path))
        with self._lock:
            self.status = saved
        if self.plan is None and saved.state is not State.IDLE:
            # a state that needs a plan, without it: refuse to fly on a guess
            raise Refused(f"{self.store.path}: the accepted plan {self.store.plan_path} is missing")
        if self.plan is not None and self.plan.plan_id != saved.plan_id:
            # killed between writing a newly posted plan and its status (the table had accepted
            # it, so no flight was in progress): take that plan up again
            p = self.plan
            self._try(Event(Kind.PLAN_POSTED, p.plan_id, p.release_seq, p.end_seq))
        seq = self._read_current()
        status = self._apply(Event(Kind.RESTART, seq=seq))
        if saved.state is State.RELEASING:
            status = self._resolve_release(seq)
        return status

    def _resolve_release(self, seq: int | None) -> Status:
        """Killed during the release: whether it went out is what the vehicle's item says. Until
        the vehicle answers, nothing is sent (a second release would send it back to A)."""
        if seq is None or self.plan is None:
            return self.status
        if seq >= self.plan.release_seq:
            return self._apply(Event(Kind.RELEASED_OK))
        # not released: wait for T0 again (a T0 that has passed meanwhile is then refused)
        return self._apply(Event(Kind.RELEASE_INTERRUPTED))

    def _read_current(self) -> int | None:
        try:
            seq = self.vehicle.current_seq()
        except ClothoError as exc:
            LOG.warning("cannot read the current mission item: %s", exc)
            self.vehicle.close()  # a failed link is reopened on the next use
            seq = None
        self._apply(Event(Kind.LINK_REGAINED if seq is not None else Kind.LINK_LOST))
        return seq

    # ---- requests (inbox, API) -----------------------------------------------------------------

    def post_plan(self, data: Any, source: str) -> Status:
        """Take up a plan; Refused(400) when it is not a plan for this vehicle, 409 when now is no time."""
        try:
            plan = accept_plan(data, self.config.fleet(), source)
        except ClothoError as exc:
            raise Refused(str(exc), 400) from None
        with self._lock:
            # refuse before writing anything: the table decides
            try:
                apply(
                    self.status,
                    Event(Kind.PLAN_POSTED, plan.plan_id, plan.release_seq, plan.end_seq),
                )
            except TransitionRefused as exc:
                raise Refused(exc.reason) from None
            self.store.save_plan(plan.document)
            self.plan = plan
            return self._try(Event(Kind.PLAN_POSTED, plan.plan_id, plan.release_seq, plan.end_seq))

    def inbox_handler(self, data: bytes, name: str) -> str | None:
        try:
            self.post_plan(data, name)
        except Refused as exc:
            return exc.reason
        return None

    def start(self, t0_utc: Any) -> Status:
        """Arm the release for T0, after checking GPS time against the host clock."""
        t0 = parse_utc(t0_utc)
        try:
            apply(self.status, Event(Kind.START_REQUESTED, t0_utc_s=t0))  # only asks the table
        except TransitionRefused as exc:
            raise Refused(exc.reason) from None
        if t0 <= self.clock.time():
            raise Refused(f"t0_utc {t0_utc} is in the past", 400)
        self.check_clock()
        self._cancel.clear()
        return self._try(Event(Kind.START_REQUESTED, t0_utc_s=t0))

    def check_clock(self) -> float:
        """|GPS time - host clock| within the bound, else Refused naming both; returns the offset."""
        try:
            with self._io:
                reading = self.vehicle.gps_time()
        except ClothoError as exc:
            raise Refused(f"cannot read the vehicle's GPS time (SYSTEM_TIME): {exc}") from None
        if reading is None:
            raise Refused(
                "the vehicle reports no GPS time (SYSTEM_TIME time_unix_usec is 0 or absent): "
                "wait for a GPS fix; a start on the host clock alone is refused"
            )
        gps_s, host_s = reading
        offset = host_s - gps_s
        if abs(offset) > self.config.max_offset_s:
            raise Refused(
                f"the host clock is {offset:+.3f} s from the vehicle's GPS time (bound "
                f"{self.config.max_offset_s:g} s, daemon.yaml clock.max_offset_s): synchronise "
                "the host clock (chrony/NTP, or the GPS as its reference) before starting"
            )
        return offset

    def abort(self) -> Status:
        """Cancel a pending start (nothing sent) or, in flight, send the vehicle to its end item."""
        with self._lock:
            if self.status.state is State.RELEASING:
                # the release thread decides: cancelled in its wait (nothing sent) or already
                # sent, then the abort is flown; see _release
                self._cancel.set()
                return self.status
            status = self._try(Event(Kind.ABORT, reason="aborted by request"))
        if status.abort_pending:
            with self._io:
                self._send_abort()
        return self.status

    def stop(self) -> None:
        self._stop.set()
        self._cancel.set()

    # ---- the loop --------------------------------------------------------------------------------

    def run(self, inbox: Any = None) -> None:
        """Poll the inbox and step until :meth:`stop`."""
        while not self._stop.is_set():
            if inbox is not None:
                inbox.poll(self.inbox_handler)
            try:
                self.step()
            except ClothoError as exc:
                LOG.error("%s", exc)
            waited = 0.0
            while waited < self.config.period_s and not self._stop.is_set():
                pause = min(ITEM_POLL_S, self.config.period_s - waited)
                self.clock.sleep(pause)
                waited += pause
                with self._io:
                    self._answer_items()

    def _answer_items(self) -> None:
        """Each item the vehicle completed since the last look: where a DO_CHANGE_SPEED of its
        route just overwrote the keeper's airspeed, the keeper's command again at once
        (control.keeper.ScheduleKeeper.on_item_reached)."""
        k = self._keeping
        if k is None or not self.status.in_flight:
            return
        try:
            reached = self.vehicle.items_reached()
        except ClothoError:  # the next step reports the link and reopens it
            return
        for seq in reached:
            k.state, airspeed = k.keeper.on_item_reached(k.state, seq)
            if airspeed is None:
                continue
            try:
                self.vehicle.change_airspeed(airspeed)
                self.last_airspeed_ms = airspeed
            except ClothoError as exc:
                LOG.warning("airspeed command not acknowledged: %s", exc)

    def step(self) -> Status:
        """Do the vehicle I/O the current state calls for (once)."""
        with self._io:
            return self._step()

    def _step(self) -> Status:
        state = self.status.state
        if state is State.PLAN_RECEIVED:
            self._upload()
        elif state is State.RELEASING:  # left over from a restart (see resume)
            self._resolve_release(self._read_current())
        elif state is State.WAITING_T0:
            t0 = self.status.t0_utc_s
            if t0 is not None and self.clock.time() >= t0 - RELEASE_LEAD_S:
                self._release()
        elif self.status.abort_pending:
            self._send_abort()
        elif self.status.in_flight:
            self._fly()
        return self.status

    def _upload(self) -> None:
        assert self.plan is not None
        reason = self.vehicle.upload(self.plan.mission)
        if reason is None:
            self._apply(Event(Kind.UPLOAD_OK))
        else:
            self._apply(Event(Kind.UPLOAD_FAILED, reason=reason))

    def _release(self) -> None:
        assert self.plan is not None and self.status.t0_utc_s is not None
        self._apply(Event(Kind.RELEASE_DUE))
        if self.clock.time() >= self.status.t0_utc_s:
            self._apply(
                Event(
                    Kind.RELEASE_FAILED,
                    reason="T0 passed before the release (was the daemon down?): a late release "
                    "would break the fleet's timing; start again with a new t0_utc",
                )
            )
            return
        try:
            result = self.vehicle.release(
                self.plan.mission, self.status.t0_utc_s, _CancellableClock(self.clock, self._cancel)
            )
        except ReleaseCancelled:
            self._cancel.clear()
            if self._stop.is_set():  # the daemon is stopping, not aborting: resume after restart
                self._apply(Event(Kind.RELEASE_INTERRUPTED))
            else:
                self._apply(Event(Kind.ABORT, reason="start cancelled before the release was sent"))
            return
        except ClothoError as exc:
            self._apply(Event(Kind.RELEASE_FAILED, reason=str(exc)))
            return
        if not result.acknowledged:
            self._apply(Event(Kind.RELEASE_FAILED, reason=result.error or "not acknowledged"))
            return
        self._apply(Event(Kind.RELEASED_OK))
        self._keeping = None
        if self._cancel.is_set():  # the abort came after the release was sent: fly it
            self._cancel.clear()
            self._apply(Event(Kind.ABORT, reason="aborted while the release was being sent"))
            self._send_abort()

    def _send_abort(self) -> None:
        assert self.status.end_seq is not None
        try:
            self.vehicle.jump_to(self.status.end_seq, "abort")
        except ClothoError as exc:
            LOG.error("abort: the end item was not acknowledged (retrying): %s", exc)
            self._apply(Event(Kind.LINK_LOST))
            return
        self._apply(Event(Kind.ABORT_SENT))

    def _fly(self) -> None:
        """In flight: progress from MISSION_CURRENT, and the time keeper's airspeed, if any."""
        try:
            telemetry = self.vehicle.telemetry()
            seq = telemetry.mission_seq
            if seq is None:
                seq = self.vehicle.current_seq()
        except ClothoError as exc:
            LOG.warning("link: %s", exc)
            self.vehicle.close()  # a failed link is reopened on the next use
            seq, telemetry = None, None
        if seq is None:
            # link lost: the vehicle keeps flying its mission and its last commanded airspeed
            self._apply(Event(Kind.LINK_LOST))
            return
        self._apply(Event(Kind.LINK_REGAINED))
        was = self.status.state
        status = self._apply(Event(Kind.PROGRESS, seq=seq))
        t0 = status.t0_utc_s
        if status.state is State.ARRIVED and was is not State.ARRIVED and self._keeping:
            if self.shared is not None and t0 is not None:  # the next vehicle leads at once
                k = self._keeping
                self._shared("farewell", self.shared.farewell, k.keeper, k.state, t0)
        if status.state is not State.KEEPING_TIME or not self.config.time_keeping:
            return
        assert self.plan is not None and t0 is not None and telemetry is not None
        if self._keeping is None:
            keeper = self.keeper_factory(self.plan.vehicle, t0)
            self._keeping = _Keeping(keeper, keeper.initial())
        k = self._keeping
        try:
            # at the position's reception, not now (it waited in the link's queue)
            if self.shared is None:
                state, airspeed = k.keeper.step(k.state, telemetry, telemetry.t_utc_s - t0)
            else:
                now = self.clock.time()
                tau, rate = self.shared.clock(k.keeper, k.state, t0, now)
                t_s = tau + rate * (telemetry.t_utc_s - now) - t0
                state, airspeed = k.keeper.step(k.state, telemetry, t_s, rate)  # type: ignore[call-arg]
        except Exception as exc:  # a controller fault must never stop the daemon
            LOG.error("time keeper failed (the last command stays): %s", exc)
            return
        k.state = state
        if self.shared is not None:
            self._shared("broadcast", self.shared.broadcast, k.keeper, state, t0)
        # a value is sent even when it equals the last one: the keeper owns the deadband, and
        # re-sends on purpose after the mission's own speed item overwrote the demand
        if airspeed is not None:
            try:
                self.vehicle.change_airspeed(airspeed)
                self.last_airspeed_ms = airspeed
            except ClothoError as exc:
                LOG.warning("airspeed command not acknowledged: %s", exc)

    def _shared(self, what: str, send: Any, keeper: Any, state: Any, t0: float) -> None:
        try:
            send(keeper, state, t0, self.clock.time())
        except ClothoError as exc:  # the peers drop this vehicle after their timeout
            LOG.warning("shared clock: %s not sent: %s", what, exc)

    # ---- status --------------------------------------------------------------------------------

    def status_dict(self) -> dict[str, Any]:
        with self._lock:
            out = self.status.to_dict()
        out["vehicle"] = self.config.vehicle.id
        out["time_keeping"] = self.config.time_keeping
        out["last_airspeed_ms"] = self.last_airspeed_ms
        out["host_utc_s"] = self.clock.time()
        if self.shared is not None:
            out["shared_clock"] = self.shared.status(out["host_utc_s"])
        return out
