"""The fleet clock shared between daemons over MAVLink (issue 9, item 3), pure: the message, the
peer table and the one-leader state machine. No socket, no clock: bytes and times come in as
arguments (the daemon's adapter, :mod:`clotho_mission.daemon.clock_link`, does the I/O).

Every daemon broadcasts, once per time-keeping step, its vehicle's :class:`ClockInputs`: what
:func:`clotho_mission.control.fleet_clock.update` needs of it (schedule error, planned speed at
tau, the slowest and fastest ground speeds along its path it can fly now, whether it bounds the
rate), its planned arrival, and
the clock it follows (tau, rate, whose clock). The carrier is MAVLink's V2_EXTENSION with
``target_system`` 0 (broadcast: ArduPilot's routing forwards it on every other link where it has
heard somebody, i.e. to the radio and thence to the other vehicles, which forward it to their
companion computers) and ``message_type`` :data:`MESSAGE_TYPE` (in 32768..65535, the range the
MAVLink spec leaves for private payloads). The payload is :data:`PAYLOAD` (57 bytes on the wire
with the V2_EXTENSION header fields; MAVLink 2 trims the rest): 71 bytes a frame, 84 signed;
at 1 Hz 0.6 kbit/s per daemon. Version 2 carries the ground-speed bounds each vehicle works out
from its own telemetry (the wind triangle: :func:`clotho_mission.control.speed_law.
ground_speed_bounds_ms`); version 1 carried a deficit and airspeed bounds, which a crosswind
makes wrong, and is not read.

Agreement: one leader, the lowest system id among the vehicles in flight that this daemon hears
(itself included). The leader runs ``fleet_clock.update`` on its own inputs and its fresh peers'
and broadcasts the result; every follower takes the leader's broadcast (t, tau, rate) and
advances it to its own now at that rate. So there is one integrator and nothing to converge: the
followers' tau differs from the leader's only by the daemons' clock offsets (GPS time, checked at
the start) and the rate's change over one message's age (at most ``rate_accel_per_s`` x age^2 / 2:
0.01 s for a 1 s old message). Peers whose last message is older than ``timeout_s`` are dropped;
when the leader is dropped (or reports itself no longer in flight) the next lowest takes over
from the clock it was following, so the clock is continuous; a daemon restarted mid-flight
takes up the clock its peers follow. A daemon that hears no peer runs the
clock of a fleet of one (its own inputs only: rate 1 while it can keep its schedule) and says so.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from clotho_mission.control import fleet_clock
from clotho_mission.control.fleet_clock import ClockParams, ClockState

#: V2_EXTENSION.message_type of the clock exchange (private range 32768..65535)
MESSAGE_TYPE = 0xC10C
VERSION = 2
#: version, flags, sysid, leader; stamp, tau, arrival (UTC s), rate; error, planned speed,
#: slowest and fastest ground speed (float32: m and m/s)
PAYLOAD = struct.Struct("<BBBBddddffff")
_ACTIVE, _IN_FLIGHT = 1, 2


@dataclass(frozen=True)
class ClockInputs:
    """One vehicle's part of the fleet clock at ``stamp_utc_s`` (its daemon's clock: GPS time).

    ``active``: on its route and located, so it bounds the rate; ``in_flight``: released and not
    past B, so it may lead. ``tau_utc_s`` / ``rate`` / ``leader``: the clock it follows then
    (schedule time as UTC: a vehicle's plan time is tau minus its T0)."""

    sysid: int
    stamp_utc_s: float
    active: bool
    in_flight: bool
    error_m: float
    v_planned_ms: float
    ground_min_ms: float
    ground_max_ms: float
    arrival_utc_s: float
    tau_utc_s: float
    rate: float
    leader: int

    def clock_at(self, t_s: float) -> ClockState:
        """The clock this vehicle followed, advanced to ``t_s`` at its rate."""
        return fleet_clock.advance(ClockState(self.stamp_utc_s, self.tau_utc_s, self.rate), t_s)


def encode(x: ClockInputs) -> bytes:
    """The V2_EXTENSION payload of ``x`` (:data:`PAYLOAD`)."""
    flags = (_ACTIVE if x.active else 0) | (_IN_FLIGHT if x.in_flight else 0)
    return PAYLOAD.pack(
        VERSION, flags, x.sysid, x.leader, x.stamp_utc_s, x.tau_utc_s, x.arrival_utc_s, x.rate,
        x.error_m, x.v_planned_ms, x.ground_min_ms, x.ground_max_ms,
    )  # fmt: skip


def decode(message_type: int, payload: bytes | Iterable[int]) -> ClockInputs | None:
    """The inputs a V2_EXTENSION carries, or None when it is not this exchange's (another type,
    another version, too short, or not finite where it must be). Trailing zero bytes trimmed by
    MAVLink 2 (or a longer, zero-padded payload) are fine."""
    if message_type != MESSAGE_TYPE:
        return None
    raw = bytes(payload)
    raw = raw[: PAYLOAD.size].ljust(PAYLOAD.size, b"\0")
    (version, flags, sysid, leader, stamp, tau, arrival, rate, *rest) = PAYLOAD.unpack(raw)
    if version != VERSION or not 1 <= sysid <= 255:
        return None
    if not all(math.isfinite(v) for v in (stamp, tau, rate)) or not rate > 0:
        return None
    error, v, ground_min, ground_max = (float(r) for r in rest)
    return ClockInputs(
        sysid, stamp, bool(flags & _ACTIVE), bool(flags & _IN_FLIGHT), error, v, ground_min,
        ground_max, arrival, tau, rate, leader,
    )  # fmt: skip


# ---- the peer table -------------------------------------------------------------------------------


@dataclass(frozen=True)
class PeerTable:
    """The latest inputs heard from each peer (by system id), and every peer ever heard."""

    latest: Mapping[int, ClockInputs] = field(default_factory=dict)
    ever: frozenset[int] = frozenset()

    def heard(self, x: ClockInputs, peers: Iterable[int] | None = None) -> PeerTable:
        """With ``x`` taken in; an older message than the one kept (out of order) changes nothing,
        nor does one from a vehicle not in ``peers`` (None: any)."""
        if peers is not None and x.sysid not in set(peers):
            return self
        kept = self.latest.get(x.sysid)
        if kept is not None and kept.stamp_utc_s >= x.stamp_utc_s:
            return self
        return PeerTable({**self.latest, x.sysid: x}, self.ever | {x.sysid})

    def fresh(self, now_s: float, timeout_s: float) -> tuple[ClockInputs, ...]:
        """The peers heard within ``timeout_s`` of ``now_s`` (by their stamps), by system id."""
        return tuple(
            self.latest[k]
            for k in sorted(self.latest)
            if now_s - self.latest[k].stamp_utc_s <= timeout_s
        )


# ---- the shared clock -----------------------------------------------------------------------------


@dataclass(frozen=True)
class ShareParams:
    clock: ClockParams = ClockParams()
    #: a peer silent this long (s) is dropped: 5 periods of 1 s, so a lost frame or two is nothing
    timeout_s: float = 5.0

    def __post_init__(self) -> None:
        if not self.timeout_s > 0:
            raise ValueError("shared clock: timeout_s must be positive")


@dataclass(frozen=True)
class ShareState:
    """The clock this daemon follows (None before its first step), whose it is, and the lowest
    and highest rate it took."""

    sysid: int
    clock: ClockState | None = None
    leader: int | None = None
    min_rate: float = 1.0
    max_rate: float = 1.0


@dataclass(frozen=True)
class ShareStep:
    state: ShareState
    mode: str  # "leading" (peers heard), "following", "alone" (no fresh peer)
    peers: tuple[int, ...]  # the fresh peers
    report: fleet_clock.ClockReport | None  # the update's, when this daemon leads

    @property
    def tau_s(self) -> float:
        assert self.state.clock is not None
        return self.state.clock.tau_s

    @property
    def rate(self) -> float:
        assert self.state.clock is not None
        return self.state.clock.rate


def step(
    p: ShareParams, state: ShareState, table: PeerTable, own: ClockInputs, now_s: float
) -> ShareStep:
    """The clock at ``now_s`` from this vehicle's inputs ``own`` (its clock fields are ignored)
    and its fresh peers'. See the module doc."""
    peers = tuple(x for x in table.fresh(now_s, p.timeout_s) if x.sysid != state.sysid)
    candidates = [x for x in peers if x.in_flight]
    leader = min(candidates, key=lambda x: x.sysid, default=None)
    report = None
    if leader is not None and leader.sysid < state.sysid:
        clock = leader.clock_at(now_s)
        mode, who = "following", leader.sysid
    else:
        base = state.clock
        if base is None:  # a cold start (a restart mid-flight): the clock the peers follow
            base = candidates[0].clock_at(now_s) if candidates else ClockState.start(now_s)
        fleet = (own, *peers)
        arrival = max((x.arrival_utc_s for x in fleet if math.isfinite(x.arrival_utc_s)),
                      default=now_s)  # fmt: skip
        report = fleet_clock.update(
            p.clock, base, now_s, [_finite(x.error_m) for x in fleet],
            [_finite(x.v_planned_ms, 0.1) for x in fleet], [_finite(x.ground_min_ms) for x in fleet],
            [_finite(x.ground_max_ms, math.inf) for x in fleet], arrival, [x.active and math.isfinite(x.error_m) for x in fleet],
        )  # fmt: skip
        clock, mode, who = report.state, "leading" if peers else "alone", state.sysid
    new = ShareState(state.sysid, clock, who, min(state.min_rate, clock.rate),
                     max(state.max_rate, clock.rate))  # fmt: skip
    return ShareStep(new, mode, tuple(x.sysid for x in peers), report)


def _finite(value: float, default: float = 0.0) -> float:
    return value if math.isfinite(value) else default


def with_clock(x: ClockInputs, s: ShareStep) -> ClockInputs:
    """``x`` carrying the clock ``s`` chose (what the daemon broadcasts after its step)."""
    assert s.state.clock is not None and s.state.leader is not None
    c = fleet_clock.advance(s.state.clock, x.stamp_utc_s)
    return replace(x, tau_utc_s=c.tau_s, rate=c.rate, leader=s.state.leader)


def keeper_inputs(keeper: Any, state: Any, plan_t_s: float) -> dict[str, Any]:
    """What a :class:`~clotho_mission.control.keeper.ScheduleKeeper` in ``state`` gives the
    fleet clock at plan time ``plan_t_s`` (as ``start --keep-time`` takes it: the error it last
    measured, the reference's planned speed, the slowest and fastest ground speeds its law can
    give now: ``ScheduleKeeper.ground_bounds_ms``)."""
    ground_min, ground_max = keeper.ground_bounds_ms(state)
    return dict(
        active=not state.done and math.isfinite(state.error_m),
        error_m=float(state.error_m),
        v_planned_ms=float(keeper.reference_speed_ms(state, plan_t_s)),
        ground_min_ms=float(ground_min),
        ground_max_ms=float(ground_max),
    )
