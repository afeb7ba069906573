"""Run ArduPlane SITL instances for the SITL tests, and measure what they flew.

The binary is whatever ``ARDUPILOT_SITL`` names (the project ships none and builds none). Each
instance runs in its own temporary working directory (it writes eeprom.bin, logs/, terrain/
there), in its own process group so that teardown reaches every child, with ``-w`` (wiped
parameters and mission), a distinct ``--sysid``, ``--speedup`` and ``--home``. Its MAVLink ports
are TCP 5760 + 10*I (SERIAL0, the firmware waits for this client), 5762 + 10*I (SERIAL1) and
5763 + 10*I (SERIAL2); every connection goes to 127.0.0.1.

Everything that talks MAVLink goes through the project's own ``clotho_mission.mavlink.link``.
The metric functions at the end are pure numpy and are tested without a binary
(test_sitl_metrics.py).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import socket
import subprocess
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clotho_mission.errors import ClothoError
from clotho_mission.mavlink.link import Link, mavlink, open_link
from clotho_mission.safety.separation import closest_approaches

#: ArduPlane's built-in copy of Tools/autotest/models/plane.parm
ROMFS_PLANE_DEFAULTS = "@ROMFS/models/plane.parm"
LOCALHOST = "127.0.0.1"

#: ArduPlane custom modes (ArduPlane/mode.h)
PLANE_MODE_MANUAL = 0
PLANE_MODE_AUTO = 10

MSG_GLOBAL_POSITION_INT = 33
MSG_MISSION_CURRENT = 42

#: a wall-clock poll step for waiting on real processes and sockets (not a timing assumption)
_POLL_S = 0.1


class SitlError(RuntimeError):
    """The simulator did not come up or did not do what the test needed."""


# ---------------------------------------------------------------------------------------------
# configuration from the environment


def defaults_argument() -> str:
    """``--defaults`` for plane: ARDUPILOT_SITL_DEFAULTS, else the binary's built-in plane.parm."""
    return os.environ.get("ARDUPILOT_SITL_DEFAULTS") or ROMFS_PLANE_DEFAULTS


def speedup() -> int:
    """Simulation speed-up (ARDUPILOT_SITL_SPEEDUP, default 10)."""
    return int(os.environ.get("ARDUPILOT_SITL_SPEEDUP", "10"))


# ---------------------------------------------------------------------------------------------
# ports


def instance_ports(index: int) -> dict[str, int]:
    """Every port an instance ``-I index`` binds (TCP serial ports, UDP RC input)."""
    return {
        "serial0": 5760 + 10 * index,
        "serial1": 5762 + 10 * index,
        "serial2": 5763 + 10 * index,
        "rcin": 5501 + 10 * index,
    }


def _port_free(port: int, kind: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind((LOCALHOST, port))
        except OSError:
            return False
    return True


def non_loopback_listeners(ports: Sequence[int], proc_net: Path = Path("/proc/net")) -> list[str]:
    """Sockets listening on ``ports`` bound to anything but 127.0.0.1 (Linux /proc/net).

    A stock SITL binds its TCP serial ports and its UDP RC input to every interface; the tests
    only ever connect to 127.0.0.1, and warn when the binary listens more widely.
    """
    wanted = set(ports)
    found: list[str] = []
    for proto in ("tcp", "udp"):
        try:
            lines = (proc_net / proto).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            address, port_hex = fields[1].split(":")
            listening = proto == "udp" or fields[3] == "0A"  # TCP_LISTEN
            if listening and int(port_hex, 16) in wanted and address != "0100007F":
                ip = ".".join(str(int(address[i : i + 2], 16)) for i in (6, 4, 2, 0))
                found.append(f"{proto} {ip}:{int(port_hex, 16)}")
    return found


def free_instance_indices(count: int, first: int = 0, last: int = 200) -> list[int]:
    """``count`` instance indices whose ports are free now (other runs may use the low ones)."""
    found: list[int] = []
    for index in range(first, last):
        ports = instance_ports(index)
        tcp_ok = all(
            _port_free(ports[k], socket.SOCK_STREAM) for k in ("serial0", "serial1", "serial2")
        )
        if tcp_ok and _port_free(ports["rcin"], socket.SOCK_DGRAM):
            found.append(index)
            if len(found) == count:
                return found
    raise SitlError(f"no {count} free SITL instance indices in {first}..{last}")


# ---------------------------------------------------------------------------------------------
# one instance


@dataclass(frozen=True)
class HomeLocation:
    """Where the simulated aircraft starts: WGS84 degrees, AMSL metres, compass heading."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    heading_deg: float = 0.0

    def argument(self) -> str:
        return f"{self.lat_deg:.8f},{self.lon_deg:.8f},{self.alt_m:.2f},{self.heading_deg:.1f}"


@dataclass
class SitlInstance:
    """One running ArduPlane SITL process and its control link (SERIAL0)."""

    binary: Path
    index: int
    sysid: int
    home: HomeLocation
    workdir: Path
    process: subprocess.Popen[bytes] | None = None
    control: Link | None = None
    launches: int = 0
    extra_links: list[Link] = field(default_factory=list)

    def connection(self, serial: int = 0) -> str:
        """pymavlink connection string of SERIALn (0, 1 or 2) on loopback."""
        return f"tcp:{LOCALHOST}:{instance_ports(self.index)[f'serial{serial}']}"

    @property
    def log_path(self) -> Path:
        return self.workdir / f"sitl-{self.launches}.log"

    def command(self) -> list[str]:
        return [
            str(self.binary),
            "--model",
            "plane",
            "--speedup",
            str(speedup()),
            f"-I{self.index}",
            "--home",
            self.home.argument(),
            "--defaults",
            defaults_argument(),
            "-w",
            "--sysid",
            str(self.sysid),
        ]

    def log_tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return "(no log)"
        return "\n".join(text.splitlines()[-lines:])

    # ---- life cycle ---------------------------------------------------------------------------

    def _launch(self) -> None:
        self.launches += 1
        log = open(self.log_path, "wb")  # noqa: SIM115 - handed to the child, closed below
        try:
            self.process = subprocess.Popen(
                self.command(),
                cwd=self.workdir,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # own process group: teardown kills every child
            )
        except OSError as exc:  # e.g. not a binary for this machine
            raise SitlError(f"cannot run {self.binary}: {exc}") from exc
        finally:
            log.close()

    def _connect(self, timeout_s: float) -> Link:
        """Open SERIAL0 once the process listens; SITL's clock starts on this connection."""
        deadline = time.monotonic() + timeout_s
        last: Exception | None = None
        while time.monotonic() < deadline:
            if self.process is None or self.process.poll() is not None:
                raise SitlError(f"instance {self.index} exited during start-up")
            try:
                return open_link(self.connection(0))
            except ClothoError as exc:  # refused until the port listens
                last = exc
            time.sleep(_POLL_S)
        raise SitlError(f"instance {self.index}: SERIAL0 never accepted a connection ({last})")

    def start(self, heartbeat_timeout_s: float = 20.0, attempts: int = 3) -> None:
        """Launch and wait for the first heartbeat; relaunch after a silent exit or silence.

        About 1 launch in 60 exits silently during start-up (shared/reference/autopilot-sitl.md), so
        a launch that gives no heartbeat within ``heartbeat_timeout_s`` (wall) is retried.
        """
        problems: list[str] = []
        for _ in range(attempts):
            self._launch()
            try:
                link = self._connect(heartbeat_timeout_s)
                peer = link.wait_heartbeat(source_system=self.sysid, timeout_s=heartbeat_timeout_s)
                if peer is not None:
                    self.control = link
                    wide = non_loopback_listeners(list(instance_ports(self.index).values()))
                    if wide:
                        warnings.warn(
                            f"SITL instance {self.index} listens beyond loopback: {wide}",
                            stacklevel=2,
                        )
                    return
                link.close()
                problems.append(f"launch {self.launches}: no heartbeat from sysid {self.sysid}")
            except SitlError as exc:
                if self.process is None:  # it could not even be started: retrying won't help
                    raise
                problems.append(f"launch {self.launches}: {exc}")
            problems.append(self.log_tail(5))
            self.stop()
        raise SitlError(f"instance {self.index} did not come up:\n" + "\n".join(problems))

    def open_extra(self, serial: int, timeout_s: float = 10.0) -> Link:
        """A further link on SERIAL1/2 (closed by :meth:`stop`)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                link = open_link(self.connection(serial))
                break
            except ClothoError as exc:
                if time.monotonic() > deadline:
                    raise SitlError(f"instance {self.index}: SERIAL{serial}: {exc}") from exc
                time.sleep(_POLL_S)
        self.extra_links.append(link)
        return link

    def stop(self) -> None:
        """Close links and end the process group: SIGTERM, then SIGKILL. Idempotent."""
        for link in [*self.extra_links, *([self.control] if self.control else [])]:
            with contextlib.suppress(Exception):
                link.close()
        self.extra_links.clear()
        self.control = None
        proc, self.process = self.process, None
        if proc is None:
            return
        for sig, wait_s in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if proc.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=wait_s)

    # ---- commands over the control link ------------------------------------------------------

    def _link(self) -> Link:
        if self.control is None:
            raise SitlError(f"instance {self.index} is not running")
        return self.control

    def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        timeout_s: float = 3.0,
        link: Link | None = None,
    ) -> int | None:
        """COMMAND_LONG and its COMMAND_ACK result (None: no answer within ``timeout_s`` wall)."""
        link = link or self._link()
        link.drain(source_system=self.sysid, source_component=1, types=("COMMAND_ACK",))
        link.send_command_long(self.sysid, 1, command, tuple(float(p) for p in params))
        msg = link.recv(
            ("COMMAND_ACK",),
            source_system=self.sysid,
            source_component=1,
            timeout_s=timeout_s,
            condition=lambda m: int(m.command) == command,
        )
        return None if msg is None else int(msg.result)

    def set_message_interval(
        self, message_id: int, rate_hz: float, link: Link | None = None
    ) -> None:
        """Stream a message on that link (the rate is in simulated time)."""
        result = self.command_long(
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (message_id, 1e6 / rate_hz), link=link
        )
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise SitlError(f"instance {self.index}: SET_MESSAGE_INTERVAL {message_id}: {result}")

    def set_mode(self, custom_mode: int, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        while time.monotonic() < deadline:
            if self.command_long(mavlink.MAV_CMD_DO_SET_MODE, (flag, custom_mode)) == 0:
                return
            time.sleep(_POLL_S)
        raise SitlError(f"instance {self.index}: mode {custom_mode} refused")

    def arm(self, timeout_s: float = 90.0) -> float:
        """Arm, retrying while pre-arm checks fail (about 24 s of sim time after boot).

        Returns the wall seconds it took. The last STATUSTEXT is in the error when it never arms.
        """
        start = time.monotonic()
        link = self._link()
        said = ""
        while time.monotonic() - start < timeout_s:
            result = self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
            if result == mavlink.MAV_RESULT_ACCEPTED:
                return time.monotonic() - start
            while (
                msg := link.recv(
                    ("STATUSTEXT",), source_system=self.sysid, source_component=1, timeout_s=0
                )
            ) is not None:
                said = str(msg.text)
            # retry about once a simulated second; the ack itself took up to 3 s wall
            time.sleep(max(_POLL_S, 1.0 / speedup()))
        raise SitlError(f"instance {self.index} did not arm in {timeout_s} s: last said {said!r}")


@contextlib.contextmanager
def sitl_fleet(
    binary: Path, homes: Sequence[HomeLocation], workroot: Path, first_sysid: int = 1
) -> Iterator[list[SitlInstance]]:
    """Start one instance per home (sysids first_sysid, first_sysid+1, ...); always tear down."""
    indices = free_instance_indices(len(homes))
    instances: list[SitlInstance] = []
    try:
        for i, (index, home) in enumerate(zip(indices, homes, strict=True)):
            workdir = workroot / f"sitl{i}"
            workdir.mkdir(parents=True, exist_ok=True)
            instance = SitlInstance(binary, index, first_sysid + i, home, workdir)
            instances.append(instance)
            instance.start()
        yield instances
    finally:
        for instance in instances:
            instance.stop()


def write_fleet_file(
    path: Path, vehicle_ids: Sequence[str], fleet: Sequence[SitlInstance], scenario: Path
) -> Path:
    """A fleet file naming one SITL instance (SERIAL1, loopback) per vehicle of ``scenario``."""
    lines = ["# written by the SITL tests", f'scenario: "{scenario}"', "vehicles:"]
    for vehicle_id, instance in zip(vehicle_ids, fleet, strict=True):
        lines.append(
            f'  {vehicle_id}: {{connection: "{instance.connection(1)}", '
            f"sysid: {instance.sysid}, autopilot: ardupilot}}"
        )
    lines.append("link: {timeout_s: 1.5, retries: 5}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# recording


@dataclass
class Track:
    """Positions of one vehicle: wall time (time.time), sim time (s since boot), lat/lon, rel alt,
    3-D ground speed and vertical speed (down +); with ``hud``, VFR_HUD rows (sim time of the
    position before it, airspeed, throttle %)."""

    wall_s: list[float] = field(default_factory=list)
    sim_s: list[float] = field(default_factory=list)
    lat_deg: list[float] = field(default_factory=list)
    lon_deg: list[float] = field(default_factory=list)
    alt_rel_m: list[float] = field(default_factory=list)
    speed_ms: list[float] = field(default_factory=list)
    vz_ms: list[float] = field(default_factory=list)
    hud: list[tuple[float, float, float]] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=float) for k, v in vars(self).items()}

    def sim_at_wall(self, wall_s: float) -> float:
        """The vehicle's sim time at a wall instant (linear interpolation of the samples)."""
        if not self.wall_s:
            raise SitlError("no position samples recorded")
        return float(np.interp(wall_s, self.wall_s, self.sim_s))


class PositionRecorder:
    """Records GLOBAL_POSITION_INT of one vehicle from its own link (SERIAL2) in a thread, and
    VFR_HUD too when ``hud``."""

    def __init__(self, link: Link, sysid: int, hud: bool = False) -> None:
        self.link = link
        self.sysid = sysid
        self.types = ("GLOBAL_POSITION_INT", "VFR_HUD") if hud else ("GLOBAL_POSITION_INT",)
        self.track = Track()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name=f"record-{sysid}", daemon=True)

    def start(self) -> PositionRecorder:
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.link.recv(
                    self.types,
                    source_system=self.sysid,
                    source_component=1,
                    timeout_s=0.2,
                )
            except ClothoError:
                return
            if msg is None:
                continue
            with self._lock:
                t = self.track
                if msg.get_type() == "VFR_HUD":
                    if t.sim_s:
                        t.hud.append((t.sim_s[-1], float(msg.airspeed), float(msg.throttle)))
                    continue
                t.wall_s.append(time.time())
                t.sim_s.append(msg.time_boot_ms / 1000.0)
                t.lat_deg.append(msg.lat / 1e7)
                t.lon_deg.append(msg.lon / 1e7)
                t.alt_rel_m.append(msg.relative_alt / 1000.0)
                t.speed_ms.append(math.sqrt(msg.vx**2 + msg.vy**2 + msg.vz**2) / 100.0)
                t.vz_ms.append(msg.vz / 100.0)
            # other messages stay in the link's bounded per-source queue, whose oldest fall off

    def latest(self) -> tuple[float, float, float, float] | None:
        """(sim_s, lat, lon, rel_alt) of the newest sample."""
        with self._lock:
            t = self.track
            if not t.sim_s:
                return None
            return (t.sim_s[-1], t.lat_deg[-1], t.lon_deg[-1], t.alt_rel_m[-1])

    def snapshot(self) -> Track:
        with self._lock:
            return Track(**{k: list(v) for k, v in vars(self.track).items()})

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def mission_current(link: Link, sysid: int, timeout_s: float) -> int | None:
    """The newest MISSION_CURRENT seq that arrives within ``timeout_s`` (None if none)."""
    seq = None
    msg = link.recv(
        ("MISSION_CURRENT",), source_system=sysid, source_component=1, timeout_s=timeout_s
    )
    while msg is not None:
        seq = int(msg.seq)
        msg = link.recv(("MISSION_CURRENT",), source_system=sysid, source_component=1, timeout_s=0)
    return seq


# ---------------------------------------------------------------------------------------------
# metrics (pure)


def polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each point (k, 2) to the polyline (m, 2): the cross-track error."""
    p = np.asarray(points, dtype=float)[:, None, :]
    a = np.asarray(polyline[:-1], dtype=float)[None, :, :]
    b = np.asarray(polyline[1:], dtype=float)[None, :, :]
    ab = b - a
    denom = np.einsum("ijk,ijk->ij", ab, ab)
    t = np.einsum("ijk,ijk->ij", p - a, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    nearest = a + t[..., None] * ab
    return np.sqrt(((p - nearest) ** 2).sum(axis=2)).min(axis=1)


def closest_approach(
    t_s: np.ndarray, xy: np.ndarray, target: Sequence[float]
) -> tuple[float, float]:
    """(time, distance) of the sample closest to ``target``."""
    d = np.hypot(xy[:, 0] - target[0], xy[:, 1] - target[1])
    i = int(np.argmin(d))
    return float(t_s[i]), float(d[i])


def first_passage(
    t_s: np.ndarray, xy: np.ndarray, target: Sequence[float], capture_m: float
) -> tuple[float, float]:
    """(time, distance) of the closest sample of the first visit within ``capture_m`` of
    ``target``: from the first sample inside that radius to the first one outside it again.

    An end loiter tangent at B brings the aircraft back past B once a lap: that later pass is not
    the arrival. Without any sample inside the radius, the closest approach of all samples."""
    d = np.hypot(xy[:, 0] - target[0], xy[:, 1] - target[1])
    inside = np.flatnonzero(d <= capture_m)
    if inside.size == 0:
        return closest_approach(t_s, xy, target)
    first = int(inside[0])
    outside = np.flatnonzero(d[first:] > capture_m)
    last = first + int(outside[0]) if outside.size else d.size
    i = first + int(np.argmin(d[first:last]))
    return float(t_s[i]), float(d[i])


def min_pairwise_distance(
    tracks: Sequence[tuple[np.ndarray, np.ndarray]], step_s: float = 0.1
) -> tuple[float, float, tuple[int, int]]:
    """Minimum 3-D distance between any two tracks on a common time base.

    Each track is ``(t_s, xyz)``, sorted by time; positions are linearly interpolated on a grid of
    ``step_s`` over the span all tracks cover. Returns (distance, time, (i, j)); one track
    alone has no pair: (inf, nan, (0, 0)).
    """
    if len(tracks) < 2:
        return math.inf, math.nan, (0, 0)
    start = max(float(t[0]) for t, _ in tracks)
    end = min(float(t[-1]) for t, _ in tracks)
    if end <= start:
        raise ValueError("the tracks do not overlap in time")
    grid = np.arange(start, end, step_s)
    common = {
        str(i): (grid, *(np.interp(grid, t, xyz[:, k]) for k in range(3)))
        for i, (t, xyz) in enumerate(tracks)
    }
    # the project's one pairwise-distance implementation (clotho_mission.safety.separation)
    best = min(closest_approaches(common, dt_s=step_s), key=lambda hit: hit.min_m)
    return best.min_m, float(best.t_s or start), (int(best.a), int(best.b))


def summary(values: Any) -> dict[str, float]:
    """max / mean / RMS / p95 of a 1-D array."""
    v = np.asarray(values, dtype=float)
    return {"max": float(v.max()), "mean": float(v.mean()), "rms": float(np.sqrt(np.mean(v * v))),
            "p95": float(np.percentile(v, 95))}  # fmt: skip
