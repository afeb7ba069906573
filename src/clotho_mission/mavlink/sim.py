"""Simulated vehicles: MAVSDK's MissionRawServer (a real, independent vehicle-side implementation).

Each simulated vehicle is a MAVSDK instance configured as an autopilot with its own system id and
a MissionRawServer. They run in child processes (at most 16 per process: more corrupt MAVSDK's
heap; a child can also be killed when MAVSDK hangs). MAVSDK is fed through a ``raw://``
connection: the child owns one loopback UDP socket per vehicle, passes received datagrams to MAVSDK
and sends MAVSDK's bytes back to whoever sent last (``udpin`` semantics: the ground side must send
first, which a :class:`~.link.Link` does with its heartbeat). Owning the socket lets a test make a
vehicle go silent on purpose.

The control channel is JSON lines on the child's stdin / stdout (MAVSDK's own log lines are sent
to /dev/null). Use :class:`SimulatedFleet`::

    with SimulatedFleet.start(3) as fleet:
        for v in fleet.vehicles:
            link = open_link(v.connection)
            ...
            v.stored_mission()  # what the vehicle has stored, straight from MAVSDK's callback

``python -m clotho_mission.mavlink.sim --serve --sysids 1,2`` is the child side.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import select
import socket
import subprocess
import sys
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import IO, Any

from clotho_mission.errors import LinkError
from clotho_mission.mission.items import MissionItem

from .lossy_proxy import LossyProxy, ProxyStats
from .sim_truth import DEFAULT_PARAMS, TruthResponder

__all__ = ["LossyProxy", "ProxyStats", "SimulatedFleet", "SimulatedVehicle", "StoredMission"]

MAX_VEHICLES_PER_PROCESS = 16
_READY_TIMEOUT_S = 20.0
_REPLY_TIMEOUT_S = 10.0
_MISSION_ITEM_INT_ID = 73

_FIELDS = (
    "seq",
    "frame",
    "command",
    "current",
    "autocontinue",
    "param1",
    "param2",
    "param3",
    "param4",
    "x",
    "y",
    "z",
    "mission_type",
)


def _item_from_row(row: Sequence[Any]) -> MissionItem:
    d = dict(zip(_FIELDS, row, strict=True))
    return MissionItem(
        seq=int(d["seq"]),
        frame=int(d["frame"]),
        command=int(d["command"]),
        current=bool(d["current"]),
        autocontinue=bool(d["autocontinue"]),
        param1=float(d["param1"]),
        param2=float(d["param2"]),
        param3=float(d["param3"]),
        param4=float(d["param4"]),
        x=int(d["x"]),
        y=int(d["y"]),
        z=float(d["z"]),
        mission_type=int(d["mission_type"]),
    )


# ---- parent side --------------------------------------------------------------------------------


@dataclass(frozen=True)
class StoredMission:
    """What MAVSDK last handed to the vehicle: result name of the transfer and the items."""

    result: str
    items: tuple[MissionItem, ...]
    uploads: int  # incoming-mission callbacks so far
    clears: int  # MISSION_CLEAR_ALL received so far
    current_seq: int | None


class _Host:
    """One child process hosting up to 16 vehicles, and its control channel."""

    def __init__(self, sysids: Sequence[int], compid: int, truth: dict[str, Any]) -> None:
        cmd = [
            sys.executable,
            "-m",
            "clotho_mission.mavlink.sim",
            "--serve",
            "--sysids",
            ",".join(str(s) for s in sysids),
            "--compid",
            str(compid),
            "--truth",
            json.dumps(truth),
        ]
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            bufsize=1,
        )
        self._lock = threading.Lock()
        ready = self._read(_READY_TIMEOUT_S)
        if not ready.get("ready"):
            self.kill()
            raise LinkError(f"simulated vehicles did not start: {ready}")
        self.vehicles: list[dict[str, int]] = ready["vehicles"]

    def _read(self, timeout_s: float) -> dict[str, Any]:
        out = self.proc.stdout
        assert out is not None
        ready, _, _ = select.select([out], [], [], timeout_s)
        line = out.readline() if ready else ""
        if not line:
            code = self.proc.poll()
            raise LinkError(f"simulated vehicle host is not answering (exit status {code})")
        reply: dict[str, Any] = json.loads(line)
        return reply

    def request(self, op: str, **args: Any) -> dict[str, Any]:
        with self._lock:
            if self.proc.poll() is not None:
                raise LinkError("simulated vehicle host has exited")
            stdin = self.proc.stdin
            assert stdin is not None
            stdin.write(json.dumps({"op": op, **args}) + "\n")
            stdin.flush()
            reply = self._read(_REPLY_TIMEOUT_S)
        if not reply.get("ok"):
            raise LinkError(f"simulated vehicle: {reply.get('error', reply)}")
        return reply

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.request("quit")
            except (LinkError, OSError, ValueError):
                pass
            try:
                self.proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                self.kill()
        for stream in (self.proc.stdin, self.proc.stdout):
            if stream is not None:
                stream.close()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5.0)


@dataclass(frozen=True)
class SimulatedVehicle:
    """One simulated vehicle: where to reach it, and how to ask it what it stored."""

    sysid: int
    compid: int
    port: int
    _host: _Host = field(repr=False, compare=False)

    @property
    def connection(self) -> str:
        """Connection string for :func:`~.link.open_link` (we send first, so udpout)."""
        return f"udpout:127.0.0.1:{self.port}"

    def state(self) -> StoredMission:
        r = self._host.request("mission", sysid=self.sysid)
        return StoredMission(
            result=r["result"],
            items=tuple(_item_from_row(row) for row in r["items"]),
            uploads=r["uploads"],
            clears=r["clears"],
            current_seq=r["current_seq"],
        )

    def stored_mission(self) -> tuple[MissionItem, ...]:
        """Items of the last mission MAVSDK stored (empty after a clear or before any upload)."""
        return self.state().items

    def silence(self, after_items: int = 0) -> None:
        """Stop answering (both ways) after ``after_items`` more MISSION_ITEM_INT have arrived."""
        self._host.request("silence", sysid=self.sysid, after_items=after_items)

    def resume(self) -> None:
        self._host.request("resume", sysid=self.sysid)

    def set_truth(self, params: dict[str, float] | None = None, home: Any = "keep") -> None:
        """Change parameters (by name) and/or the home ([lat, lon, alt AMSL] or None: no home)."""
        self._host.request("truth", sysid=self.sysid, params=params or {}, home=home)


class SimulatedFleet:
    """N simulated vehicles in child processes. Close it (or use ``with``) to stop them."""

    def __init__(self, hosts: list[_Host], vehicles: list[SimulatedVehicle]) -> None:
        self._hosts = hosts
        self.vehicles = vehicles

    @classmethod
    def start(
        cls,
        count: int | None = None,
        *,
        sysids: Sequence[int] | None = None,
        compid: int = 1,
        per_process: int = MAX_VEHICLES_PER_PROCESS,
        params: Mapping[int, Mapping[str, float]] | None = None,
        homes: Mapping[int, Sequence[float] | None] | None = None,
    ) -> SimulatedFleet:
        """Start ``count`` vehicles with system ids 1..count, or exactly ``sysids``.

        Each answers parameter requests (ArduPlane SITL's values, :mod:`.sim_truth`, updated by
        ``params[sysid]``) and HOME_POSITION requests (``homes[sysid]``: lat, lon, alt AMSL; none
        given: no home, as before a GPS fix). :meth:`SimulatedVehicle.set_truth` changes both.
        """
        ids = list(sysids) if sysids is not None else list(range(1, (count or 0) + 1))
        if not ids:
            raise ValueError("no simulated vehicles asked for")
        if len(set(ids)) != len(ids) or not all(1 <= s <= 254 for s in ids):
            raise ValueError("simulated system ids must be distinct and in 1..254")
        per_process = max(1, min(per_process, MAX_VEHICLES_PER_PROCESS))
        hosts: list[_Host] = []
        vehicles: list[SimulatedVehicle] = []
        try:
            for i in range(0, len(ids), per_process):
                chunk = ids[i : i + per_process]
                truth: dict[str, Any] = {
                    str(s): {"params": (params or {}).get(s, {}), "home": (homes or {}).get(s)}
                    for s in chunk
                }
                host = _Host(chunk, compid, truth)
                hosts.append(host)
                vehicles += [
                    SimulatedVehicle(v["sysid"], v["compid"], v["port"], host)
                    for v in host.vehicles
                ]
        except BaseException:
            for host in hosts:
                host.kill()
            raise
        return cls(hosts, vehicles)

    def close(self) -> None:
        for host in self._hosts:
            host.close()

    def kill(self) -> None:
        """Kill the child processes at once (a vehicle that vanishes)."""
        for host in self._hosts:
            host.kill()

    def __enter__(self) -> SimulatedFleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---- child side ---------------------------------------------------------------------------------


class _ServedVehicle:  # pragma: no cover - runs in the child process
    def __init__(self, sysid: int, compid: int, truth: dict[str, Any]) -> None:

        from mavsdk import ComponentType, Configuration, Mavsdk
        from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer

        self.sysid = sysid
        self.lock = threading.Lock()
        self.peer: tuple[str, int] | None = None
        self.silent = False
        self.silence_after: int | None = None
        self.result = "NONE"
        self.items: list[list[Any]] = []
        self.uploads = 0
        self.clears = 0
        self.current_seq: int | None = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        config = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
        config.system_id = sysid
        config.component_id = compid
        self.compid = config.component_id
        self.mavsdk = Mavsdk(config)
        self.mavsdk.add_any_connection("raw://")
        self.mavsdk.subscribe_raw_bytes_to_be_sent(self._outgoing)
        self.server = MissionRawServer(
            self.mavsdk.server_component_by_type(ComponentType.AUTOPILOT)
        )
        self.server.subscribe_incoming_mission(self._on_mission)
        self.server.subscribe_clear_all(self._on_clear)
        self.server.subscribe_current_item_changed(self._on_current)
        component = self.mavsdk.server_component_by_type(ComponentType.AUTOPILOT)
        self.truth = TruthResponder(component, sysid, self.compid)
        self.truth.update({**DEFAULT_PARAMS, **truth.get("params", {})}, truth.get("home"))

    def _outgoing(self, data: bytes) -> None:
        with self.lock:
            peer = None if self.silent else self.peer
        if peer is not None:
            try:
                self.sock.sendto(data, peer)
            except OSError:
                pass

    def incoming(self) -> None:
        data, addr = self.sock.recvfrom(65535)
        with self.lock:
            if self.silent:
                return
            self.peer = addr
            if (
                self.silence_after is not None
                and len(data) > 9
                and data[0] == 0xFD
                and int.from_bytes(data[7:10], "little") == _MISSION_ITEM_INT_ID
            ):
                self.silence_after -= 1
                if self.silence_after < 0:
                    self.silent = True
                    return
        replies = self.truth.intercept(data)
        for reply in replies or ():
            self.sock.sendto(reply, addr)
        if replies is None:
            self.mavsdk.pass_received_raw_bytes(data)

    def _on_mission(self, result: Any, plan: Any, _ud: Any) -> None:
        rows = [[getattr(it, f) for f in _FIELDS] for it in plan.mission_items]
        with self.lock:
            self.result = getattr(result, "name", str(result))
            self.items = rows
            self.uploads += 1

    def _on_clear(self, _mission_type: Any, _ud: Any) -> None:
        with self.lock:
            self.items = []
            self.clears += 1

    def _on_current(self, item: Any, _ud: Any) -> None:
        with self.lock:
            self.current_seq = int(item.seq)

    def state(self) -> dict[str, Any]:
        with self.lock:
            return {
                "result": self.result,
                "items": self.items,
                "uploads": self.uploads,
                "clears": self.clears,
                "current_seq": self.current_seq,
            }


def _json_safe(rows: list[list[Any]]) -> list[list[Any]]:
    """NaN travels as the JSON extension token NaN, which json.loads reads back."""
    return [
        [v if not (isinstance(v, float) and math.isinf(v)) else repr(v) for v in r] for r in rows
    ]


def _serve(sysids: list[int], compid: int, truth: dict[str, Any]) -> int:  # pragma: no cover
    # Our control channel keeps the real stdout; MAVSDK's console logging goes to /dev/null.
    control: IO[str] = os.fdopen(os.dup(1), "w", buffering=1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    vehicles = {s: _ServedVehicle(s, compid, truth.get(str(s), {})) for s in sysids}
    by_fd = {v.sock.fileno(): v for v in vehicles.values()}
    stop = threading.Event()

    def pump() -> None:
        while not stop.is_set():
            ready, _, _ = select.select(list(by_fd), [], [], 0.1)
            for fd in ready:
                try:
                    by_fd[fd].incoming()
                except OSError:
                    pass

    threading.Thread(target=pump, daemon=True).start()

    def reply(obj: dict[str, Any]) -> None:
        control.write(json.dumps(obj) + "\n")
        control.flush()

    reply(
        {
            "ok": True,
            "ready": True,
            "vehicles": [
                {"sysid": v.sysid, "compid": v.compid, "port": v.port} for v in vehicles.values()
            ],
        }
    )
    for line in sys.stdin:
        try:
            req = json.loads(line)
            op = req.get("op")
            if op == "quit":
                reply({"ok": True})
                break
            v = vehicles.get(int(req.get("sysid", -1)))
            if v is None:
                reply({"ok": False, "error": f"no vehicle with system id {req.get('sysid')}"})
            elif op == "mission":
                st = v.state()
                st["items"] = _json_safe(st["items"])
                reply({"ok": True, **st})
            elif op == "silence":
                with v.lock:
                    after = int(req.get("after_items", 0))
                    v.silent = after <= 0
                    v.silence_after = after - 1 if after > 0 else None
                reply({"ok": True})
            elif op == "truth":
                v.truth.update(req.get("params"), req.get("home", "keep"))
                reply({"ok": True})
            elif op == "resume":
                with v.lock:
                    v.silent, v.silence_after = False, None
                reply({"ok": True})
            else:
                reply({"ok": False, "error": f"unknown op {op!r}"})
        except Exception as exc:  # keep serving: the parent gets the error text
            reply({"ok": False, "error": f"{type(exc).__name__}: {exc}"})
    stop.set()
    # MAVSDK's destroy() can hang after a wedged transfer; the process is ending anyway.
    control.flush()
    os._exit(0)


def main(argv: Sequence[str] | None = None) -> int:  # pragma: no cover - child process
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--serve", action="store_true", required=True)
    parser.add_argument("--sysids", required=True, help="comma-separated system ids")
    parser.add_argument("--compid", type=int, default=1)
    parser.add_argument("--truth", default="{}", help="JSON: per sysid, params and home")
    args = parser.parse_args(argv)
    sysids = [int(s) for s in args.sysids.split(",") if s]
    if len(sysids) > MAX_VEHICLES_PER_PROCESS:
        parser.error(f"at most {MAX_VEHICLES_PER_PROCESS} vehicles per process")
    return _serve(sysids, args.compid, json.loads(args.truth))


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
