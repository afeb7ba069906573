"""A small scripted vehicle-side peer for what MAVSDK does not do: ArduPilot's quirks, error ACKs.

It speaks real MAVLink 2 bytes (pymavlink's encoder and parser) over a real loopback UDP socket,
like ``udpin`` on a vehicle: it answers whoever sent last. Behaviour is chosen by a
:class:`Script`. What it stored is in ``stored`` (ArduPilot-style: item 0 is replaced by the
vehicle's home on read-back, frames 5/6/11 come back as 0/3/10, non-positional items with frame 0).
"""

from __future__ import annotations

import os
import select
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

POSITIONAL = {16, 17, 18, 19, 21, 22, 30, 31, 82, 84, 85, 92, 94, 179, 189, 191, 201}
FRAME_TO_NON_INT = {5: 0, 6: 3, 11: 10}


@dataclass
class Script:
    request_message: str = "MISSION_REQUEST"  # ArduPilot asks with the legacy message
    duplicate_requests: bool = False  # every request is sent twice (ArduPilot under load)
    invalid_sequence_ack: bool = True  # an item out of sequence gets ACK INVALID_SEQUENCE
    no_space_first: int = 0  # refuse the first N MISSION_COUNTs with NO_SPACE ("just booted")
    max_items: int = 655
    error_after_item: tuple[int, int] | None = None  # (seq, MAV_MISSION_RESULT): ACK it, abort
    deny_count: int | None = None  # answer MISSION_COUNT with this result
    ardupilot_readback: bool = True
    home: tuple[int, int, float] = (-353632610, 1491652300, 584.0)
    set_current_result: int | None = (
        None  # COMMAND_ACK result for DO_SET_MISSION_CURRENT; None: no ACK
    )
    answer_mission_set_current: bool = True
    silent_after_item: int | None = None  # stop answering once this seq arrived
    statustext_on_no_space: str = "Only 0 items are supported"
    drop_final_ack: bool = False  # store the mission but never send the final ACK (a lost ACK)
    give_up_after_item: int | None = None  # once: stop requesting after this seq (like MAVSDK)
    stale_request_before: int | None = None  # before requesting this seq, re-send an older request
    heartbeat: bool = False  # answer each ground heartbeat with an ArduPlane one
    # MAV_CMD_REQUEST_MESSAGE: MISSION_CURRENT from current_seq, SYSTEM_TIME from this (None: ignored)
    system_time_us: Callable[[], int] | None = None
    answer_request_message: bool = False
    # PARAM_REQUEST_READ by name answered ArduPilot-style (integers cast to float); None: ignored
    params: dict[str, float] | None = None
    integer_params: frozenset[str] = frozenset()
    ack_commands: tuple[int, ...] = ()  # COMMAND_LONGs answered ACCEPTED (recorded in events)


@dataclass
class Events:
    counts: int = 0
    requests_sent: list[int] = field(default_factory=list)
    items_received: list[int] = field(default_factory=list)
    acks_sent: list[int] = field(default_factory=list)
    foreign: int = 0  # messages addressed to another system
    mission_set_current: int = 0  # legacy MISSION_SET_CURRENT messages received
    requests_for: list[int] = field(default_factory=list)  # MAV_CMD_REQUEST_MESSAGE ids asked
    commands: list[tuple[int, list[float]]] = field(default_factory=list)  # ack_commands received


class ScriptedVehicle:
    def __init__(self, script: Script | None = None, *, sysid: int = 1, compid: int = 1) -> None:
        self.script = script or Script()
        self.sysid, self.compid = sysid, compid
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.peer: tuple[str, int] | None = None
        self.events = Events()
        self.stored: list[Any] = []  # MISSION_ITEM_INT messages as stored
        self.current_seq = 0
        self._incoming: list[Any] = []
        self._expect: int | None = None  # seq requested next during an upload
        self._count = 0
        self._silent = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def connection(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    # ---- wire --------------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        if self.peer is not None and not self._silent:
            self.sock.sendto(msg.pack(self.mav), self.peer)

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.sock], [], [], 0.05)
            if not ready:
                continue
            try:
                data, addr = self.sock.recvfrom(65535)
            except OSError:
                return
            self.peer = addr
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() != "BAD_DATA":
                    with self._lock:
                        self._handle(msg)

    # ---- behaviour ---------------------------------------------------------------------------
    def _request(self, seq: int) -> None:
        if self.script.request_message == "MISSION_REQUEST":
            msg = mavlink.MAVLink_mission_request_message(255, 190, seq, 0)
        else:
            msg = mavlink.MAVLink_mission_request_int_message(255, 190, seq, 0)
        self.events.requests_sent.append(seq)
        for _ in range(2 if self.script.duplicate_requests else 1):
            self.send(msg)

    def _ack(self, result: int) -> None:
        self.events.acks_sent.append(result)
        self.send(mavlink.MAVLink_mission_ack_message(255, 190, result, 0))

    def _handle(self, msg: Any) -> None:
        if self._silent:
            return
        ts = getattr(msg, "target_system", None)
        if ts is not None and ts not in (0, self.sysid):
            self.events.foreign += 1
            return
        t = msg.get_type()
        s = self.script
        if t == "HEARTBEAT" and s.heartbeat:
            self.send(
                mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3
                )
            )
        elif (
            t == "COMMAND_LONG"
            and msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE
            and s.answer_request_message
        ):
            self.events.requests_for.append(int(msg.param1))
            if int(msg.param1) == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
                self.send(
                    mavlink.MAVLink_mission_current_message(
                        self.current_seq, len(self.stored), 0, 0
                    )
                )
            elif int(msg.param1) == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME and s.system_time_us:
                self.send(mavlink.MAVLink_system_time_message(s.system_time_us(), 0))
            elif int(msg.param1) == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
                lat, lon, alt = s.home
                q = [1.0, 0.0, 0.0, 0.0]
                self.send(
                    mavlink.MAVLink_home_position_message(
                        lat, lon, int(alt * 1000), 0, 0, 0, q, 0, 0, 0
                    )
                )
        elif t == "PARAM_REQUEST_READ" and s.params is not None:
            name = msg.param_id.decode() if isinstance(msg.param_id, bytes) else msg.param_id
            name = name.rstrip("\x00")
            if name in s.params:
                kind = (
                    mavlink.MAV_PARAM_TYPE_INT16
                    if name in s.integer_params
                    else mavlink.MAV_PARAM_TYPE_REAL32
                )
                self.send(
                    mavlink.MAVLink_param_value_message(
                        name.encode(), float(s.params[name]), kind, len(s.params), 65535
                    )
                )
        elif t == "COMMAND_LONG" and msg.command in s.ack_commands:
            self.events.commands.append((int(msg.command), [msg.param1, msg.param2, msg.param3]))
            self.send(
                mavlink.MAVLink_command_ack_message(
                    msg.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 255, 190
                )
            )
        elif t == "MISSION_COUNT":
            self.events.counts += 1
            if s.no_space_first > 0:
                s.no_space_first -= 1
                self.send(mavlink.MAVLink_statustext_message(6, s.statustext_on_no_space.encode()))
                self._ack(mavlink.MAV_MISSION_NO_SPACE)
                return
            if s.deny_count is not None:
                self._ack(s.deny_count)
                return
            if msg.count > s.max_items:
                self._ack(mavlink.MAV_MISSION_NO_SPACE)
                return
            self.stored = []  # ArduPilot truncates here
            self._incoming = []
            self._count = msg.count
            self._expect = 0
            self._request(0)
        elif t == "MISSION_ITEM_INT" and self._expect is not None:
            self.events.items_received.append(msg.seq)
            if msg.seq != self._expect:
                if s.invalid_sequence_ack:
                    self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE)
                return
            if s.silent_after_item is not None and msg.seq >= s.silent_after_item:
                self._silent = True
                return
            self._incoming.append(msg)
            self.stored = list(self._incoming)  # partial mission on board, like ArduPilot
            if s.error_after_item is not None and msg.seq == s.error_after_item[0]:
                self._expect = None
                self._ack(s.error_after_item[1])
                return
            self._expect += 1
            if self._expect == self._count:
                self._expect = None
                if not s.drop_final_ack:
                    self._ack(mavlink.MAV_MISSION_ACCEPTED)
            elif s.give_up_after_item is not None and msg.seq == s.give_up_after_item:
                s.give_up_after_item = None
                self._expect = None  # silently abandons the transfer; a new COUNT restarts it
            else:
                if s.stale_request_before is not None and self._expect == s.stale_request_before:
                    self._request(self._expect - 3)
                self._request(self._expect)
        elif t == "MISSION_REQUEST_LIST":
            self.send(mavlink.MAVLink_mission_count_message(255, 190, len(self.stored), 0))
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if 0 <= msg.seq < len(self.stored):
                self.send(self._readback(self.stored[msg.seq]))
        elif t == "MISSION_CLEAR_ALL":
            self.stored = []
            self._ack(mavlink.MAV_MISSION_ACCEPTED)
        elif t == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            if s.set_current_result is None:
                return
            if s.set_current_result == mavlink.MAV_RESULT_ACCEPTED:
                self.current_seq = int(msg.param1)
            self.send(
                mavlink.MAVLink_command_ack_message(
                    msg.command, s.set_current_result, 0, 0, 255, 190
                )
            )
        elif t == "MISSION_SET_CURRENT" and s.answer_mission_set_current:
            self.events.mission_set_current += 1
            self.current_seq = msg.seq
            self.send(mavlink.MAVLink_mission_current_message(msg.seq, len(self.stored), 0, 0))

    def _readback(self, m: Any) -> Any:
        frame, x, y, z = m.frame, m.x, m.y, m.z
        p = [m.param1, m.param2, m.param3, m.param4]
        autocontinue = m.autocontinue
        if self.script.ardupilot_readback:
            autocontinue = 1
            if m.seq == 0:
                frame, x, y, z = 0, *self.script.home
                p = [0.0, 0.0, 0.0, 0.0]
            elif m.command in POSITIONAL:
                frame = FRAME_TO_NON_INT.get(frame, frame)
            else:
                frame = 0
        return mavlink.MAVLink_mission_item_int_message(
            255, 190, m.seq, frame, m.command, 0, autocontinue, *p, x, y, z, 0
        )

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()

    def __enter__(self) -> ScriptedVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
