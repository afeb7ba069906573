"""daemon.yaml: the one vehicle beside the companion computer, and where the daemon keeps things.

    vehicle: {id: uav1, connection: "/dev/ttyAMA0,921600", sysid: 1, autopilot: ardupilot}
    inbox: /var/lib/clotho-mission/inbox        # a fleet_plan.json dropped here is taken up
    state: /var/lib/clotho-mission/state.json   # written atomically; a restart resumes from it
    api: {bind: 127.0.0.1, port: 8765, token_file: /etc/clotho-mission/token}
    log: /var/log/clotho-mission/commands.jsonl # every command sent, one JSON line each
    time_keeping: {enabled: true, period_s: 1.0}
    # time_keeping: {shared_clock: {enabled: true, peers: [2, 3], timeout_s: 5}}  # one fleet clock
    release: {mode: timed}                      # or simultaneous: released at T0 itself
    clock: {max_offset_s: 0.25}                 # GPS time vs host clock, refused beyond
    # clock: {time_scale: 10}                   # beside a simulator at x10 only (see below)

Read like the fleet file (line numbers, duplicate keys, strict types, unknown keys refused), every
problem worded by the project's one formatter (``daemon.yaml: api.port: expected an integer in
[1, 65535], got 0 (line 4)``) and raised together as :class:`DaemonConfigError` (exit status 2).
``clock.time_scale`` (default 1) is for a simulator that runs faster than the wall clock (SITL's
``--speedup``, ``clotho-mission simulate``): the daemon then keeps the vehicle's time, its GPS
time from SYSTEM_TIME advanced at that rate (:class:`clotho_mission.fleet.clock.VehicleClock`),
so T0 and the schedule are in vehicle seconds. ``time_keeping.shared_clock`` (off by default)
shares one fleet schedule clock with the daemons of the vehicles ``peers`` (their autopilots'
system ids) over MAVLink (:mod:`clotho_mission.control.clock_share`); a peer silent for
``timeout_s`` (default 5, more than ``period_s``) is dropped. Relative paths are relative to the file. The
token file must exist and hold a token of at least :data:`MIN_TOKEN_CHARS` characters.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict

from clotho_mission.errors import InputError
from clotho_mission.fleet.config import (
    DEFAULT_COMPID,
    FleetConfig,
    LinkSettings,
    VehicleConfig,
    connection_problem,
)
from clotho_mission.scenario.fields import Bool, RequiredText, VehicleId, choice, integer, number
from clotho_mission.scenario.messages import show
from clotho_mission.scenario.problems import Problems
from clotho_mission.scenario.yaml_lines import read_yaml_file

#: a bearer token shorter than this is refused (guessable)
MIN_TOKEN_CHARS = 16
#: default bound on |GPS time - host clock|: two daemons each this far off keep the fleet's
#: A-passages within 2 x 0.25 = 0.5 s of each other, inside the 1 s goal of issue 9
DEFAULT_MAX_OFFSET_S = 0.25


def bind_is_loopback(bind: str) -> bool:
    """Whether an address to listen on is this computer only (127.0.0.0/8, ::1, localhost)."""
    try:
        return ipaddress.ip_address(bind).is_loopback
    except ValueError:
        return bind == "localhost"


class DaemonConfigError(InputError):
    """daemon.yaml is wrong."""


@dataclass(frozen=True)
class ApiConfig:
    bind: str
    port: int
    token: str
    token_file: Path

    @property
    def loopback(self) -> bool:
        return bind_is_loopback(self.bind)

    def __repr__(self) -> str:  # never print the token
        return (
            f"ApiConfig(bind={self.bind!r}, port={self.port}, token_file={str(self.token_file)!r})"
        )


@dataclass(frozen=True)
class SharedClockConfig:
    """``time_keeping.shared_clock``: the peers' vehicle system ids, and when one is dropped."""

    peers: tuple[int, ...]
    timeout_s: float = 5.0


@dataclass(frozen=True)
class DaemonConfig:
    source: Path
    vehicle: VehicleConfig
    inbox: Path
    state: Path
    log: Path
    api: ApiConfig
    time_keeping: bool = True
    period_s: float = 1.0
    release_mode: str = "timed"
    max_offset_s: float = DEFAULT_MAX_OFFSET_S
    #: a simulator's speed-up: the daemon then runs on the vehicle's GPS time (1: aircraft)
    time_scale: float = 1.0
    #: the fleet clock shared with the peers' daemons (None: this vehicle keeps the plan's clock)
    shared_clock: SharedClockConfig | None = None

    def fleet(self) -> FleetConfig:
        """A one-vehicle fleet, so the fleet's verified upload and release serve the daemon."""
        return FleetConfig(
            source=self.source,
            scenario=None,
            plan=None,
            vehicles=(self.vehicle,),
            link=self.vehicle.link,
            signing=None,
        )


Seconds = Annotated[
    float, number("a number of seconds in (0, 60]", lambda x: 0 < x <= 60, optional=False)
]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class _VehicleModel(_Model):
    id: VehicleId
    connection: RequiredText
    sysid: Annotated[int, integer("an integer in [1, 255]", 1, 255, optional=False)]
    compid: Annotated[int, integer("an integer in [0, 255]", 0, 255, optional=False)] = (
        DEFAULT_COMPID
    )
    autopilot: Annotated[str | None, choice("ardupilot", "px4")] = None
    timeout_s: Seconds = 1.5
    retries: Annotated[int, integer("an integer in [0, 100]", 0, 100, optional=False)] = 5


class _ApiModel(_Model):
    bind: RequiredText = "127.0.0.1"
    port: Annotated[int, integer("an integer in [1, 65535]", 1, 65535, optional=False)] = 8765
    token_file: RequiredText


SysId = Annotated[int, integer("a system id in [1, 255]", 1, 255, optional=False)]


class _SharedClockModel(_Model):
    enabled: Bool = False
    peers: list[SysId] = []
    timeout_s: Annotated[
        float, number("a number of seconds in (0, 60]", lambda x: 0 < x <= 60, optional=False)
    ] = 5.0


class _TimeKeepingModel(_Model):
    enabled: Bool = True
    period_s: Annotated[
        float, number("a number of seconds in [0.1, 10]", lambda x: 0.1 <= x <= 10, optional=False)
    ] = 1.0
    shared_clock: _SharedClockModel = _SharedClockModel()


class _ReleaseModel(_Model):
    mode: Annotated[str, choice("timed", "simultaneous")] = "timed"


class _ClockModel(_Model):
    max_offset_s: Annotated[
        float, number("a number of seconds in (0, 3600]", lambda x: 0 < x <= 3600, optional=False)
    ] = DEFAULT_MAX_OFFSET_S
    time_scale: Annotated[
        float, number("a number in (0, 100]", lambda x: 0 < x <= 100, optional=False)
    ] = 1.0


class _DaemonModel(_Model):
    vehicle: _VehicleModel
    inbox: RequiredText
    state: RequiredText
    api: _ApiModel
    log: RequiredText
    time_keeping: _TimeKeepingModel = _TimeKeepingModel()
    release: _ReleaseModel = _ReleaseModel()
    clock: _ClockModel = _ClockModel()


def load_daemon_config(path: str | Path) -> DaemonConfig:
    """Read and validate daemon.yaml; raise :class:`DaemonConfigError` listing every problem."""
    raw, problems = read_yaml_file(path, DaemonConfigError, "a daemon file")
    if not isinstance(raw, dict):
        got = "an empty file" if raw is None else show(raw)
        problems.at(
            (), f"expected a mapping with `vehicle:`, `inbox:`, `state:`, `api:`, `log:`, got {got}"
        )
        raise problems.error(DaemonConfigError)
    return _parse(problems, raw, Path(path))


def _parse(problems: Problems, raw: dict[str, Any], source: Path) -> DaemonConfig:
    base = source.resolve().parent
    model = problems.validate(_DaemonModel, raw)
    vehicle = raw.get("vehicle")
    if isinstance(vehicle, dict) and isinstance(vehicle.get("connection"), str):
        reason = connection_problem(vehicle["connection"])
        if reason and vehicle["connection"]:
            problems.at(("vehicle", "connection"), reason)
    token = None
    if model is not None:
        token = _read_token(problems, base / model.api.token_file, model.api.token_file)
    if model is not None:
        _check_shared_clock(problems, model)
    if problems or model is None or token is None:
        if not problems:
            problems.at((), "invalid daemon file")
        raise problems.error(DaemonConfigError)
    v = model.vehicle
    return DaemonConfig(
        source=source,
        vehicle=VehicleConfig(
            id=v.id,
            connection=v.connection,
            sysid=v.sysid,
            compid=v.compid,
            autopilot=v.autopilot,
            mission=None,
            link=LinkSettings(timeout_s=v.timeout_s, retries=v.retries),
        ),
        inbox=base / model.inbox,
        state=base / model.state,
        log=base / model.log,
        api=ApiConfig(model.api.bind, model.api.port, token, base / model.api.token_file),
        time_keeping=model.time_keeping.enabled,
        period_s=model.time_keeping.period_s,
        release_mode=model.release.mode,
        max_offset_s=model.clock.max_offset_s,
        time_scale=model.clock.time_scale,
        shared_clock=_shared_clock(model.time_keeping.shared_clock),
    )


def _shared_clock(m: _SharedClockModel) -> SharedClockConfig | None:
    return SharedClockConfig(tuple(m.peers), m.timeout_s) if m.enabled else None


def _check_shared_clock(problems: Problems, model: _DaemonModel) -> None:
    """What the types cannot say: peers other than this vehicle, each once, a timeout longer
    than a step, and a clock to share only when time is kept."""
    keeping, shared = model.time_keeping, model.time_keeping.shared_clock
    where = ("time_keeping", "shared_clock")
    if not shared.enabled:
        return
    if not keeping.enabled:
        problems.at((*where, "enabled"), "expected false while time_keeping.enabled is false")
    if not shared.peers:
        problems.at((*where, "peers"), "expected the peers' vehicle system ids, got none")
    if model.vehicle.sysid in shared.peers:
        problems.at(
            (*where, "peers"),
            f"expected the other vehicles' system ids, got this vehicle's {model.vehicle.sysid}",
        )
    if len(set(shared.peers)) != len(shared.peers):
        problems.at((*where, "peers"), f"expected each system id once, got {shared.peers}")
    if not shared.timeout_s > keeping.period_s:
        problems.at(
            (*where, "timeout_s"),
            f"expected more than time_keeping.period_s ({keeping.period_s:g} s), "
            f"got {shared.timeout_s:g}",
        )


def _read_token(problems: Problems, path: Path, given: str) -> str | None:
    where = ("api", "token_file")
    try:
        token = path.read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        problems.at(where, f"expected an existing token file, got {show(given)} (no file {path})")
        return None
    except (OSError, UnicodeDecodeError) as exc:
        problems.at(where, f"cannot read {path}: {exc}")
        return None
    if len(token) < MIN_TOKEN_CHARS or any(c.isspace() for c in token):
        problems.at(
            where,
            f"expected a token of at least {MIN_TOKEN_CHARS} characters without spaces in {path}, "
            f"got {len(token)} characters (make one with `openssl rand -hex 32 > {given}`)",
        )
        return None
    return token
