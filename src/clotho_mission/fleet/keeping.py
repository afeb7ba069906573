"""Keeping the fleet's time from the ground station (``start --keep-time``): one process, every
vehicle's schedule keeper, after the release until each vehicle passes B.

Every ``period_s`` (vehicle seconds) each vehicle not yet past B is read (its latest
GLOBAL_POSITION_INT, VFR_HUD, WIND and MISSION_CURRENT, as the daemon reads its one vehicle), its
keeper (:mod:`clotho_mission.fleet.keeper`) steps at its schedule time, and an airspeed it
returns is sent as MAV_CMD_DO_CHANGE_SPEED, acknowledged. The keeper acts while the vehicle's
current item is on its route (A passed, B not), and, released, on the straight end of its run-in
(control.runin). The schedule time is the fleet's one clock
(:mod:`clotho_mission.control.fleet_clock`), updated every round from every vehicle it keeps:
it runs at the plan's rate while all of them can keep their schedules and slows (or hastens) all
together when one cannot inside its airspeed range; each row reports its rate, the lowest it
took, and the arrival deviation it predicts. A vehicle whose link fails keeps its last command
(the step is skipped and retried). Rows of each vehicle's schedule error go to ``on_rows`` after
every round, for the live table; a vehicle's passage of B is timed against its planned arrival
(``arrival_error_s``). ``on_record`` gets one :class:`KeepRecord` per vehicle per round (what the
keeper saw, the clock it followed and what it sent), for a flight log.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.control import fleet_clock
from clotho_mission.control.fleet_clock import ClockParams, ClockReport, ClockState
from clotho_mission.control.keeper import KeeperState, ScheduleKeeper
from clotho_mission.control.telemetry import Telemetry
from clotho_mission.errors import ClothoError, LinkError
from clotho_mission.fleet.clock import Clock
from clotho_mission.fleet.keeper import keeper_for
from clotho_mission.formats.fleet_plan import FleetPlan

#: the fleet clock's settings (control.fleet_clock's defaults)
SHARED_CLOCK = ClockParams()
#: after the mission moved past B, its finish line is watched this long (vehicle s) for the crossing
FINISH_WAIT_S = 30.0
#: a crossing of the finish line counts while on the route only this close to B (m)
NEAR_B_M = 200.0
#: between rounds, each vehicle's completed items are looked at this often (vehicle seconds)
REACHED_POLL_S = 0.25
#: a vehicle still short of B this long (vehicle seconds) after its planned arrival is given up on
GIVE_UP_AFTER_S = 600.0


class FleetPort(Protocol):
    """What keeping time does with the vehicles (MAVLink below; the simulation in tests)."""

    def telemetry(self, vehicle_id: str) -> Telemetry: ...

    def change_airspeed(self, vehicle_id: str, airspeed_ms: float) -> None:
        """DO_CHANGE_SPEED, acknowledged; raises ClothoError otherwise."""
        ...

    def items_reached(self, vehicle_id: str) -> Sequence[int]:
        """The mission items the vehicle reported completed since the last call
        (MISSION_ITEM_REACHED, in order; no waiting)."""
        ...


@dataclass(frozen=True)
class KeepingRow:
    """One vehicle's line of the live table (and the fleet clock's figures, the same on every
    row: its rate now and the lowest it took, how late the fleet runs against the plan, and the
    arrival deviation it predicts)."""

    id: str
    t_s: float  # plan time (s since T0)
    s_m: float  # progress along the planned path (NaN: not located)
    error_m: float  # schedule error against the fleet clock (+ = behind; NaN: none yet)
    error_s: float  # the same in seconds at the planned speed
    airspeed_ms: float | None  # last airspeed sent (autopilot convention)
    state: str  # "before A", "keeping", "saturated", "passed B", "no link: ...", "gave up"
    commands: int = 0
    arrival_error_s: float = math.nan  # passage of B against the plan (+ = late; NaN: not yet)
    rate: float = 1.0
    min_rate: float = 1.0
    max_rate: float = 1.0
    lag_s: float = 0.0
    arrival_deviation_s: float = 0.0


def received_ago_s(msg: Any) -> float:
    """How long ago (host seconds) the link received ``msg``: pymavlink stamps every message it
    parses with the host's time.time(); 0 for an unstamped one."""
    stamp = getattr(msg, "_timestamp", None)
    if not isinstance(stamp, (int, float)) or not math.isfinite(stamp):
        return 0.0
    return max(0.0, time.time() - float(stamp))


def read_telemetry(
    link: Any, sysid: int, compid: int, clock: Clock, clock_per_host_s: float = 1.0
) -> Telemetry:
    """The latest of each message the link holds from ``sysid``/``compid`` (no waiting).

    Its time is the position's reception on ``clock`` (``clock_per_host_s``: the clock's seconds
    per host second, a VehicleClock's scale), not the reading's: ArduPlane streams the position
    at 1 Hz by default, so the newest one waiting is up to a vehicle second old, and keeping
    time against the reading's instant biased every schedule error by half a second (at 18 m/s,
    9 m: the fleets flown in SITL passed B 0.2-0.85 s early)."""

    def latest(name: str) -> Any:
        last = None
        while True:
            msg = link.recv((name,), source_system=sysid, source_component=compid, timeout_s=0)
            if msg is None:
                return last
            last = msg

    pos, hud, wind, current = (
        latest(n) for n in ("GLOBAL_POSITION_INT", "VFR_HUD", "WIND", "MISSION_CURRENT")
    )
    age_s = 0.0 if pos is None else received_ago_s(pos) * clock_per_host_s
    return Telemetry(
        t_utc_s=clock.time() - age_s,
        mission_seq=None if current is None else int(current.seq),
        lat_deg=None if pos is None else pos.lat / 1e7,
        lon_deg=None if pos is None else pos.lon / 1e7,
        alt_rel_m=None if pos is None else pos.relative_alt / 1000.0,
        vn_ms=None if pos is None else pos.vx / 100.0,
        ve_ms=None if pos is None else pos.vy / 100.0,
        airspeed_ms=None if hud is None else float(hud.airspeed),
        groundspeed_ms=None if hud is None else float(hud.groundspeed),
        wind_speed_ms=None if wind is None else float(wind.speed),
        # ArduPilot's WIND.direction is where the wind comes from, in degrees
        wind_from_deg=None if wind is None else float(wind.direction) % 360.0,
    )


def items_reached(link: Any, sysid: int, compid: int) -> list[int]:
    """The seqs of every MISSION_ITEM_REACHED the link holds from ``sysid``/``compid``, in order
    (no waiting): ArduPlane sends one the moment it completes an item."""
    out: list[int] = []
    while True:
        msg = link.recv(("MISSION_ITEM_REACHED",), source_system=sysid, source_component=compid,
                        timeout_s=0)  # fmt: skip
        if msg is None:
            return out
        out.append(int(msg.seq))


def command_result(
    link: Any, sysid: int, compid: int, command: int, params: Sequence[float], timeout_s: float
) -> str:
    """Send COMMAND_LONG and wait for its COMMAND_ACK: "ACCEPTED", another MAV_RESULT name, or
    "TIMEOUT"."""
    link.drain(source_system=sysid, source_component=compid, types=("COMMAND_ACK",))
    link.send_command_long(sysid, compid, command, tuple(params))
    msg = link.recv(
        ("COMMAND_ACK",),
        source_system=sysid,
        source_component=compid,
        timeout_s=timeout_s,
        condition=lambda m: int(m.command) == command,
    )
    if msg is None:
        return "TIMEOUT"
    entry = mavlink.enums["MAV_RESULT"].get(int(msg.result))
    return entry.name.removeprefix("MAV_RESULT_") if entry else str(msg.result)


class MavlinkFleetPort:
    """The fleet over its links (``links[vehicle_id] = (link, sysid, compid)``)."""

    def __init__(self, links: Mapping[str, tuple[Any, int, int]], clock: Clock, timeout_s: float):
        self.links = dict(links)
        self.clock = clock
        self.timeout_s = timeout_s

    def telemetry(self, vehicle_id: str) -> Telemetry:
        link, sysid, compid = self.links[vehicle_id]
        return read_telemetry(link, sysid, compid, self.clock)

    def change_airspeed(self, vehicle_id: str, airspeed_ms: float) -> None:
        link, sysid, compid = self.links[vehicle_id]
        params = (0.0, float(airspeed_ms), -1.0, 0.0)  # airspeed, throttle unchanged
        result = command_result(
            link, sysid, compid, mavlink.MAV_CMD_DO_CHANGE_SPEED, params, self.timeout_s
        )
        if result != "ACCEPTED":
            raise LinkError(f"{vehicle_id}: DO_CHANGE_SPEED {airspeed_ms:g} m/s: {result}")

    def items_reached(self, vehicle_id: str) -> list[int]:
        return items_reached(*self.links[vehicle_id])


@dataclass(frozen=True)
class KeepRecord:
    """One vehicle's step of one round, as the keeper saw and answered it (``start --keep-log``):
    the UTC instant its telemetry was received, its schedule time on the fleet clock and the
    clock's rate, its plan time, the telemetry it acted on (airspeed and ground speed in the
    autopilot's convention as reported, its current item), its progress and schedule error, the
    law's floor and whether it held a limit, and the airspeed sent (None: nothing sent)."""

    id: str
    t_utc_s: float
    tau_s: float
    rate: float
    t_s: float
    mission_seq: int | None
    airspeed_ms: float | None
    groundspeed_ms: float | None
    wind_speed_ms: float | None
    s_m: float
    error_m: float
    floor_ms: float
    saturated: bool
    sent_ms: float | None
    note: str = ""


@dataclass
class _Vehicle:
    keeper: ScheduleKeeper
    state: KeeperState
    offset_s: float  # its T0 after the fleet's (plan seconds): its schedule time is tau - offset
    arrival_s: float
    row: KeepingRow
    finished: bool = False
    last: tuple[float, float, float] | None = None  # (t, s, ground speed) at the last fix
    finish: tuple[float, float] | None = None  # (t, metres past B's finish line) at the last fix
    done_at_s: float = math.nan  # when the keeper saw B passed (its mission moved on)
    crossed_s: float = math.nan  # when it crossed B's finish line, if before that


def keep_fleet_time(
    plan: FleetPlan,
    t0_utc_s: Mapping[str, float],
    port: FleetPort,
    clock: Clock,
    *,
    time_scale: float = 1.0,
    period_s: float = 1.0,
    on_rows: Callable[[list[KeepingRow]], None] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    airspeed_ranges: Mapping[str, tuple[float | None, float | None]] | None = None,
    shared_clock: ClockParams | None = SHARED_CLOCK,
    on_record: Callable[[KeepRecord], None] | None = None,
) -> list[KeepingRow]:
    """Keep every vehicle of ``t0_utc_s`` (its id -> the UTC instant of its plan's t = 0) on its
    schedule until each passed B (or was given up on), or ``should_stop()``. The final rows.

    ``airspeed_ranges``: each vehicle's own commandable range (fleet.keeper.keeper_for).
    ``shared_clock``: the fleet's one schedule clock (control.fleet_clock): every vehicle follows
    its schedule at the clock's time and rate, which slows (or hastens) all together when one of
    them cannot keep up inside its airspeed range, so the relative timing (and the planned
    separation) holds while the arrival moves; None: each vehicle keeps the plan's own time.
    """
    ranges = airspeed_ranges or {}
    t_ref = min(t0_utc_s.values(), default=0.0)
    fleet: dict[str, _Vehicle] = {}
    for vehicle_id, t0 in t0_utc_s.items():
        keeper = keeper_for(plan, vehicle_id, ranges.get(vehicle_id, (None, None)))
        nan = math.nan
        fleet[vehicle_id] = _Vehicle(
            keeper,
            keeper.initial(),
            (t0 - t_ref) * time_scale,
            keeper.trajectory.arrival_s,
            KeepingRow(vehicle_id, nan, nan, nan, nan, None, "before A"),
        )
    arrival = max((v.arrival_s + v.offset_s for v in fleet.values()), default=0.0)
    shared: ClockState | None = None
    min_rate = max_rate = 1.0
    report: ClockReport | None = None
    while not should_stop() and not all(v.finished for v in fleet.values()):
        started = clock.monotonic()
        t_fleet = (clock.time() - t_ref) * time_scale
        if shared_clock is None:
            tau, rate = t_fleet, 1.0
        else:
            shared = ClockState.start(t_fleet) if shared is None else shared
            report = _update_clock(shared_clock, shared, t_fleet, fleet, arrival)
            shared = report.state
            tau, rate = shared.tau_s, shared.rate
            min_rate, max_rate = min(min_rate, rate), max(max_rate, rate)
        for vehicle_id, v in fleet.items():
            if not v.finished:
                since = _since_round(t_ref, time_scale, t_fleet)
                record = _step(
                    vehicle_id, v, port, tau - v.offset_s, t_fleet - v.offset_s, rate, since
                )
                if on_record is not None and record is not None:
                    on_record(record)
        figures = dict(
            rate=rate,
            min_rate=min_rate,
            max_rate=max_rate,
            lag_s=0.0 if report is None else report.lag_s,
            arrival_deviation_s=0.0 if report is None else report.arrival_deviation_s,
        )
        for v in fleet.values():
            v.row = replace(v.row, **figures)  # type: ignore[arg-type]
        if on_rows is not None:
            on_rows([v.row for v in fleet.values()])
        if all(v.finished for v in fleet.values()):
            break
        round_end = started + period_s / time_scale
        while True:  # until the next round: undo each speed item the moment it runs
            for vehicle_id, v in fleet.items():
                if not v.finished:
                    _answer_items(vehicle_id, v, port, on_record, clock)
            left = round_end - clock.monotonic()
            if left <= 0:
                break
            clock.sleep(min(left, REACHED_POLL_S / time_scale))
    return [v.row for v in fleet.values()]


def _answer_items(
    vehicle_id: str,
    v: _Vehicle,
    port: FleetPort,
    on_record: Callable[[KeepRecord], None] | None,
    clock: Clock,
) -> None:
    """Each item the vehicle completed since the last look: where a DO_CHANGE_SPEED of its route
    just overwrote the keeper's airspeed, the keeper's command is sent again at once
    (control.keeper.ScheduleKeeper.on_item_reached)."""
    try:
        reached = port.items_reached(vehicle_id)
    except ClothoError:
        return
    for seq in reached:
        v.state, airspeed = v.keeper.on_item_reached(v.state, seq)
        note = "item reached"  # the item's passage alone, for the flight's record
        if airspeed is not None:
            note = "item undone"
            try:
                port.change_airspeed(vehicle_id, airspeed)
                v.row = replace(v.row, airspeed_ms=airspeed, commands=v.row.commands + 1)
            except ClothoError as exc:
                note += f" (not acknowledged: {exc})"
        if on_record is not None:
            st, nan = v.state, math.nan
            on_record(KeepRecord(
                vehicle_id, clock.time(), nan, v.row.rate, nan, seq, None, None, None, st.s_m,
                st.error_m, st.floor_ms, st.saturated, airspeed, note,
            ))  # fmt: skip


def _since_round(t_ref: float, time_scale: float, t_fleet: float) -> Callable[[float], float]:
    """Vehicle seconds from the round's instant ``t_fleet`` to a UTC instant."""
    return lambda utc_s: (utc_s - t_ref) * time_scale - t_fleet


def _update_clock(
    p: ClockParams, state: ClockState, t_s: float, fleet: Mapping[str, _Vehicle], arrival_s: float
) -> ClockReport:
    """The clock at ``t_s`` from every vehicle on its route (error, planned speed, the ground
    speeds it can fly now)."""
    vs = list(fleet.values())
    tau = state.tau_s + state.rate * max(t_s - state.t_s, 0.0)
    error = [v.state.error_m if math.isfinite(v.state.error_m) else 0.0 for v in vs]
    speed = [v.keeper.reference_speed_ms(v.state, tau - v.offset_s) for v in vs]
    bounds = [v.keeper.ground_bounds_ms(v.state) for v in vs]
    active = [not v.finished and not v.state.done and math.isfinite(v.state.error_m) for v in vs]
    return fleet_clock.update(
        p, state, t_s, error, speed, [b[0] for b in bounds], [b[1] for b in bounds],
        arrival_s, active,
    )  # fmt: skip


def _step(
    vehicle_id: str,
    v: _Vehicle,
    port: FleetPort,
    tau_s: float,
    t_s: float,
    rate: float,
    since_round_s: Callable[[float], float] = lambda _utc: 0.0,
) -> KeepRecord | None:
    """One vehicle's step at its schedule time ``tau_s`` (plan time ``t_s``) of this round, moved
    to the instant its telemetry was received (``since_round_s``: vehicle seconds from the
    round's instant to a UTC instant); its record (None: no telemetry)."""
    row = v.row
    try:
        telemetry = port.telemetry(vehicle_id)
    except ClothoError as exc:
        v.row = replace(row, t_s=t_s, state=f"no link: {exc}")
        return None
    shift = since_round_s(telemetry.t_utc_s)
    tau_s, t_s = tau_s + rate * shift, t_s + shift
    was_done = v.state.done
    v.state, airspeed = v.keeper.step(v.state, telemetry, tau_s, rate)
    sent, commands, note = row.airspeed_ms, row.commands, ""
    if airspeed is not None:
        try:
            port.change_airspeed(vehicle_id, airspeed)
            sent, commands = airspeed, commands + 1
        except ClothoError as exc:
            note = f" (not acknowledged: {exc})"
    st = v.state
    arrival_error = row.arrival_error_s
    crossed = _crossing(v, telemetry, t_s)
    near_b = math.isfinite(st.s_m) and st.s_m > v.keeper.track.length_m - NEAR_B_M
    if crossed is not None and not st.done and near_b:  # crossed before the mission moved on
        v.crossed_s = crossed
    if st.done and not was_done:
        v.done_at_s = t_s
        crossed = v.crossed_s if math.isfinite(v.crossed_s) else crossed
    elif not st.done and math.isfinite(st.s_m) and math.isfinite(st.error_m):
        ground = telemetry.groundspeed_ms
        v.last = (t_s, st.s_m, float(ground) if ground is not None else math.nan)
    if st.done and not math.isfinite(arrival_error):
        if crossed is not None:
            arrival_error = crossed - v.arrival_s
        elif t_s - v.done_at_s > FINISH_WAIT_S or v.finish is None:
            arrival_error = _passage_of_b(v, v.done_at_s) - v.arrival_s
    speed = float(v.keeper.trajectory.v_at(max(tau_s, 0.0)))
    if st.done and not math.isfinite(arrival_error):
        state = "passing B"
    elif st.done:
        state, v.finished = "passed B", True
    elif t_s > v.arrival_s + GIVE_UP_AFTER_S:
        state, v.finished = "gave up (B not reached)", True
    elif not math.isfinite(st.error_m):
        state = "before A"
    else:
        state = "saturated" if st.saturated else "keeping"
    v.row = replace(
        row, t_s=t_s, s_m=st.s_m, error_m=st.error_m, error_s=st.error_m / max(speed, 0.1),
        airspeed_ms=sent, state=state + note, commands=commands, arrival_error_s=arrival_error,
    )  # fmt: skip
    return KeepRecord(
        vehicle_id, telemetry.t_utc_s, tau_s, rate, t_s, telemetry.mission_seq,
        telemetry.airspeed_ms, telemetry.groundspeed_ms, telemetry.wind_speed_ms, st.s_m,
        st.error_m, st.floor_ms, st.saturated, airspeed, (state + note).strip(),
    )  # fmt: skip


def _crossing(v: _Vehicle, telemetry: Any, t_s: float) -> float | None:
    """When the vehicle crossed B's finish line between its last fix and this one (its own plan
    time, interpolated), or None; remembers this fix. The autopilot moves on to the item after B
    up to its acceptance radius before B: timed from that switch, or extrapolated from the last
    fix before it, an arrival was off by up to 1.6 s (SITL, case 3 in 10 m/s from 90)."""
    if telemetry.lat_deg is None or telemetry.lon_deg is None:
        return None
    k = v.keeper
    e, n, _ = k.frame.to_enu(telemetry.lat_deg, telemetry.lon_deg, k.home_amsl_m + k.altitude_m)
    past = k.track.past_b_m(float(e), float(n))
    before, v.finish = v.finish, (t_s, past)
    if before is None or past < 0.0 or before[1] >= 0.0 or t_s <= before[0]:
        return None
    t0, f0 = before
    return t0 + (t_s - t0) * (-f0) / (past - f0)


def _passage_of_b(v: _Vehicle, t_s: float) -> float:
    """When the vehicle passes B (its own plan time): from its last fix on the route, at its
    ground speed then (the autopilot moves on to the item after B up to its acceptance radius
    before B, so this can be after the step that saw it); the step's time when there is no fix
    (a vehicle first seen past B)."""
    if v.last is None:
        return t_s
    t, s, ground = v.last
    if not math.isfinite(ground) or ground < 1.0:
        return t_s
    return t + max(v.keeper.track.length_m - s, 0.0) / ground
