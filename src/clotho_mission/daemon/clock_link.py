"""The daemon's side of the fleet clock shared between daemons (``time_keeping.shared_clock``).

The decisions are the pure :mod:`clotho_mission.control.clock_share` (message, peer table, one
leader by lowest system id); this adapter moves its messages through the vehicle's own link
(V2_EXTENSION, broadcast: the autopilot forwards it to its other links, the fleet's radio
network carries it to the other vehicles, whose autopilots forward it to their daemons) and
keeps what GET /status shows. Each time-keeping step the daemon calls :meth:`SharedClock.clock`
(take in what arrived, choose the clock at now from the keeper's last state) before its keeper
steps at that clock's time and rate, then :meth:`SharedClock.broadcast` with the keeper's new
state; :meth:`SharedClock.farewell` once its vehicle has passed B, so the next one leads at once.
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Any, Protocol

from clotho_mission.control import clock_share as share
from clotho_mission.control.fleet_clock import ClockState, advance
from clotho_mission.daemon.config import SharedClockConfig

LOG = logging.getLogger("clotho_mission.daemon")


class ClockPort(Protocol):
    """What the shared clock needs of the vehicle's link (daemon.vehicle.MavlinkVehicle)."""

    def broadcast(self, message_type: int, payload: bytes) -> None: ...

    def extensions(self) -> list[tuple[int, bytes]]: ...


class SharedClock:
    def __init__(self, config: SharedClockConfig, sysid: int, port: ClockPort):
        self.peers = frozenset(config.peers)
        self.params = share.ShareParams(timeout_s=config.timeout_s)
        self.port = port
        self.table = share.PeerTable()
        self.state = share.ShareState(sysid)
        self.last: share.ShareStep | None = None
        self._mode: str | None = None
        self._lock = threading.Lock()  # GET /status reads from the API's thread

    def _receive(self) -> None:
        table = self.table
        for message_type, payload in self.port.extensions():
            x = share.decode(message_type, payload)
            if x is not None:
                table = table.heard(x, self.peers)
        self.table = table

    def _inputs(
        self, keeper: Any, kstate: Any, t0_utc_s: float, now_s: float, in_flight: bool
    ) -> share.ClockInputs:
        c = self.state.clock
        clock = ClockState.start(now_s) if c is None else advance(c, now_s)
        fields = share.keeper_inputs(keeper, kstate, clock.tau_s - t0_utc_s)
        if not in_flight:
            fields["active"] = False
        return share.ClockInputs(
            sysid=self.state.sysid, stamp_utc_s=now_s, in_flight=in_flight,
            arrival_utc_s=t0_utc_s + float(keeper.trajectory.arrival_s), tau_utc_s=clock.tau_s,
            rate=clock.rate, leader=self.state.leader or self.state.sysid, **fields,
        )  # fmt: skip

    def clock(self, keeper: Any, kstate: Any, t0_utc_s: float, now_s: float) -> tuple[float, float]:
        """(tau as UTC seconds, rate) at ``now_s``, from the peers heard and this vehicle's
        keeper in ``kstate`` (its last step)."""
        self._receive()
        own = self._inputs(keeper, kstate, t0_utc_s, now_s, True)
        with self._lock:
            self.last = share.step(self.params, self.state, self.table, own, now_s)
            self.state = self.last.state
        if self.last.mode != self._mode:
            LOG.info("shared clock: %s", self._describe(self.last))
            self._mode = self.last.mode
        return self.last.tau_s, self.last.rate

    def broadcast(self, keeper: Any, kstate: Any, t0_utc_s: float, now_s: float) -> None:
        """This vehicle's inputs after its keeper's step, with the clock it follows."""
        self._send(self._inputs(keeper, kstate, t0_utc_s, now_s, True))

    def farewell(self, keeper: Any, kstate: Any, t0_utc_s: float, now_s: float) -> None:
        """Past B: no longer in flight (the next lowest system id leads from now)."""
        if self.last is not None:
            self._send(self._inputs(keeper, kstate, t0_utc_s, now_s, False))

    def _send(self, x: share.ClockInputs) -> None:
        if self.last is None:
            return
        self.port.broadcast(share.MESSAGE_TYPE, share.encode(share.with_clock(x, self.last)))

    def _describe(self, s: share.ShareStep) -> str:
        if s.mode == "following":
            return f"following vehicle {s.state.leader}'s clock"
        if s.mode == "leading":
            return f"leading the clock of vehicles {sorted({s.state.sysid, *s.peers})}"
        never = sorted(self.peers - self.table.ever)
        lost = sorted(self.peers & self.table.ever)
        why = [f"never heard {never}" if never else "", f"lost {lost}" if lost else ""]
        return "alone (its own clock: " + "; ".join(w for w in why if w) + ")"

    def status(self, now_s: float) -> dict[str, Any]:
        """What GET /status shows of the shared clock."""
        with self._lock:
            last, table = self.last, self.table
        peers: dict[str, Any] = {}
        for sysid in sorted(self.peers):
            x = table.latest.get(sysid)
            age = None if x is None else round(now_s - x.stamp_utc_s, 3)
            fresh = age is not None and age <= self.params.timeout_s
            peers[str(sysid)] = {
                "heard": "never" if x is None else ("fresh" if fresh else "stale (dropped)"),
                "age_s": age,
                "in_flight": None if x is None else x.in_flight,
            }
        out: dict[str, Any] = {"peers": peers, "timeout_s": self.params.timeout_s}
        if last is None or last.state.clock is None:
            out.update(mode="not started", note="starts with keeping time")
            return out
        c = advance(last.state.clock, now_s)
        out.update(
            mode=last.mode, leader=last.state.leader, rate=c.rate,
            lag_s=c.t_s - c.tau_s if math.isfinite(c.tau_s) else None,
            min_rate=last.state.min_rate, max_rate=last.state.max_rate, note=self._describe(last),
        )  # fmt: skip
        if last.report is not None:
            out["arrival_deviation_s"] = last.report.arrival_deviation_s
            out["feasible"] = last.report.feasible
        return out
