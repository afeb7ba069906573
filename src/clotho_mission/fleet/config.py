"""The fleet file (fleet.yaml): which vehicle gets which mission over which MAVLink link.

Layout (DESIGN.md, "Fleet file")::

    scenario: paper_case3.yaml      # or `plan: out/fleet_plan.json`; paths relative to this file
    vehicles:
      uav1: {connection: "tcp:127.0.0.1:5760"}
      uav2: {connection: "udpin:0.0.0.0:14551", sysid: 2, autopilot: px4, mission: uav2.plan}
    link: {timeout_s: 1.5, retries: 5}          # defaults; any vehicle may override both
    signing: {key_file: fleet.key, allow_unsigned: false}

The file is checked with pydantic (strict types, unknown keys refused) and a few cross-key rules;
every problem is collected and raised at once as :class:`FleetFileError`, each naming the file,
the key path and what was expected (``fleet.yaml: vehicles.uav2.sysid: expected an integer in
[1, 255], got 300``). The result is a tree of frozen dataclasses with absolute paths.
"""

from __future__ import annotations

import difflib
import re
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from clotho_mission.errors import FleetFileError, Problem

#: length of a MAVLink 2 signing secret key (SETUP_SIGNING.secret_key is uint8[32])
SIGNING_KEY_BYTES = 32
#: mission files a vehicle may name instead of taking its mission from the scenario / fleet plan
MISSION_SUFFIXES = (".plan", ".waypoints", ".txt")
#: MAV_COMP_ID_AUTOPILOT1, the component that implements the mission protocol on a vehicle
DEFAULT_COMPID = 1

_VEHICLE_ID = re.compile(r"^[A-Za-z0-9_.-]+$")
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
# the schema (structure and single-key rules); cross-key rules are in _cross_checks


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class _LinkModel(_Model):
    timeout_s: float = Field(default=1.5, gt=0, le=60)
    retries: int = Field(default=5, ge=0, le=100)


class _SigningModel(_Model):
    key_file: str = Field(min_length=1)
    allow_unsigned: bool = False


class _VehicleModel(_Model):
    connection: str = Field(min_length=1)
    sysid: int | None = Field(default=None, ge=1, le=255)
    compid: int = Field(default=DEFAULT_COMPID, ge=0, le=255)
    autopilot: Literal["ardupilot", "px4"] | None = None
    mission: str | None = Field(default=None, min_length=1)
    timeout_s: float | None = Field(default=None, gt=0, le=60)
    retries: int | None = Field(default=None, ge=0, le=100)


class _FleetModel(_Model):
    version: Literal[1] = 1
    scenario: str | None = Field(default=None, min_length=1)
    plan: str | None = Field(default=None, min_length=1)
    vehicles: dict[str, _VehicleModel] = Field(min_length=1)
    link: _LinkModel = _LinkModel()
    signing: _SigningModel | None = None


# --------------------------------------------------------------------------------------------
# loading


def load_fleet(path: str | Path) -> FleetConfig:
    """Read and validate a fleet file; raise :class:`FleetFileError` listing every problem."""
    source = Path(path)
    name = str(path)
    try:
        text = source.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FleetFileError.single(name, "", "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FleetFileError.single(name, "", f"cannot read: {exc}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        reason = getattr(exc, "problem", None) or str(exc)
        raise FleetFileError.single(name, "", f"not valid YAML: {where}{reason}") from None
    if not isinstance(raw, dict):
        got = "an empty file" if raw is None else _describe(raw)
        raise FleetFileError.single(
            name, "", f"expected a mapping with `vehicles:` (and `scenario:` or `plan:`), got {got}"
        )
    return parse_fleet(raw, source)


def parse_fleet(raw: Mapping[str, Any], source: Path) -> FleetConfig:
    """Validate an already parsed fleet document; paths in it are relative to ``source``."""
    name = str(source)
    base = source.resolve().parent
    problems: list[Problem] = []
    model: _FleetModel | None = None
    try:
        model = _FleetModel.model_validate(raw)
    except ValidationError as exc:
        problems.extend(_problems_from_pydantic(name, exc, raw))
    problems.extend(_cross_checks(name, raw, base))
    signing: SigningConfig | None = None
    raw_signing = raw.get("signing")
    if isinstance(raw_signing, dict) and isinstance(raw_signing.get("key_file"), str):
        allow = raw_signing.get("allow_unsigned", False)
        signing, signing_problems = _read_signing(
            name, raw_signing["key_file"], allow is True, base
        )
        problems.extend(signing_problems)
    if problems or model is None:
        raise FleetFileError(_dedupe(problems))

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


def _read_signing(
    name: str, key_file: str, allow_unsigned: bool, base: Path
) -> tuple[SigningConfig | None, list[Problem]]:
    """Read the signing key; a key must be exactly 32 raw bytes (not hex, not a passphrase)."""
    key_path = base / key_file
    try:
        key = key_path.read_bytes()
    except FileNotFoundError:
        return None, [Problem(name, "signing.key_file", f"file not found: {key_path}")]
    except OSError as exc:
        return None, [Problem(name, "signing.key_file", f"cannot read {key_path}: {exc}")]
    if len(key) != SIGNING_KEY_BYTES:
        return None, [
            Problem(
                name,
                "signing.key_file",
                f"expected a key of exactly {SIGNING_KEY_BYTES} bytes, got {len(key)} bytes "
                f"in {key_path} (make one with `head -c 32 /dev/urandom > {key_file}`)",
            )
        ]
    return SigningConfig(key_file=key_path, key=key, allow_unsigned=allow_unsigned), []


def connection_problem(connection: str) -> str | None:
    """Why ``connection`` is not a pymavlink connection string we can open, or None if it is."""
    network = _NETWORK.match(connection)
    if network:
        if network["kind"] not in _NETWORK_PREFIXES:
            hint = _did_you_mean(network["kind"], _NETWORK_PREFIXES)
            return f"unknown link type {network['kind']!r}{hint}"
        if not 1 <= int(network["port"]) <= 65535:
            return f"expected a port in [1, 65535], got {network['port']}"
        return None
    serial = _SERIAL.match(connection)
    if serial:
        return None
    return (
        f'expected a pymavlink connection string like "tcp:127.0.0.1:5760", '
        f'"udpin:0.0.0.0:14550", "udpout:10.0.0.2:14550" or "/dev/ttyUSB0,57600", got {_describe(connection)}'
    )


def _cross_checks(name: str, raw: Mapping[str, Any], base: Path) -> list[Problem]:
    """Rules across keys and about the file system, run on the raw document so that they are
    reported together with the schema's problems (defensive about wrong types: the schema
    reports those)."""
    problems: list[Problem] = []
    scenario, plan = raw.get("scenario"), raw.get("plan")
    if scenario is not None and plan is not None:
        problems.append(Problem(name, "plan", "give either `scenario:` or `plan:`, not both"))
    for key, value in (("scenario", scenario), ("plan", plan)):
        if isinstance(value, str) and value and not (base / value).is_file():
            problems.append(Problem(name, key, f"file not found: {base / value}"))
    vehicles = raw.get("vehicles")
    if not isinstance(vehicles, dict):
        return problems
    by_connection: dict[str, list[tuple[str, Any]]] = defaultdict(list)
    for vehicle_id, entry in vehicles.items():
        where = f"vehicles.{vehicle_id}"
        if isinstance(vehicle_id, str) and not _VEHICLE_ID.match(vehicle_id):
            problems.append(
                Problem(
                    name,
                    where,
                    f"expected a vehicle id of letters, digits, '_', '-' or '.', got {vehicle_id!r}",
                )
            )
        if not isinstance(entry, dict):
            continue
        connection = entry.get("connection")
        if isinstance(connection, str) and connection:
            reason = connection_problem(connection)
            if reason:
                problems.append(Problem(name, f"{where}.connection", reason))
            by_connection[connection].append((str(vehicle_id), entry.get("sysid")))
        mission = entry.get("mission")
        if isinstance(mission, str) and mission:
            path = base / mission
            if path.suffix.lower() not in MISSION_SUFFIXES:
                problems.append(
                    Problem(
                        name,
                        f"{where}.mission",
                        f"expected a .plan or .waypoints file, got {mission!r}",
                    )
                )
            elif not path.is_file():
                problems.append(Problem(name, f"{where}.mission", f"file not found: {path}"))
        elif mission is None and scenario is None and plan is None:
            problems.append(
                Problem(
                    name,
                    f"{where}.mission",
                    "no mission for this vehicle: give `scenario:` or `plan:` at the top, "
                    "or a .plan / .waypoints file here",
                )
            )
    # Several vehicles behind one link (radio, router, UDP port) are told apart by sysid only,
    # so each must name its own: discovery would pick whichever vehicle spoke first.
    for connection, members in by_connection.items():
        if len(members) < 2:
            continue
        seen: dict[Any, str] = {}
        for vehicle_id, sysid in members:
            where = f"vehicles.{vehicle_id}.sysid"
            others = ", ".join(v for v, _ in members if v != vehicle_id)
            if sysid is None:
                problems.append(
                    Problem(
                        name,
                        where,
                        f"required: {vehicle_id} shares connection {connection!r} with {others}, "
                        "so its system id must be given",
                    )
                )
            elif sysid in seen:
                problems.append(
                    Problem(
                        name,
                        where,
                        f"system id {sysid} is also used by {seen[sysid]} on connection "
                        f"{connection!r}: vehicles behind one link need distinct system ids",
                    )
                )
            else:
                seen[sysid] = vehicle_id
    return problems


# --------------------------------------------------------------------------------------------
# pydantic errors -> Problems


def _problems_from_pydantic(
    name: str, exc: ValidationError, raw: Mapping[str, Any]
) -> list[Problem]:
    problems = []
    for error in exc.errors():
        loc = tuple(error["loc"])
        problems.append(Problem(name, _key_path(loc), _message(error, loc, raw)))
    return problems


def _key_path(loc: Sequence[Any]) -> str:
    # the schema has no lists: every location part is a mapping key (vehicle ids may be ints)
    return ".".join(str(part) for part in loc if part != "[key]")


def _allowed_keys(loc: Sequence[Any]) -> list[str]:
    """The keys the schema accepts at the mapping that holds ``loc[-1]``."""
    model: type[BaseModel] = _FleetModel
    parents = list(loc[:-1])
    if parents[:1] == ["vehicles"]:
        model = _VehicleModel if len(parents) >= 2 else _FleetModel
    elif parents[:1] == ["link"]:
        model = _LinkModel
    elif parents[:1] == ["signing"]:
        model = _SigningModel
    return list(model.model_fields)


def _message(error: Any, loc: Sequence[Any], raw: Mapping[str, Any]) -> str:
    kind = error["type"]
    value = error.get("input")
    ctx = error.get("ctx") or {}
    if kind == "extra_forbidden":
        allowed = _allowed_keys(loc)
        return f"unknown key{_did_you_mean(str(loc[-1]), allowed)} (expected one of: {', '.join(allowed)})"
    if kind == "missing":
        return "required key is missing"
    if "[key]" in loc:
        return f"expected a vehicle id (a string), got {_describe(loc[-2])}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected {_expected(loc, 'an integer')}, got {_describe(value)}"
    if kind in ("float_type", "float_parsing", "finite_number"):
        return f"expected {_expected(loc, 'a number')}, got {_describe(value)}"
    if kind in ("string_type", "string_too_short"):
        return f"expected a non-empty string, got {_describe(value)}"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected true or false, got {_describe(value)}"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping, got {_describe(value)}"
    if kind == "too_short" and loc and loc[-1] == "vehicles":
        return "expected at least one vehicle"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return f"expected {_expected(loc, 'a number')}, got {_describe(value)}"
    if kind == "literal_error":
        return (
            f"expected {ctx.get('expected', 'one of the allowed values')}, got {_describe(value)}"
        )
    return f"{error['msg']}, got {_describe(value)}"


#: what the numeric keys expect, for messages
_EXPECTED = {
    "sysid": "an integer in [1, 255]",
    "compid": "an integer in [0, 255]",
    "timeout_s": "a number of seconds in (0, 60]",
    "retries": "an integer in [0, 100]",
}


def _expected(loc: Sequence[Any], default: str) -> str:
    return _EXPECTED.get(str(loc[-1]), default) if loc else default


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _describe(value: Any) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return repr(value)


def _dedupe(problems: list[Problem]) -> list[Problem]:
    seen: set[tuple[str, str]] = set()
    out = []
    for problem in problems:
        marker = (problem.key, problem.message)
        if marker not in seen:
            seen.add(marker)
            out.append(problem)
    return out
