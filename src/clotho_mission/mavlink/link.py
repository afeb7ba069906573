"""MAVLink links: the only module that touches ``pymavlink.mavutil``.

A :class:`Link` wraps one pymavlink connection (``tcp:``, ``tcpin:``, ``udp:``, ``udpin:``,
``udpout:``, ``udpbcast:`` or a serial device) and adds what a fleet tool needs on top of it:

* MAVLink 2 always (needed for ``mission_type`` and signing);
* a background reader thread that demultiplexes incoming messages by their source
  ``(sysid, compid)``, so several vehicles behind one link (a shared radio, a router, one UDP port)
  each deliver only to the client that talks to them. Messages that carry a ``target_system`` /
  ``target_component`` addressed to somebody else are dropped on the spot (the MAVProxy #422 class
  of bug is a mission handled by the wrong party);
* typed send helpers that always name the target system and component;
* ``recv`` with a type filter, a source filter and a timeout measured on an injected clock;
* heartbeats (so ``udpin`` vehicles learn our address, and autopilots see a GCS);
* optional MAVLink 2 signing (:class:`SigningConfig`).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass
from typing import Any

from clotho_mission.errors import LinkError
from clotho_mission.mission.items import MissionItem

from .inbox import Inbox
from .signing import SignatureRefusals, SigningConfig, allow_all_unsigned, refused_frame

# pymavlink picks the wire protocol from this variable when it loads a dialect: MAVLink 2 is needed
# for mission_type and signing, so it is forced before mavutil is imported. set_dialect() below
# re-selects the v20 dialect in case somebody imported mavutil earlier without the variable.
# The dialect is ArduPilot's (ardupilotmega.xml includes common.xml): common decodes ArduPilot's
# own messages as UNKNOWN_<id>, so WIND (168), the autopilot's wind estimate, was never read.
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("ardupilotmega")
mavlink: Any = mavutil.mavlink

#: the component id ground stations use
DEFAULT_SOURCE_COMPONENT: int = mavlink.MAV_COMP_ID_MISSIONPLANNER
DEFAULT_SOURCE_SYSTEM = 255

_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
_POLL_S = 0.02  # reader thread select() timeout
_SCHEMES = ("tcp:", "tcpin:", "udp:", "udpin:", "udpout:", "udpbcast:")

Clock = Callable[[], float]
Message = Any  # a pymavlink MAVLink_message (untyped upstream)
__all__ = ["Link", "Peer", "SignatureRefusals", "SigningConfig", "discover", "mavlink", "open_link"]


@dataclass(frozen=True)
class Peer:
    """A MAVLink component seen through its HEARTBEAT."""

    sysid: int
    compid: int
    autopilot: int  # MAV_AUTOPILOT
    vehicle_type: int  # MAV_TYPE
    signed: bool = False  # its last heartbeat carried a MAVLink 2 signature (of any key)

    @property
    def autopilot_name(self) -> str:
        """Our short autopilot names: ardupilot, px4 or generic."""
        if self.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return "ardupilot"
        if self.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            return "px4"
        return "generic"

    @property
    def is_vehicle(self) -> bool:
        return self.autopilot != mavlink.MAV_AUTOPILOT_INVALID and self.vehicle_type not in (
            mavlink.MAV_TYPE_GCS,
            mavlink.MAV_TYPE_GIMBAL,
            mavlink.MAV_TYPE_ADSB,
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        )


@dataclass
class LinkStats:
    """Counters for diagnostics (read with :meth:`Link.stats`)."""

    received: int = 0
    sent: int = 0
    foreign_target: int = 0  # dropped: addressed to another system/component
    bad_data: int = 0  # unparsable or refused (bad/missing signature)


class Link:
    """One MAVLink connection shared by every client that talks through it (thread-safe).

    Build it with :func:`open_link`. Clients for several vehicles may share one Link; each calls
    :meth:`recv` with its vehicle's ``source_system`` / ``source_component`` and sees only that
    vehicle's messages.
    """

    def __init__(
        self,
        connection: Any,
        *,
        name: str,
        clock: Clock = time.monotonic,
        heartbeat_interval_s: float | None = 1.0,
    ) -> None:
        self._conn = connection
        self.name = name
        self.source_system: int = connection.source_system
        self.source_component: int = connection.source_component
        self._clock = clock
        self._heartbeat_interval_s = heartbeat_interval_s
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._inboxes: dict[tuple[int, int], Inbox] = {}  # unread, per source and type
        self._peers: dict[tuple[int, int], Peer] = {}
        self._refused: dict[tuple[int, int], SignatureRefusals] = {}
        self._stats = LinkStats()
        self._closed = False
        self._failure: BaseException | None = None
        self._next_heartbeat = 0.0
        self._reader = threading.Thread(target=self._read_loop, name=f"mavlink-{name}", daemon=True)
        self._reader.start()

    # ---- life cycle ---------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the reader and close the connection. Idempotent."""
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._cond.notify_all()
        if self._reader is not threading.current_thread():
            self._reader.join(timeout=2.0)
        try:
            self._conn.close()
        except OSError:
            pass

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def clock(self) -> float:
        """The link's clock (seconds, monotonic)."""
        return self._clock()

    def wait_activity(self, timeout_s: float) -> None:
        """Block until any message arrives (or ``timeout_s`` passes)."""
        with self._cond:
            if not self._closed:
                self._cond.wait(max(0.0, timeout_s))

    @property
    def closed(self) -> bool:
        return self._closed

    def stats(self) -> LinkStats:
        with self._cond:
            return LinkStats(**vars(self._stats))

    @property
    def signs_outgoing(self) -> bool:
        """Whether this link signs what it sends (MAVLink 2 signing set up)."""
        return bool(getattr(self._conn.mav.signing, "sign_outgoing", False))

    def signature_refusals(self) -> list[SignatureRefusals]:
        """Per source, the messages refused for their signature (see :meth:`_refuse`)."""
        with self._cond:
            return [self._refused[k] for k in sorted(self._refused)]

    @property
    def signing_counters(self) -> dict[str, int]:
        """pymavlink's signing counters (good/bad signatures, unsigned accepted, rejected)."""
        s = self._conn.mav.signing
        return {
            "goodsig": s.goodsig_count,
            "badsig": s.badsig_count,
            "unsigned": s.unsigned_count,
            "rejected": s.reject_count,
        }

    # ---- receiving ----------------------------------------------------------------------------

    def _read_loop(self) -> None:
        conn = self._conn
        try:
            while not self._closed:
                now = self._clock()
                if self._heartbeat_interval_s is not None and now >= self._next_heartbeat:
                    self._next_heartbeat = now + self._heartbeat_interval_s
                    self.send_heartbeat()
                msg = conn.recv_msg()
                if msg is None:
                    conn.select(_POLL_S)
                    continue
                self._dispatch(msg)
        except (OSError, EOFError, ValueError) as exc:  # socket closed under us, device gone
            if not self._closed:
                with self._cond:
                    self._failure = exc
                    self._cond.notify_all()

    def _dispatch(self, msg: Message) -> None:
        mtype = msg.get_type()
        with self._cond:
            if mtype == "BAD_DATA":
                self._stats.bad_data += 1
                self._refuse(msg)
                return
            self._stats.received += 1
            # Drop what is addressed to another party: 0 is broadcast.
            target_system = getattr(msg, "target_system", 0)
            target_component = getattr(msg, "target_component", 0)
            if target_system not in (0, self.source_system) or target_component not in (
                0,
                self.source_component,
            ):
                self._stats.foreign_target += 1
                return
            key = (msg.get_srcSystem(), msg.get_srcComponent())
            if mtype == "HEARTBEAT":
                raw = bytes(msg.get_msgbuf()[:3])  # signed on the wire, verified by us or not
                signed = len(raw) == 3 and raw[0] == 0xFD and bool(raw[2] & 1)
                self._peers[key] = Peer(key[0], key[1], msg.autopilot, msg.type, signed)
            inbox = self._inboxes.get(key)
            if inbox is None:
                inbox = self._inboxes[key] = Inbox()
            inbox.put(msg)
            self._cond.notify_all()

    def _refuse(self, msg: Message) -> None:
        """Count a frame refused for its signature under its source (see :func:`refused_frame`)."""
        frame = refused_frame(msg)
        if frame is not None:
            old = self._refused.get(frame[:2], SignatureRefusals(*frame[:2]))
            self._refused[frame[:2]] = old.plus(signed=frame[2])

    def recv(
        self,
        types: Collection[str],
        *,
        source_system: int,
        source_component: int,
        timeout_s: float,
        condition: Callable[[Message], bool] | None = None,
    ) -> Message | None:
        """The oldest waiting message of one of ``types`` from exactly that source, or None.

        Waits up to ``timeout_s`` (on the link's clock). Messages of other types stay queued.
        Raises LinkError when the connection has failed.
        """
        deadline = self._clock() + max(0.0, timeout_s)
        key = (source_system, source_component)
        with self._cond:
            while True:
                if self._failure is not None:
                    raise LinkError(f"{self.name}: connection failed: {self._failure}")
                if self._closed:
                    raise LinkError(f"{self.name}: link is closed")
                inbox = self._inboxes.get(key)
                msg = None if inbox is None else inbox.take(types, condition)
                if msg is not None:
                    return msg
                remaining = deadline - self._clock()
                if remaining <= 0:
                    return None
                # bounded wait so that an injected clock that jumps is noticed
                self._cond.wait(min(remaining, 0.1))

    def drain(
        self, *, source_system: int, source_component: int, types: Iterable[str] | None = None
    ) -> int:
        """Forget queued messages from one source (of ``types``, or all). Returns how many."""
        with self._cond:
            inbox = self._inboxes.get((source_system, source_component))
            return 0 if inbox is None else inbox.drain(types)

    def peers(self) -> list[Peer]:
        """Every component whose HEARTBEAT has been seen on this link, by (sysid, compid)."""
        with self._cond:
            return [self._peers[k] for k in sorted(self._peers)]

    def wait_heartbeat(
        self, *, source_system: int, source_component: int | None = None, timeout_s: float
    ) -> Peer | None:
        """Wait until a heartbeat of that system (and component) has been seen."""
        deadline = self._clock() + timeout_s
        with self._cond:
            while True:
                for (sysid, compid), peer in self._peers.items():
                    if sysid == source_system and source_component in (None, compid):
                        return peer
                remaining = deadline - self._clock()
                if remaining <= 0 or self._closed:
                    return None
                self._cond.wait(min(remaining, 0.1))

    # ---- sending ------------------------------------------------------------------------------

    def _send(self, name: str, *args: Any) -> None:
        if self._closed:
            raise LinkError(f"{self.name}: link is closed")
        with self._send_lock:
            try:
                getattr(self._conn.mav, name + "_send")(*args)
            except OSError as exc:
                raise LinkError(f"{self.name}: cannot send: {exc}") from exc
        with self._cond:
            self._stats.sent += 1

    def send_heartbeat(self) -> None:
        """A ground-station heartbeat (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID)."""
        self._send("heartbeat", mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def send_mission_count(
        self, target_system: int, target_component: int, count: int, mission_type: int = 0
    ) -> None:
        self._send("mission_count", target_system, target_component, count, mission_type)

    def send_mission_item_int(
        self, target_system: int, target_component: int, item: MissionItem
    ) -> None:
        self._send(
            "mission_item_int", target_system, target_component, item.seq, item.frame,
            item.command, int(item.current), int(item.autocontinue), item.param1, item.param2,
            item.param3, item.param4, item.x, item.y, item.z, item.mission_type,
        )  # fmt: skip

    def send_mission_request_list(
        self, target_system: int, target_component: int, mission_type: int = 0
    ) -> None:
        self._send("mission_request_list", target_system, target_component, mission_type)

    def send_mission_request_int(
        self, target_system: int, target_component: int, seq: int, mission_type: int = 0
    ) -> None:
        self._send("mission_request_int", target_system, target_component, seq, mission_type)

    def send_mission_ack(
        self, target_system: int, target_component: int, result: int, mission_type: int = 0
    ) -> None:
        self._send("mission_ack", target_system, target_component, result, mission_type)

    def send_mission_clear_all(
        self, target_system: int, target_component: int, mission_type: int = 0
    ) -> None:
        self._send("mission_clear_all", target_system, target_component, mission_type)

    def send_mission_set_current(self, target_system: int, target_component: int, seq: int) -> None:
        self._send("mission_set_current", target_system, target_component, seq)

    def send_command_long(
        self,
        target_system: int,
        target_component: int,
        command: int,
        params: tuple[float, ...] = (),
        confirmation: int = 0,
    ) -> None:
        p = tuple(params) + (0.0,) * (7 - len(params))
        if len(p) != 7:
            raise ValueError("COMMAND_LONG takes at most 7 params")
        self._send("command_long", target_system, target_component, command, confirmation, *p)

    def send_param_request_read(self, target_system: int, target_component: int, name: str) -> None:
        """PARAM_REQUEST_READ of one parameter by name (param_index -1)."""
        self._send("param_request_read", target_system, target_component, name.encode(), -1)

    def send_param_set(
        self, target_system: int, target_component: int, name: str, value: float
    ) -> None:
        """PARAM_SET of one REAL32 parameter (ArduPilot converts to the parameter's own type)."""
        self._send("param_set", target_system, target_component, name.encode(), value, _REAL32)

    def send_v2_extension(self, message_type: int, payload: bytes) -> None:
        """V2_EXTENSION to everybody (target 0: autopilots forward it on all their links)."""
        if len(payload) > 249:
            raise ValueError("a V2_EXTENSION payload has at most 249 bytes")
        self._send("v2_extension", 0, 0, 0, message_type, list(payload.ljust(249, b"\0")))

    def send_setup_signing(
        self, target_system: int, target_component: int, key: bytes, initial_timestamp: int
    ) -> None:
        """SETUP_SIGNING: hands the key to a vehicle. Only over a link you trust."""
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key has 32 bytes")
        self._send("setup_signing", target_system, target_component, key, initial_timestamp)


def open_link(
    connection: str,
    *,
    source_system: int = DEFAULT_SOURCE_SYSTEM,
    source_component: int = DEFAULT_SOURCE_COMPONENT,
    baud: int = 57600,
    signing: SigningConfig | None = None,
    heartbeat_interval_s: float | None = 1.0,
    clock: Clock = time.monotonic,
) -> Link:
    """Open a MAVLink 2 link from a pymavlink connection string.

    ``tcp:HOST:PORT`` (client), ``tcpin:HOST:PORT``, ``udpin:HOST:PORT`` / ``udp:HOST:PORT``
    (listen; the vehicle must send first), ``udpout:HOST:PORT`` (send first), ``udpbcast:``, or a
    serial device (``/dev/ttyUSB0``, ``COM3``; ``baud`` applies, or ``DEVICE,BAUD``). Raises
    LinkError when it cannot be opened.
    """
    if not 1 <= source_system <= 255 or not 0 <= source_component <= 255:
        raise LinkError(f"{connection}: source system/component out of range")
    device = connection.strip()
    if not device:
        raise LinkError("empty connection string")
    if not device.startswith(_SCHEMES):
        scheme = device.split(":", 1)[0]
        looks_serial = device.startswith(("/", "COM", "com")) or "," in device
        if ":" in device and not looks_serial and not device[1:2] == ":":
            raise LinkError(
                f"{connection}: unknown connection type {scheme!r}; expected one of "
                + ", ".join(s + "HOST:PORT" for s in _SCHEMES)
                + " or a serial device"
            )
        if "," in device:
            device, _, baud_text = device.partition(",")
            try:
                baud = int(baud_text)
            except ValueError as exc:
                raise LinkError(f"{connection}: baud rate {baud_text!r} is not a number") from exc
    try:
        conn = mavutil.mavlink_connection(
            device,
            baud=baud,
            source_system=source_system,
            source_component=source_component,
            autoreconnect=False,
            retries=1,  # one TCP connect attempt: no sleeping, no printing; callers retry
        )
    except Exception as exc:  # pymavlink raises anything from OSError to SerialException
        raise LinkError(f"{connection}: cannot open: {exc}") from exc
    if conn.WIRE_PROTOCOL_VERSION != "2.0":  # pragma: no cover - guarded by the import above
        conn.close()
        raise LinkError(f"{connection}: pymavlink did not select MAVLink 2")
    if signing is not None:
        conn.setup_signing(
            signing.key,
            sign_outgoing=True,
            allow_unsigned_callback=allow_all_unsigned if signing.allow_unsigned else None,
            initial_timestamp=signing.initial_timestamp,
            link_id=signing.link_id,
        )
    return Link(conn, name=connection, clock=clock, heartbeat_interval_s=heartbeat_interval_s)


def discover(
    link: Link, timeout_s: float, *, expect: int | None = None
) -> list[tuple[int, int, str]]:
    """Vehicles heard on a link: ``(sysid, compid, autopilot)`` from their heartbeats.

    Sends one heartbeat first (a ``udpin`` vehicle learns our address from it), then listens for up
    to ``timeout_s``, or until ``expect`` vehicles have been heard.
    """
    link.send_heartbeat()
    deadline = link.clock() + timeout_s
    while True:
        vehicles = [p for p in link.peers() if p.is_vehicle]
        if expect is not None and len(vehicles) >= expect:
            break
        remaining = deadline - link.clock()
        if remaining <= 0:
            break
        link.wait_activity(min(remaining, 0.1))
    return [(p.sysid, p.compid, p.autopilot_name) for p in vehicles]
