"""The daemon's one vehicle over MAVLink: the only place where commands leave, each one logged.

One link is opened and kept for the daemon's life (a serial port cannot be opened twice); the
fleet's verified upload (:func:`~clotho_mission.fleet.runner.upload_fleet`) and release
(:func:`~clotho_mission.fleet.release.release_fleet`) borrow it through a one-vehicle fleet. A link
that failed is reopened on the next use. Every command sent is one JSON line in the command log:
the upload (with its verification), the release, airspeed changes, an abort's jump to the end
item, and the MAV_CMD_REQUEST_MESSAGE requests for MISSION_CURRENT / SYSTEM_TIME when the vehicle
does not stream them (ArduPlane streams both with SRn_EXT_STAT > 0).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.daemon.config import DaemonConfig
from clotho_mission.daemon.store import CommandLog
from clotho_mission.daemon.timekeeper import Telemetry
from clotho_mission.errors import ClothoError, LinkError
from clotho_mission.fleet.clock import Clock
from clotho_mission.fleet.keeping import command_result, items_reached, read_telemetry
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.fleet.release import PositionSource, ReleaseResult, release_fleet
from clotho_mission.fleet.runner import mission_client, upload_fleet

#: how long to listen for a streamed message before asking for it
STREAM_WAIT_S = 1.2


class VehiclePort(Protocol):
    """What the daemon does with its vehicle (the MAVLink one below; fakes in tests)."""

    def upload(self, mission: VehicleMission) -> str | None:
        """Upload, read back, compare. None when verified, else the reason."""
        ...

    def release(self, mission: VehicleMission, t0_utc_s: float, clock: Clock) -> ReleaseResult: ...

    def jump_to(self, seq: int, why: str) -> None:
        """DO_SET_MISSION_CURRENT ``seq`` (acknowledged); raises ClothoError when refused."""
        ...

    def change_airspeed(self, airspeed_ms: float) -> None: ...

    def current_seq(self) -> int | None:
        """The vehicle's current mission item (MISSION_CURRENT), None when it says nothing."""
        ...

    def items_reached(self) -> list[int]:
        """The mission items completed since the last call (MISSION_ITEM_REACHED; no waiting)."""
        ...

    def gps_time(self) -> tuple[float, float] | None:
        """(GPS UTC seconds from SYSTEM_TIME, host UTC seconds at reception), None without GPS time."""
        ...

    def telemetry(self) -> Telemetry: ...

    def close(self) -> None: ...


class _Borrowed:
    """The daemon's link lent to a fleet function: everything but close() is passed through."""

    def __init__(self, link: Any):
        self._link = link

    def __getattr__(self, name: str) -> Any:
        return getattr(self._link, name)

    def close(self) -> None:
        pass


class MavlinkVehicle:
    def __init__(
        self,
        config: DaemonConfig,
        log: CommandLog,
        clock: Clock,
        *,
        open_link: Callable[..., Any] | None = None,
        position_source: PositionSource | None = None,
        stream_wait_s: float = STREAM_WAIT_S,
    ):
        self.stream_wait_s = stream_wait_s
        self.config = config
        self.vehicle = config.vehicle
        self.log = log
        self.clock = clock
        self._open = open_link
        self._link: Any = None
        self._position_source = position_source

    # ---- the link -----------------------------------------------------------------------------

    def link(self) -> Any:
        if self._link is not None and not self._link.closed:
            return self._link
        if self._open is None:
            from clotho_mission.mavlink.link import open_link

            self._open = open_link
        self._link = self._open(self.vehicle.connection, clock=self.clock.monotonic)
        return self._link

    def _lend(self, *_args: Any, **_kwargs: Any) -> Any:
        return _Borrowed(self.link())

    def _record(self, command: str, **fields: Any) -> None:
        self.log.record(self.clock.time(), self.vehicle.id, command, **fields)

    def close(self) -> None:
        if self._link is not None:
            self._link.close()
            self._link = None

    # ---- commands -----------------------------------------------------------------------------

    def upload(self, mission: VehicleMission) -> str | None:
        (result,) = upload_fleet(
            self.config.fleet(), {self.vehicle.id: mission}, clock=self.clock, open_link=self._lend
        )
        self._record(
            "MISSION_UPLOAD",
            items=len(mission.items),
            verified=result.verified,
            error=result.error,
            incomplete_on_board=result.incomplete_on_board,
        )
        return None if result.verified else (result.error or "not verified")

    def release(self, mission: VehicleMission, t0_utc_s: float, clock: Clock) -> ReleaseResult:
        simultaneous = self.config.release_mode == "simultaneous"
        # a cancellation (abort) is raised out of the clock's sleep, before anything is sent
        (result,) = release_fleet(
            self.config.fleet(),
            {self.vehicle.id: mission},
            at_utc_s=t0_utc_s,
            clock=clock,
            open_link=self._lend,
            simultaneous=simultaneous,
            position_source=self._position_source,
        )
        self._record(
            "DO_SET_MISSION_CURRENT",
            purpose="release",
            mode=self.config.release_mode,
            seq=result.seq,
            t0_utc_s=t0_utc_s,
            sent_at_utc_s=result.sent_at_utc_s,
            predicted_a_utc_s=result.predicted_a_utc_s,
            acknowledged=result.acknowledged,
            error=result.error,
        )
        return result

    def jump_to(self, seq: int, why: str) -> None:
        error = None
        try:
            self._client().set_current(seq)
        except ClothoError as exc:
            error = str(exc)
            raise
        finally:
            self._record(
                "DO_SET_MISSION_CURRENT",
                purpose=why,
                seq=seq,
                acknowledged=error is None,
                error=error,
            )

    def change_airspeed(self, airspeed_ms: float) -> None:
        params = (0.0, float(airspeed_ms), -1.0, 0.0)  # airspeed, throttle unchanged, absolute
        result = self._command(mavlink.MAV_CMD_DO_CHANGE_SPEED, params)
        self._record("DO_CHANGE_SPEED", params=list(params), airspeed_ms=airspeed_ms, result=result)
        if result != "ACCEPTED":
            raise LinkError(f"{self.vehicle.id}: DO_CHANGE_SPEED {airspeed_ms:g} m/s: {result}")

    def _client(self) -> Any:
        return mission_client(
            self.link(), self.vehicle, int(self.vehicle.sysid or 1), self.clock, "generic"
        )

    def _command(self, command: int, params: tuple[float, ...]) -> str:
        sysid, compid = int(self.vehicle.sysid or 1), self.vehicle.compid
        return command_result(
            self.link(), sysid, compid, command, params, self.vehicle.link.timeout_s
        )

    # ---- reading ------------------------------------------------------------------------------

    def _read(self, name: str, message_id: int) -> Any:
        """The next ``name`` from the vehicle: streamed, else asked for once (and logged)."""
        link = self.link()
        sysid, compid = int(self.vehicle.sysid or 1), self.vehicle.compid
        link.drain(source_system=sysid, source_component=compid, types=(name,))
        msg = link.recv(
            (name,), source_system=sysid, source_component=compid, timeout_s=self.stream_wait_s
        )
        if msg is not None:
            return msg
        link.send_command_long(sysid, compid, mavlink.MAV_CMD_REQUEST_MESSAGE, (float(message_id),))
        self._record("REQUEST_MESSAGE", message=name)
        return link.recv(
            (name,),
            source_system=sysid,
            source_component=compid,
            timeout_s=self.vehicle.link.timeout_s,
        )

    def current_seq(self) -> int | None:
        msg = self._read("MISSION_CURRENT", mavlink.MAVLINK_MSG_ID_MISSION_CURRENT)
        return None if msg is None else int(msg.seq)

    def items_reached(self) -> list[int]:
        if self._link is None or self._link.closed:  # not reopened here: the step does that
            return []
        return items_reached(self._link, int(self.vehicle.sysid or 1), self.vehicle.compid)

    def gps_time(self) -> tuple[float, float] | None:
        msg = self._read("SYSTEM_TIME", mavlink.MAVLINK_MSG_ID_SYSTEM_TIME)
        received = self.clock.time()
        if msg is None or int(msg.time_unix_usec) == 0:
            return None  # no SYSTEM_TIME, or no GPS fix yet (ArduPilot sends 0)
        return int(msg.time_unix_usec) / 1e6, received

    def broadcast(self, message_type: int, payload: bytes) -> None:
        """V2_EXTENSION to every daemon of the fleet (through the autopilot's routing; not
        logged: it commands nothing)."""
        self.link().send_v2_extension(message_type, payload)

    def extensions(self) -> list[tuple[int, bytes]]:
        """Every V2_EXTENSION received from the other daemons since the last call, oldest first
        (they speak with this link's own ground ids: every daemon opens its link with them)."""
        link = self.link()
        got: list[tuple[int, bytes]] = []
        while True:
            msg = link.recv(("V2_EXTENSION",), source_system=link.source_system,
                            source_component=link.source_component, timeout_s=0)  # fmt: skip
            if msg is None:
                return got
            got.append((int(msg.message_type), bytes(msg.payload)))

    def telemetry(self) -> Telemetry:
        sysid, compid = int(self.vehicle.sysid or 1), self.vehicle.compid
        # a VehicleClock (beside a simulator at a speed-up) counts `scale` seconds per host second
        scale = float(getattr(self.clock, "scale", 1.0))
        return read_telemetry(self.link(), sysid, compid, self.clock, scale)
