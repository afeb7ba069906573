"""The fleet file (fleet.yaml): which vehicle gets which mission over which MAVLink link.

Layout (DESIGN.md, "Fleet file")::

    scenario: paper_case3.yaml      # or `plan: out/fleet_plan.json`; paths relative to this file
    vehicles:
      uav1: {connection: "tcp:127.0.0.1:5760"}
      uav2: {connection: "udpin:0.0.0.0:14551", sysid: 2, autopilot: px4, mission: uav2.plan}
    link: {timeout_s: 1.5, retries: 5}          # defaults; any vehicle may override both
    signing: {key_file: fleet.key, allow_unsigned: false}

The file is read like a scenario file (:mod:`clotho_mission.scenario.yaml_lines`: lines, duplicate
keys), checked with pydantic (strict types, unknown keys refused, the scenario's validators) and a
few cross-key rules; every problem is collected and raised at once as :class:`FleetFileError`,
worded by the same formatter as the scenario's (:mod:`clotho_mission.scenario.messages`), each
naming the file, the key path and what was expected (``fleet.yaml: vehicles.uav2.sysid: expected
an integer in [1, 255], got 300 (line 4)``). The result is a tree of frozen dataclasses with
absolute paths.
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, PlainValidator

from clotho_mission.errors import FleetFileError
from clotho_mission.scenario.fields import (
    VEHICLE_ID_PATTERN,
    Bool,
    RequiredText,
    Text,
    choice,
    integer,
    number,
)
from clotho_mission.scenario.messages import fail, show, suggest
from clotho_mission.scenario.problems import Problems
from clotho_mission.scenario.yaml_lines import read_yaml_file

#: length of a MAVLink 2 signing secret key (SETUP_SIGNING.secret_key is uint8[32])
SIGNING_KEY_BYTES = 32
#: mission files a vehicle may name instead of taking its mission from the scenario / fleet plan
MISSION_SUFFIXES = (".plan", ".waypoints", ".txt")
#: MAV_COMP_ID_AUTOPILOT1, the component that implements the mission protocol on a vehicle
DEFAULT_COMPID = 1

#: the only fleet file format version this tool reads
FLEET_VERSION = 1
# pymavlink connection strings: network links carry host:port, serial links a device and a baud
_NETWORK_PREFIXES = ("tcp", "tcpin", "udp", "udpin", "udpout", "udpbcast")
_NETWORK = re.compile(r"^(?P<kind>[a-z]+):(?P<host>[^:,\s]+):(?P<port>\d+)$")
_SERIAL = re.compile(r"^(?P<device>(/dev/\S+|COM\d+|com\d+))(,(?P<baud>\d+))?$")


# --------------------------------------------------------------------------------------------
# the values the rest of the tool uses


@dataclass(frozen=True)
class LinkSettings:
    """Per-message timeout and retry count of the mission protocol (devguide: 1.5 s, 5)."""

    timeout_s: float = 1.5
    retries: int = 5


@dataclass(frozen=True)
class SigningConfig:
    """MAVLink 2 signing: outgoing messages signed with ``key``; unsigned replies refused
    unless ``allow_unsigned``."""

    key_file: Path
    key: bytes
    allow_unsigned: bool = False

    def __repr__(self) -> str:  # never print the secret
        return (
            f"SigningConfig(key_file={str(self.key_file)!r}, allow_unsigned={self.allow_unsigned})"
        )


@dataclass(frozen=True)
class VehicleConfig:
    """One vehicle of the fleet.

    ``sysid`` None means "discover it from the heartbeats on the link" (only allowed when the
    vehicle has its connection to itself). ``autopilot`` None means "as the mission says, else
    ardupilot". ``mission`` is the vehicle's own .plan / .waypoints file, if it names one.
    """

    id: str
    connection: str
    sysid: int | None
    compid: int
    autopilot: str | None
    mission: Path | None
    link: LinkSettings


@dataclass(frozen=True)
class FleetConfig:
    """A validated fleet file. ``scenario`` / ``plan`` are absolute paths (at most one is set)."""

    source: Path
    scenario: Path | None
    plan: Path | None
    vehicles: tuple[VehicleConfig, ...]
    link: LinkSettings
    signing: SigningConfig | None

    def vehicle(self, vehicle_id: str) -> VehicleConfig:
        for vehicle in self.vehicles:
            if vehicle.id == vehicle_id:
                return vehicle
        raise KeyError(vehicle_id)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(v.id for v in self.vehicles)


# --------------------------------------------------------------------------------------------
# the schema (structure and single-key rules); rules across keys and files are in _cross_checks


def _version(value: Any) -> int:
    if isinstance(value, int) and not isinstance(value, bool) and value == FLEET_VERSION:
        return value
    raise fail(f"{FLEET_VERSION} (the fleet file format this tool reads)")


def _vehicle_key(value: Any) -> str:
    if isinstance(value, str) and VEHICLE_ID_PATTERN.match(value):
        return value
    raise fail("a vehicle id of letters, digits, '_', '-' or '.'")


def _some_vehicles(value: dict[str, Any]) -> dict[str, Any]:
    if not value:
        raise fail("at least one vehicle")
    return value


Seconds = Annotated[
    float, number("a number of seconds in (0, 60]", lambda x: 0 < x <= 60, optional=False)
]
Retries = Annotated[int, integer("an integer in [0, 100]", 0, 100, optional=False)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class _LinkModel(_Model):
    timeout_s: Seconds = 1.5
    retries: Retries = 5


class _SigningModel(_Model):
    key_file: RequiredText
    allow_unsigned: Bool = False


class _VehicleModel(_Model):
    connection: RequiredText
    sysid: Annotated[int | None, integer("an integer in [1, 255]", 1, 255)] = None
    compid: Annotated[int, integer("an integer in [0, 255]", 0, 255, optional=False)] = (
        DEFAULT_COMPID
    )
    autopilot: Annotated[str | None, choice("ardupilot", "px4")] = None
    mission: Text = None
    timeout_s: Annotated[
        float | None, number("a number of seconds in (0, 60]", lambda x: 0 < x <= 60)
    ] = None
    retries: Annotated[int | None, integer("an integer in [0, 100]", 0, 100)] = None


class _FleetModel(_Model):
    version: Annotated[int, PlainValidator(_version)] = FLEET_VERSION
    scenario: Text = None
    plan: Text = None
    vehicles: Annotated[
        dict[Annotated[str, PlainValidator(_vehicle_key)], _VehicleModel],
        AfterValidator(_some_vehicles),
    ]
    link: _LinkModel = _LinkModel()
    signing: _SigningModel | None = None


# --------------------------------------------------------------------------------------------
# loading


def load_fleet(path: str | Path) -> FleetConfig:
    """Read and validate a fleet file; raise :class:`FleetFileError` listing every problem."""
    raw, problems = read_yaml_file(path, FleetFileError, "a fleet file")
    if not isinstance(raw, dict):
        got = "an empty file" if raw is None else show(raw)
        problems.at(
            (), f"expected a mapping with `vehicles:` (and `scenario:` or `plan:`), got {got}"
        )
        raise problems.error(FleetFileError)
    return _parse(problems, raw, Path(path))


def parse_fleet(raw: Mapping[str, Any], source: Path) -> FleetConfig:
    """Validate an already parsed fleet document; paths in it are relative to ``source``."""
    return _parse(Problems(str(source)), raw, source)


def _parse(problems: Problems, raw: Mapping[str, Any], source: Path) -> FleetConfig:
    base = source.resolve().parent
    model = problems.validate(_FleetModel, raw)
    _cross_checks(problems, raw, base)
    signing: SigningConfig | None = None
    if model is not None and model.signing is not None:
        signing = _read_signing(problems, model.signing, base)
    if problems or model is None:
        if not problems:  # cannot happen: a model that failed recorded its problems
            problems.at((), "invalid fleet file")
        raise problems.error(FleetFileError)

    link = LinkSettings(timeout_s=model.link.timeout_s, retries=model.link.retries)
    vehicles = tuple(
        VehicleConfig(
            id=vehicle_id,
            connection=v.connection,
            sysid=v.sysid,
            compid=v.compid,
            autopilot=v.autopilot,
            mission=(base / v.mission) if v.mission else None,
            link=LinkSettings(
                timeout_s=v.timeout_s if v.timeout_s is not None else link.timeout_s,
                retries=v.retries if v.retries is not None else link.retries,
            ),
        )
        for vehicle_id, v in model.vehicles.items()
    )
    return FleetConfig(
        source=source,
        scenario=(base / model.scenario) if model.scenario else None,
        plan=(base / model.plan) if model.plan else None,
        vehicles=vehicles,
        link=link,
        signing=signing,
    )


def _read_signing(problems: Problems, given: _SigningModel, base: Path) -> SigningConfig | None:
    """Read the signing key; a key must be exactly 32 raw bytes (not hex, not a passphrase)."""
    key_file = given.key_file
    key_path = base / key_file
    where = ("signing", "key_file")
    try:
        key = key_path.read_bytes()
    except FileNotFoundError:
        problems.at(
            where, f"expected an existing key file, got {show(key_file)} (no file {key_path})"
        )
        return None
    except OSError as exc:
        problems.at(where, f"cannot read {key_path}: {exc}")
        return None
    if len(key) != SIGNING_KEY_BYTES:
        problems.at(
            where,
            f"expected a key of exactly {SIGNING_KEY_BYTES} bytes, got {len(key)} bytes "
            f"in {key_path} (make one with `head -c 32 /dev/urandom > {key_file}`)",
        )
        return None
    return SigningConfig(key_file=key_path, key=key, allow_unsigned=given.allow_unsigned)


def connection_problem(connection: str) -> str | None:
    """Why ``connection`` is not a pymavlink connection string we can open, or None if it is."""
    network = _NETWORK.match(connection)
    if network:
        if network["kind"] not in _NETWORK_PREFIXES:
            best = suggest(network["kind"], _NETWORK_PREFIXES)
            hint = f'; did you mean "{best}"?' if best else ""
            return (
                f"expected a link type of {', '.join(_NETWORK_PREFIXES)}, "
                f"got {show(network['kind'])}{hint}"
            )
        if not 1 <= int(network["port"]) <= 65535:
            return f"expected a port in [1, 65535], got {network['port']}"
        return None
    serial = _SERIAL.match(connection)
    if serial:
        return None
    return (
        f'expected a pymavlink connection string like "tcp:127.0.0.1:5760", '
        f'"udpin:0.0.0.0:14550", "udpout:10.0.0.2:14550" or "/dev/ttyUSB0,57600", got {show(connection)}'
    )


def _cross_checks(problems: Problems, raw: Mapping[str, Any], base: Path) -> None:
    """Rules across keys and about the file system, run on the raw document so that they are
    reported together with the schema's problems (defensive about wrong types: the schema
    reports those)."""
    scenario, plan = raw.get("scenario"), raw.get("plan")
    if scenario is not None and plan is not None:
        problems.at(("plan",), "expected either `scenario:` or `plan:`, got both")
    for key, value in (("scenario", scenario), ("plan", plan)):
        if isinstance(value, str) and value and not (base / value).is_file():
            problems.at(
                (key,), f"expected an existing file, got {show(value)} (no file {base / value})"
            )
    vehicles = raw.get("vehicles")
    if not isinstance(vehicles, dict):
        return
    by_connection: dict[str, list[tuple[str, Any]]] = defaultdict(list)
    for vehicle_id, entry in vehicles.items():
        if not isinstance(vehicle_id, str) or not isinstance(entry, dict):
            continue
        connection = entry.get("connection")
        if isinstance(connection, str) and connection:
            reason = connection_problem(connection)
            if reason:
                problems.at(("vehicles", vehicle_id, "connection"), reason)
            by_connection[connection].append((vehicle_id, entry.get("sysid")))
        where = ("vehicles", vehicle_id, "mission")
        mission = entry.get("mission")
        if isinstance(mission, str) and mission:
            path = base / mission
            if path.suffix.lower() not in MISSION_SUFFIXES:
                problems.at(where, f"expected a .plan or .waypoints file, got {show(mission)}")
            elif not path.is_file():
                problems.at(
                    where, f"expected an existing file, got {show(mission)} (no file {path})"
                )
        elif mission is None and scenario is None and plan is None:
            problems.at(
                where,
                "required key is missing: this vehicle has no mission; give `scenario:` or "
                "`plan:` at the top, or a .plan / .waypoints file here",
            )
    # Several vehicles behind one link (radio, router, UDP port) are told apart by sysid only,
    # so each must name its own: discovery would pick whichever vehicle spoke first.
    for connection, members in by_connection.items():
        if len(members) < 2:
            continue
        seen: dict[int, str] = {}
        for vehicle_id, sysid in members:
            where = ("vehicles", vehicle_id, "sysid")
            others = ", ".join(v for v, _ in members if v != vehicle_id)
            if sysid is None:
                problems.at(
                    where,
                    f"required key is missing: {vehicle_id} shares connection {show(connection)} "
                    f"with {others}, so its system id must be given",
                )
            elif not isinstance(sysid, int) or isinstance(sysid, bool):
                continue  # not a system id at all: the schema says so
            elif sysid in seen:
                problems.at(
                    where,
                    f"expected a system id of its own on connection {show(connection)} "
                    f"(vehicles behind one link need distinct ones), got {show(sysid)} again "
                    f"(also {seen[sysid]})",
                )
            else:
                seen[sysid] = vehicle_id
