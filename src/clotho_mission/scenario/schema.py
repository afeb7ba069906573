"""The scenario file's schema (pydantic v2): structure and single-key rules.

Every model refuses unknown keys (``extra="forbid"``) and is strict (a quoted ``"25"`` is not a
number). Scalars use our own validators so that a message says what the key expects in the user's
terms (``expected degrees in [0, 360)``), not pydantic's type names; the loader adds ``, got ...``
and the key path. Rules that involve several keys (speed ordering, turn spec, ids, geometry) live
in :mod:`clotho_mission.scenario.loader`, after defaults and per-vehicle overrides are merged.

Sections are validated one by one (see the loader), so a mistake in one vehicle does not hide the
problems of another. Positions are ``{lat, lon}`` (WGS84 degrees) or ``{east, north}`` (metres
in the scenario's ENU frame); headings are compass degrees.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, PlainValidator, model_validator
from pydantic_core import PydanticCustomError

#: vehicle ids name output files (<id>.plan), so they are restricted to file-name-safe characters
VEHICLE_ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def _fail(expect: str, suggest: str | None = None) -> PydanticCustomError:
    # the expectation travels in ctx; the loader renders "expected <expect>, got <input>"
    ctx: dict[str, Any] = {"expect": expect}
    if suggest:
        ctx["suggest"] = suggest
    return PydanticCustomError("clotho", "expected {expect}", ctx)


def _number(
    expect: str, ok: Callable[[float], bool] | None = None, *, optional: bool = True
) -> PlainValidator:
    """A finite real number (YAML int or float, never a bool or a string) that passes ``ok``."""

    def check(value: Any) -> float | None:
        if value is None and optional:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(expect)
        number = float(value)
        if not math.isfinite(number) or (ok is not None and not ok(number)):
            raise _fail(expect)
        return number

    return PlainValidator(check)


def _integer(expect: str, minimum: int) -> PlainValidator:
    def check(value: Any) -> int | None:
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise _fail(expect)
        return value

    return PlainValidator(check)


def _boolean(value: Any) -> bool | None:
    if value is None or isinstance(value, bool):
        return value
    raise _fail("true or false")


def _choice(*options: str) -> PlainValidator:
    listed = ", ".join(options)

    def check(value: Any) -> str | None:
        if value is None:
            return None
        if isinstance(value, str) and value in options:
            return value
        close = difflib.get_close_matches(str(value), options, n=1, cutoff=0.6)
        raise _fail(f"one of {listed}", f'"{close[0]}"' if close else None)

    return PlainValidator(check)


def _vehicle_id(value: Any) -> str:
    if isinstance(value, str) and VEHICLE_ID_PATTERN.match(value):
        return value
    raise _fail("an id of letters, digits, '_', '-' or '.' (it names the output files)")


def _zone_id(value: Any) -> str | None:
    if value is None:
        return None
    if isinstance(value, str) and value.strip():
        return value
    raise _fail("a non-empty string")


def _text(value: Any) -> str | None:
    if value is None:
        return None
    if isinstance(value, str) and value.strip():
        return value
    raise _fail("a non-empty string")


Lat = Annotated[float | None, _number("latitude in degrees in [-90, 90]", lambda x: -90 <= x <= 90)]
Lon = Annotated[
    float | None, _number("longitude in degrees in [-180, 180]", lambda x: -180 <= x <= 180)
]
Metres = Annotated[float | None, _number("a distance in metres")]
Altitude = Annotated[float | None, _number("an altitude in metres")]
Heading = Annotated[float, _number("degrees in [0, 360)", lambda x: 0 <= x < 360, optional=False)]
PositiveMetres = Annotated[float | None, _number("a distance in metres > 0", lambda x: x > 0)]
NonNegativeMetres = Annotated[float | None, _number("a distance in metres >= 0", lambda x: x >= 0)]
PositiveAltitude = Annotated[
    float, _number("an altitude above home in metres > 0", lambda x: x > 0, optional=False)
]
Speed = Annotated[float | None, _number("a speed in m/s > 0", lambda x: x > 0)]
Deceleration = Annotated[float | None, _number("an acceleration in m/s^2 < 0", lambda x: x < 0)]
Acceleration = Annotated[float | None, _number("an acceleration in m/s^2 > 0", lambda x: x > 0)]
BankDeg = Annotated[
    float | None, _number("a bank angle in degrees in (0, 90)", lambda x: 0 < x < 90)
]
RollRate = Annotated[float | None, _number("a roll rate in deg/s > 0", lambda x: x > 0)]
PitchDeg = Annotated[
    float | None, _number("a climb pitch in degrees in (0, 45]", lambda x: 0 < x <= 45)
]
Seconds = Annotated[float | None, _number("a time in seconds > 0", lambda x: x > 0)]
Flag = Annotated[bool | None, PlainValidator(_boolean)]
VehicleId = Annotated[str, PlainValidator(_vehicle_id)]
ZoneId = Annotated[str | None, PlainValidator(_zone_id)]
Text = Annotated[str | None, PlainValidator(_text)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class PositionIn(_Model):
    """``{lat, lon}`` or ``{east, north}``, nothing mixed."""

    lat: Lat = None
    lon: Lon = None
    east: Metres = None
    north: Metres = None

    @model_validator(mode="after")
    def _one_pair(self) -> PositionIn:
        geodetic = self.lat is not None and self.lon is not None
        local = self.east is not None and self.north is not None
        given = {k for k in ("lat", "lon", "east", "north") if getattr(self, k) is not None}
        if geodetic == local or given not in ({"lat", "lon"}, {"east", "north"}):
            raise _fail("a position {lat: .., lon: ..} or {east: .., north: ..}")
        return self

    @property
    def is_geodetic(self) -> bool:
        return self.lat is not None

    def echo(self) -> dict[str, float]:
        if self.lat is not None and self.lon is not None:
            return {"lat": self.lat, "lon": self.lon}
        assert self.east is not None and self.north is not None
        return {"east": self.east, "north": self.north}


class OriginIn(_Model):
    lat: Annotated[
        float, _number("latitude in degrees in [-90, 90]", lambda x: -90 <= x <= 90, optional=False)
    ]
    lon: Annotated[
        float,
        _number("longitude in degrees in [-180, 180]", lambda x: -180 <= x <= 180, optional=False),
    ]
    alt: Altitude = None


class SpeedIn(_Model):
    min: Speed = None
    max: Speed = None
    cruise: Speed = None


class AccelIn(_Model):
    min: Deceleration = None
    max: Acceleration = None


class AircraftIn(_Model):
    """Aircraft performance; every key optional here because vehicles override key by key."""

    min_turn_radius: PositiveMetres = None
    bank_max_deg: BankDeg = None
    bank_rate_max_deg_s: RollRate = None
    speed: SpeedIn | None = None
    accel: AccelIn | None = None


class PlannerIn(_Model):
    grid_points: Annotated[int | None, _integer("an integer >= 1 (the paper's m)", 1)] = None
    directions: Annotated[int | None, _integer("an integer >= 1 (the paper's n)", 1)] = None
    margin: NonNegativeMetres = None
    corner_routes: Flag = None


class DeconflictionIn(_Model):
    safety_distance: PositiveMetres = None
    priority: list[VehicleId] | None = None
    arrival: Annotated[str | None, _choice("simultaneous", "cruise")] = None
    altitude_layers: (
        list[
            Annotated[
                float,
                _number("an altitude above home in metres > 0", lambda x: x > 0, optional=False),
            ]
        ]
        | None
    ) = None
    time_limit_s: Seconds = None
    start_tolerance_s: Annotated[
        float | None, _number("a time in seconds >= 0", lambda x: x >= 0)
    ] = None


class LandIn(_Model):
    point: PositionIn
    heading: Heading


class TakeoffIn(_Model):
    pitch_deg: PitchDeg = None
    altitude: PositiveMetres = None


class MissionIn(_Model):
    """Mission settings; every key optional (defaults in the model, vehicles override)."""

    autopilot: Annotated[str | None, _choice("ardupilot", "px4")] = None
    start: Annotated[str | None, _choice("hold", "immediate")] = None
    end: Annotated[str | None, _choice("loiter", "rtl", "land")] = None
    land: LandIn | None = None
    takeoff: TakeoffIn | None = None
    max_deviation: PositiveMetres = None
    speed_step: Speed = None
    max_items: Annotated[int | None, _integer("an integer >= 2", 2)] = None
    loiter_radius: PositiveMetres = None
    hold_distance: NonNegativeMetres = None


class VehicleIn(_Model):
    id: VehicleId
    start: PositionIn
    start_heading: Heading
    goal: PositionIn
    goal_heading: Heading
    altitude: PositiveAltitude
    aircraft: AircraftIn | None = None
    mission: MissionIn | None = None


class ZoneIn(_Model):
    """An inline polygon (``id``, ``polygon``, optional ``holes``) or a ``geojson`` file."""

    id: ZoneId = None
    polygon: list[PositionIn] | None = None
    holes: list[list[PositionIn]] | None = None
    geojson: Text = None

    @model_validator(mode="after")
    def _one_source(self) -> ZoneIn:
        if (self.polygon is None) == (self.geojson is None):
            raise _fail("a zone with either `polygon: [positions]` or `geojson: <file>`")
        if self.geojson is not None and (self.id is not None or self.holes is not None):
            raise _fail("`geojson: <file>` alone (ids and holes come from the file)")
        return self


class TopIn(_Model):
    """The top level: which sections exist. Each section is validated by its own model."""

    version: Any
    name: Text = None
    origin: Any = None
    aircraft: Any = None
    planner: Any = None
    deconfliction: Any = None
    mission: Any = None
    vehicles: Any
    no_fly_zones: Any = None


#: the model of each top-level section (for validation and for "did you mean" suggestions)
SECTIONS: dict[str, type[BaseModel]] = {
    "origin": OriginIn,
    "aircraft": AircraftIn,
    "planner": PlannerIn,
    "deconfliction": DeconflictionIn,
    "mission": MissionIn,
    "vehicles": VehicleIn,
    "no_fly_zones": ZoneIn,
}
