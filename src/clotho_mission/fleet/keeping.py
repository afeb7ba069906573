"""Keeping the fleet's time from the ground station (``start --keep-time``): one process, every
vehicle's schedule keeper, after the release until each vehicle passes B.

Every ``period_s`` (vehicle seconds) each vehicle still on its route is read (its latest
GLOBAL_POSITION_INT, VFR_HUD, WIND and MISSION_CURRENT, as the daemon reads its one vehicle), its
keeper (:mod:`clotho_mission.fleet.keeper`) steps at its plan time ``t_s = (now - T0) x
time_scale``, and an airspeed it returns is sent as MAV_CMD_DO_CHANGE_SPEED, acknowledged. A
vehicle whose link fails keeps its last command (the step is skipped and retried). Rows of each
vehicle's schedule error go to ``on_rows`` after every round, for the live table.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.control.keeper import KeeperState, ScheduleKeeper
from clotho_mission.control.telemetry import Telemetry
from clotho_mission.errors import ClothoError, LinkError
from clotho_mission.fleet.clock import Clock
from clotho_mission.fleet.keeper import keeper_for
from clotho_mission.formats.fleet_plan import FleetPlan

#: a vehicle still short of B this long (vehicle seconds) after its planned arrival is given up on
GIVE_UP_AFTER_S = 600.0


class FleetPort(Protocol):
    """What keeping time does with the vehicles (MAVLink below; the simulation in tests)."""

    def telemetry(self, vehicle_id: str) -> Telemetry: ...

    def change_airspeed(self, vehicle_id: str, airspeed_ms: float) -> None:
        """DO_CHANGE_SPEED, acknowledged; raises ClothoError otherwise."""
        ...


@dataclass(frozen=True)
class KeepingRow:
    """One vehicle's line of the live table."""

    id: str
    t_s: float  # plan time (s since T0)
    s_m: float  # progress along the planned path (NaN: not located)
    error_m: float  # schedule error (+ = behind; NaN: none yet)
    error_s: float  # the same in seconds at the planned speed
    airspeed_ms: float | None  # last airspeed sent (autopilot convention)
    state: str  # "before A", "keeping", "saturated", "passed B", "no link: ...", "gave up"
    commands: int = 0


def read_telemetry(link: Any, sysid: int, compid: int, clock: Clock) -> Telemetry:
    """The latest of each message the link holds from ``sysid``/``compid`` (no waiting)."""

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
    return Telemetry(
        t_utc_s=clock.time(),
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


@dataclass
class _Vehicle:
    keeper: ScheduleKeeper
    state: KeeperState
    t0_utc_s: float
    arrival_s: float
    row: KeepingRow
    finished: bool = False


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
) -> list[KeepingRow]:
    """Keep every vehicle of ``t0_utc_s`` (its id -> the UTC instant of its plan's t = 0) on its
    schedule until each passed B (or was given up on), or ``should_stop()``. The final rows."""
    fleet: dict[str, _Vehicle] = {}
    for vehicle_id, t0 in t0_utc_s.items():
        keeper = keeper_for(plan, vehicle_id)
        nan = math.nan
        fleet[vehicle_id] = _Vehicle(
            keeper,
            keeper.initial(),
            t0,
            keeper.trajectory.arrival_s,
            KeepingRow(vehicle_id, nan, nan, nan, nan, None, "before A"),
        )
    while not should_stop() and not all(v.finished for v in fleet.values()):
        started = clock.monotonic()
        for vehicle_id, v in fleet.items():
            if not v.finished:
                _step(vehicle_id, v, port, clock, time_scale)
        if on_rows is not None:
            on_rows([v.row for v in fleet.values()])
        if all(v.finished for v in fleet.values()):
            break
        clock.sleep(max(period_s / time_scale - (clock.monotonic() - started), 0.0))
    return [v.row for v in fleet.values()]


def _step(vehicle_id: str, v: _Vehicle, port: FleetPort, clock: Clock, time_scale: float) -> None:
    t_s = (clock.time() - v.t0_utc_s) * time_scale
    row = v.row
    try:
        telemetry = port.telemetry(vehicle_id)
    except ClothoError as exc:
        v.row = KeepingRow(vehicle_id, t_s, row.s_m, row.error_m, row.error_s,
                           row.airspeed_ms, f"no link: {exc}", row.commands)  # fmt: skip
        return
    v.state, airspeed = v.keeper.step(v.state, telemetry, t_s)
    sent, commands, note = row.airspeed_ms, row.commands, ""
    if airspeed is not None:
        try:
            port.change_airspeed(vehicle_id, airspeed)
            sent, commands = airspeed, commands + 1
        except ClothoError as exc:
            note = f" (not acknowledged: {exc})"
    st = v.state
    speed = float(v.keeper.trajectory.v_at(max(t_s, 0.0)))
    if st.done:
        state, v.finished = "passed B", True
    elif t_s > v.arrival_s + GIVE_UP_AFTER_S:
        state, v.finished = "gave up (B not reached)", True
    elif t_s < 0:
        state = "before A"
    else:
        state = "saturated" if st.saturated else "keeping"
    v.row = KeepingRow(
        vehicle_id, t_s, st.s_m, st.error_m, st.error_m / max(speed, 0.1), sent,
        state + note, commands,
    )  # fmt: skip
