"""Flying simulated vehicles on loopback: the socket and clock adapter of :mod:`.sim_autopilot`.

:class:`FlyingFleet` runs one thread that steps the simulated fleet one navigation tick at a
time (deterministic steps of ``Airframe.dt_s``) paced to the host's monotonic clock at
``speedup`` vehicle seconds per host second, as ArduPlane SITL's ``--speedup`` does. When the
thread falls behind (a busy machine) it steps on until it has caught up, so vehicle time stays
``speedup x`` host time since the start and a ground side keeping time with ``--time-scale`` at
the same factor (``start``, :mod:`clotho_mission.fleet.release`) sees the vehicles where they
are. Each vehicle owns one loopback UDP socket and answers whoever sent last (``udpin`` on the
vehicle, so its connection string for the ground side is ``udpout:127.0.0.1:PORT``). A
broadcast from one vehicle's ground side (no target, or target 0: the daemons' shared clock) is
forwarded to the others' as ArduPilot's routing and a fleet radio network would. Each tick's
true position is recorded for the flown figures (:mod:`clotho_mission.sim.flown`).

Use it as a context manager::

    with FlyingFleet.start(specs, plan.frame, Wind.constant(6, 270), speedup=10) as fleet:
        connection = fleet.vehicles[0].connection
        ...
        track = fleet.track()
"""

from __future__ import annotations

import json
import os
import select
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.errors import LinkError
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.flown import FlownTrack
from clotho_mission.sim.wind import Wind

from .sim_autopilot import SimAutopilot, SimVehicleSpec

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

#: at most this many ticks are stepped before the sockets are served again
MAX_CATCH_UP_TICKS = 20
#: broadcasts ArduPilot's MAVLink_routing does not forward (HEARTBEAT it forwards its own way:
#: not modelled)
NOT_FORWARDED = frozenset({"HEARTBEAT", "RADIO", "RADIO_STATUS", "ADSB_VEHICLE", "BAD_DATA"})


@dataclass(frozen=True)
class FlyingVehicle:
    sysid: int
    compid: int
    port: int

    @property
    def connection(self) -> str:
        """The ground side's connection string (it sends first: udpout)."""
        return f"udpout:127.0.0.1:{self.port}"


class _Socket:
    def __init__(self, sysid: int) -> None:
        self.sysid = sysid
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = int(self.sock.getsockname()[1])
        self.peer: tuple[str, int] | None = None
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True


class FlyingFleet:
    """Simulated vehicles flying in a thread; see the module docstring."""

    def __init__(
        self,
        autopilot: SimAutopilot,
        speedup: float,
        *,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        if not speedup > 0:
            raise ValueError("speedup must be positive")
        self.autopilot = autopilot
        self.speedup = float(speedup)
        self._monotonic = monotonic
        self._sockets = [_Socket(s.sysid) for s in autopilot.specs]
        self.vehicles = [FlyingVehicle(s.sysid, autopilot.compid, k.port)
                         for s, k in zip(autopilot.specs, self._sockets, strict=True)]  # fmt: skip
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._log_t: list[float] = []
        self._log: list[NDArray[np.float64]] = []
        self._log_item: list[NDArray[np.int64]] = []
        self.error: BaseException | None = None
        self._record()
        self._start_mono = monotonic()
        if autopilot.epoch_utc_s is None:  # GPS time starts with the simulation's clock
            autopilot.epoch_utc_s = time.time()
        self._thread = threading.Thread(target=self._run, name="flying-fleet", daemon=True)
        self._thread.start()

    @classmethod
    def start(
        cls,
        specs: Sequence[SimVehicleSpec],
        frame: EnuFrame,
        wind: Wind | None = None,
        *,
        speedup: float = 10.0,
        params: Mapping[str, float] | None = None,
        airframe: Airframe | None = None,
        seed: int = 0,
        epoch_utc_s: float | None = None,
    ) -> FlyingFleet:
        """Vehicles whose GPS time starts at ``epoch_utc_s`` (default: the host's time when the
        simulation's clock starts)."""
        autopilot = SimAutopilot(
            specs, frame, wind, params=params, airframe=airframe, epoch_utc_s=epoch_utc_s, seed=seed
        )
        return cls(autopilot, speedup)

    # ---- what the tests and the faces read ------------------------------------------------------

    def now_s(self) -> float:
        """Vehicle time (s since the start)."""
        with self._lock:
            return self.autopilot.t_s

    def vehicle_time_of(self, host_utc_s: float) -> float:
        """The vehicle time at a host UTC instant (the ground's clock at ``--time-scale``)."""
        return (host_utc_s - self.epoch_utc_s) * self.speedup

    @property
    def epoch_utc_s(self) -> float:
        """Host UTC when vehicle time was 0 (also the GPS time then)."""
        return float(self.autopilot.epoch_utc_s or 0.0)

    def gps_utc_s(self) -> float:
        """The vehicles' GPS time now (SYSTEM_TIME)."""
        return self.epoch_utc_s + self.now_s()

    def track(self) -> FlownTrack:
        """Every tick's true positions so far."""
        with self._lock:
            return FlownTrack(
                tuple(s.sysid for s in self.autopilot.specs),
                np.asarray(self._log_t),
                np.asarray(self._log)[:, 0, :],
                np.asarray(self._log)[:, 1, :],
                np.asarray(self._log)[:, 2, :],
                np.asarray(self._log_item),
            )

    def wait_for(self, t_s: float, poll_s: float = 0.05) -> None:
        """Block until vehicle time reaches ``t_s`` (raises if the simulation died)."""
        while self.now_s() < t_s:
            if self.error is not None:
                raise RuntimeError(f"the simulated fleet stopped: {self.error!r}")
            time.sleep(poll_s)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for k in self._sockets:
            k.sock.close()

    def __enter__(self) -> FlyingFleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- the thread -----------------------------------------------------------------------------

    def _record(self) -> None:
        s = self.autopilot.state
        self._log_t.append(float(s.t_s))
        self._log.append(np.stack([s.east_m, s.north_m, s.up_m]))
        self._log_item.append(np.array(s.item, copy=True))

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._tick_until_now()
                self._serve(self._next_tick_wait_s())
        except BaseException as exc:  # the tests see it through wait_for / error
            self.error = exc

    def _tick_until_now(self) -> None:
        ap = self.autopilot
        target = (self._monotonic() - self._start_mono) * self.speedup
        for _ in range(MAX_CATCH_UP_TICKS):
            if ap.t_s + ap.dt_s > target + 1e-9:
                return
            with self._lock:
                ap.step()
                self._record()
                due = ap.due()
            for sysid, msgs in due.items():
                self._send(sysid, msgs)

    def _next_tick_wait_s(self) -> float:
        ap = self.autopilot
        due_at = self._start_mono + (ap.t_s + ap.dt_s) / self.speedup
        return max(0.0, due_at - self._monotonic())

    def _serve(self, timeout_s: float) -> None:
        socks = {k.sock.fileno(): k for k in self._sockets}
        ready, _, _ = select.select(list(socks), [], [], timeout_s)
        for fd in ready:
            k = socks[fd]
            while True:
                try:
                    data, addr = k.sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break
                k.peer = addr
                self._incoming(k, data)

    def _incoming(self, k: _Socket, data: bytes) -> None:
        try:
            msgs = k.parser.parse_buffer(data) or []
        except Exception:  # a corrupt datagram: dropped, as a vehicle would
            return
        for msg in msgs:
            target = getattr(msg, "target_system", None)
            if (target is None or int(target) == 0) and msg.get_type() not in NOT_FORWARDED:
                self._forward(k, msg)
            if target is None or int(target) not in (0, k.sysid):
                continue
            with self._lock:
                replies = self.autopilot.handle(k.sysid, msg)
            self._send(k.sysid, replies)

    def _forward(self, k: _Socket, msg: Any) -> None:
        """A broadcast from one vehicle's ground side, as ArduPilot's routing forwards it (its
        bytes as received) and the fleet's radio network carries it: to every other vehicle's
        ground side that has spoken (a route learned)."""
        data = bytes(msg.get_msgbuf())
        for other in self._sockets:
            if other is not k and other.peer is not None:
                try:
                    other.sock.sendto(data, other.peer)
                except OSError:
                    pass

    def _send(self, sysid: int, msgs: Sequence[Any]) -> None:
        k = self._sockets[self.autopilot.index[sysid]]
        if k.peer is None or not msgs:
            return
        for msg in msgs:
            try:
                k.sock.sendto(self.autopilot.pack(sysid, msg), k.peer)
            except OSError:
                pass


# ---- in a child process -------------------------------------------------------------------------


def _spec_json(
    specs: Sequence[SimVehicleSpec],
    frame: EnuFrame,
    wind: Wind | None,
    speedup: float,
    params: Mapping[str, float] | None,
    seed: int,
    epoch_utc_s: float | None,
) -> str:
    o = frame.origin
    bands = [] if wind is None else [[b.speed_ms, b.from_deg, b.below_m] for b in wind.bands]
    return json.dumps(
        {
            "vehicles": [
                [s.sysid, s.home.lat_deg, s.home.lon_deg, s.home.alt_m, s.hold_phase_deg]
                for s in specs
            ],
            "origin": [o.lat_deg, o.lon_deg, o.alt_m],
            "wind": bands,
            "gust": [0.0, 5.0] if wind is None else [wind.gust_sigma_ms, wind.gust_tau_s],
            "speedup": speedup,
            "params": dict(params or {}),
            "seed": seed,
            "epoch_utc_s": epoch_utc_s,
        }
    )


def _from_spec_json(text: str) -> FlyingFleet:  # pragma: no cover - runs in the child
    from clotho_mission.mission.items import Home
    from clotho_mission.scenario.model import Origin, WindBand

    d = json.loads(text)
    specs = [SimVehicleSpec(int(v[0]), Home(v[1], v[2], v[3]), float(v[4])) for v in d["vehicles"]]
    frame = EnuFrame(Origin(*d["origin"]))
    wind = Wind(tuple(WindBand(b[0], b[1], b[2]) for b in d["wind"]), *d["gust"])
    return FlyingFleet.start(
        specs, frame, wind, speedup=d["speedup"], params=d["params"], seed=d["seed"],
        epoch_utc_s=d["epoch_utc_s"],
    )  # fmt: skip


class FlyingFleetProcess:
    """The same fleet hosted in a child process (its own interpreter: the ground side's threads
    and the simulation do not share a GIL, and a test can kill either side). Same reading
    methods as :class:`FlyingFleet`; the control channel is JSON lines on the child's stdin /
    stdout."""

    def __init__(
        self,
        specs: Sequence[SimVehicleSpec],
        frame: EnuFrame,
        wind: Wind | None = None,
        *,
        speedup: float = 10.0,
        params: Mapping[str, float] | None = None,
        seed: int = 0,
        epoch_utc_s: float | None = None,
    ) -> None:
        self.speedup = float(speedup)
        spec = _spec_json(specs, frame, wind, speedup, params, seed, epoch_utc_s)
        cmd = [sys.executable, "-m", "clotho_mission.mavlink.sim_flight", "--serve"]
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1
        )
        self._lock = threading.Lock()
        try:
            ready = self._request({"op": "start", "spec": spec}, timeout_s=60.0)
        except BaseException:
            self.kill()
            raise
        self.vehicles = [FlyingVehicle(*v) for v in ready["vehicles"]]
        #: host UTC when vehicle time was 0, taken by the child when its clock started
        self.epoch_utc_s = float(ready["epoch_utc_s"])

    def _request(self, req: dict[str, Any], timeout_s: float = 30.0) -> dict[str, Any]:
        with self._lock:
            stdin, stdout = self.proc.stdin, self.proc.stdout
            if stdin is None or stdout is None or self.proc.poll() is not None:
                raise LinkError("the simulated fleet's process has exited")
            stdin.write(json.dumps(req) + "\n")
            stdin.flush()
            ready, _, _ = select.select([stdout], [], [], timeout_s)
            line = stdout.readline() if ready else ""
        if not line:
            raise LinkError(f"the simulated fleet is not answering (exit {self.proc.poll()})")
        reply: dict[str, Any] = json.loads(line)
        if not reply.get("ok"):
            raise LinkError(f"simulated fleet: {reply.get('error')}")
        return reply

    def now_s(self) -> float:
        return float(self._request({"op": "now"})["t_s"])

    def vehicle_time_of(self, host_utc_s: float) -> float:
        return (host_utc_s - self.epoch_utc_s) * self.speedup

    def gps_utc_s(self) -> float:
        return self.epoch_utc_s + self.now_s()

    def track(self) -> FlownTrack:
        r = self._request({"op": "track"}, timeout_s=60.0)
        pos = np.asarray(r["pos"], dtype=float).reshape(len(r["t_s"]), 3, -1)
        return FlownTrack(
            tuple(r["sysids"]), np.asarray(r["t_s"], dtype=float), pos[:, 0, :], pos[:, 1, :],
            pos[:, 2, :], np.asarray(r["item"], dtype=np.int64),
        )  # fmt: skip

    def wait_for(self, t_s: float, poll_s: float = 0.1) -> None:
        while self.now_s() < t_s:
            time.sleep(poll_s)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self._request({"op": "quit"}, timeout_s=5.0)
                self.proc.wait(timeout=5.0)
            except (LinkError, OSError, ValueError, subprocess.TimeoutExpired):
                self.kill()
        for stream in (self.proc.stdin, self.proc.stdout):
            if stream is not None:
                stream.close()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5.0)

    def __enter__(self) -> FlyingFleetProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _serve() -> int:  # pragma: no cover - the child process
    fleet: FlyingFleet | None = None

    def reply(obj: dict[str, Any]) -> None:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()

    for line in sys.stdin:
        try:
            req = json.loads(line)
            op = req.get("op")
            if op == "start":
                fleet = _from_spec_json(req["spec"])
                vehicles = [[v.sysid, v.compid, v.port] for v in fleet.vehicles]
                reply({"ok": True, "vehicles": vehicles, "epoch_utc_s": fleet.epoch_utc_s})
            elif fleet is None:
                reply({"ok": False, "error": "not started"})
            elif op == "now":
                if fleet.error is not None:
                    reply({"ok": False, "error": repr(fleet.error)})
                else:
                    reply({"ok": True, "t_s": fleet.now_s()})
            elif op == "track":
                tr = fleet.track()
                pos = np.stack([tr.east_m, tr.north_m, tr.up_m], axis=1)
                reply({"ok": True, "sysids": list(tr.sysids), "t_s": tr.t_s.tolist(),
                       "pos": np.round(pos, 3).ravel().tolist(), "item": tr.item.tolist()})  # fmt: skip
            elif op == "quit":
                fleet.close()
                reply({"ok": True})
                return 0
            else:
                reply({"ok": False, "error": f"unknown op {op!r}"})
        except Exception as exc:  # keep serving: the parent gets the error text
            reply({"ok": False, "error": f"{type(exc).__name__}: {exc}"})
    if fleet is not None:
        fleet.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_serve())
