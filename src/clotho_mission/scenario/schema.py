"""The scenario file's schema (pydantic v2): structure, single-key and cross-key rules.

Every model refuses unknown keys (``extra="forbid"``) and is strict (a quoted ``"25"`` is not a
number). Scalars use our own validators so that a message says what the key expects in the user's
terms (``expected degrees in [0, 360)``), not pydantic's type names; :mod:`.messages` words them
(``, got ...``) and the loader adds the key path. Rules across keys of one section live here too
(speed ordering, one turn spec, distinct priorities); :class:`AircraftSpec` states them for a
vehicle's aircraft after its defaults and overrides are merged. What needs several sections or
the geometry (ids known, zones, clearance) is in :mod:`clotho_mission.scenario.checks`.

Sections are validated one by one (see the loader), so a mistake in one vehicle does not hide the
problems of another. Positions are ``{lat, lon}`` (WGS84 degrees) or ``{east, north}`` (metres
in the scenario's ENU frame); headings are compass degrees.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    PlainValidator,
    RootModel,
    ValidationError,
    ValidatorFunctionWrapHandler,
    model_validator,
)
from pydantic_core import PydanticCustomError

from clotho_mission.scenario.fields import (
    Acceleration,
    Altitude,
    BankDeg,
    Celsius,
    Deceleration,
    Flag,
    Heading,
    Lat,
    Lon,
    Metres,
    NonNegativeMetres,
    PitchDeg,
    PositiveAltitude,
    PositiveMetres,
    RollRate,
    Seconds,
    Speed,
    Text,
    VehicleId,
    WindFrom,
    WindSpeed,
    ZoneId,
    choice,
    integer,
    number,
)
from clotho_mission.scenario.messages import fail, missing, raise_all, show

#: the only scenario format version this tool reads
SCENARIO_VERSION = 1


def _version(value: Any) -> int:
    if isinstance(value, int) and not isinstance(value, bool) and value == SCENARIO_VERSION:
        return value
    raise fail(f"{SCENARIO_VERSION} (the scenario format this tool reads)")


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
            raise fail("a position {lat: .., lon: ..} or {east: .., north: ..}")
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
        float, number("latitude in degrees in [-90, 90]", lambda x: -90 <= x <= 90, optional=False)
    ]
    lon: Annotated[
        float,
        number("longitude in degrees in [-180, 180]", lambda x: -180 <= x <= 180, optional=False),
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


class SpeedSpec(_Model):
    """A complete speed range: all three keys, ``min <= cruise <= max``."""

    min: Speed
    max: Speed
    cruise: Speed

    @model_validator(mode="after")
    def _ordered(self) -> SpeedSpec:
        lo, hi, cruise = self.min, self.max, self.cruise
        assert lo is not None and hi is not None and cruise is not None
        if lo > hi:
            raise fail(f"max >= min = {show(lo)} m/s", got=show(hi), at=("max",))
        if not lo <= cruise <= hi:
            raise fail(
                f"cruise within [min, max] = [{show(lo)}, {show(hi)}] m/s",
                got=show(cruise),
                at=("cruise",),
            )
        return self


class AccelSpec(_Model):
    min: Deceleration
    max: Acceleration


class AircraftSpec(_Model):
    """A vehicle's whole aircraft, its defaults merged with its overrides: every key present,
    exactly one turn spec (``min_turn_radius`` or ``bank_max_deg``), speeds ordered."""

    min_turn_radius: PositiveMetres = None
    bank_max_deg: BankDeg = None
    bank_rate_max_deg_s: RollRate = None
    speed: SpeedSpec
    accel: AccelSpec

    @model_validator(mode="wrap")
    @classmethod
    def _complete(cls, data: Any, handler: ValidatorFunctionWrapHandler) -> Any:
        errors: list[PydanticCustomError] = []
        if isinstance(data, dict):
            radius, bank = data.get("min_turn_radius"), data.get("bank_max_deg")
            if radius is not None and bank is not None:
                errors.append(fail("one of min_turn_radius and bank_max_deg", got="both"))
            elif radius is None and bank is None:
                errors.append(
                    missing(
                        ": give min_turn_radius (m) or bank_max_deg (deg)", at=("min_turn_radius",)
                    )
                )
            if data.get("bank_rate_max_deg_s") is None:
                errors.append(missing(" (the roll rate, deg/s)", at=("bank_rate_max_deg_s",)))
        try:
            spec = handler(data)
        except ValidationError as exc:
            raise_all(cls.__name__, errors, data, earlier=exc)
            raise  # pragma: no cover - raise_all always raises when given an earlier error
        raise_all(cls.__name__, errors, data)
        return spec


class PlannerIn(_Model):
    grid_points: Annotated[int | None, integer("an integer >= 1 (the paper's m)", 1)] = None
    directions: Annotated[int | None, integer("an integer >= 1 (the paper's n)", 1)] = None
    margin: NonNegativeMetres = None
    corner_routes: Flag = None
    tangent_routes: Flag = None
    refine: Flag = None


class DeconflictionIn(_Model):
    safety_distance: PositiveMetres = None
    priority: list[VehicleId] | None = None
    arrival: Annotated[str | None, choice("simultaneous", "cruise")] = None
    altitude_layers: (
        list[
            Annotated[
                float,
                number("an altitude above home in metres > 0", lambda x: x > 0, optional=False),
            ]
        ]
        | None
    ) = None
    time_limit_s: Seconds = None
    start_tolerance_s: Annotated[
        float | None, number("a time in seconds >= 0", lambda x: x >= 0)
    ] = None
    speed_headroom_ms: Annotated[
        float | None, number("an airspeed in m/s >= 0", lambda x: x >= 0)
    ] = None

    @model_validator(mode="after")
    def _distinct(self) -> DeconflictionIn:
        errors = [
            fail("each vehicle once", got=f'"{vid}" a second time', at=("priority", i))
            for i, vid in enumerate(self.priority or [])
            if vid in (self.priority or [])[:i]
        ]
        layers = self.altitude_layers or []
        errors += [
            fail("distinct altitudes", got=f"{show(layer)} twice", at=("altitude_layers", i))
            for i, layer in enumerate(layers)
            if layer in layers[:i]
        ]
        raise_all(type(self).__name__, errors, self)
        return self


class LandIn(_Model):
    point: PositionIn
    heading: Heading


class TakeoffIn(_Model):
    pitch_deg: PitchDeg = None
    altitude: PositiveMetres = None


class MissionIn(_Model):
    """Mission settings; every key optional (defaults in the model, vehicles override)."""

    autopilot: Annotated[str | None, choice("ardupilot", "px4")] = None
    start: Annotated[str | None, choice("hold", "immediate")] = None
    end: Annotated[str | None, choice("loiter", "rtl", "land")] = None
    land: LandIn | None = None
    takeoff: TakeoffIn | None = None
    max_deviation: PositiveMetres = None
    speed_step: Speed = None
    max_items: Annotated[int | None, integer("an integer >= 2", 2)] = None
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
            raise fail("a zone with either `polygon: [positions]` or `geojson: <file>`")
        if self.geojson is not None and (self.id is not None or self.holes is not None):
            raise fail("`geojson: <file>` alone (ids and holes come from the file)")
        return self


class WindBandIn(_Model):
    """A wind (m/s, the compass direction it blows from) up to ``below_m`` above home."""

    below_m: Annotated[
        float | None, number("an altitude above home in metres > 0", lambda x: x > 0)
    ] = None
    speed: WindSpeed
    from_deg: WindFrom


class WindIn(WindBandIn):
    """``wind: {speed, from_deg}``: one wind at every altitude."""

    @model_validator(mode="after")
    def _no_band_top(self) -> WindIn:
        if self.below_m is not None:
            raise fail(
                "no below_m in a single wind (winds by altitude are a list of bands)",
                got=show(self.below_m),
                at=("below_m",),
            )
        return self


class WindBandsIn(RootModel[list[WindBandIn]]):
    """``wind: [{below_m, speed, from_deg}, ..., {speed, from_deg}]``: bands from the ground up,
    ascending ``below_m``; the last band has none (it reaches all the way up)."""

    @model_validator(mode="after")
    def _ascending(self) -> WindBandsIn:
        bands = self.root
        if not bands:
            raise fail("at least one wind band", got="[]")
        errors: list[PydanticCustomError] = []
        last = len(bands) - 1
        for i, band in enumerate(bands[:last]):
            if band.below_m is None:
                errors.append(
                    missing(
                        ": every band but the last gives its top, below_m (m above home)",
                        at=(i, "below_m"),
                    )
                )
        if bands[last].below_m is not None:
            errors.append(
                fail(
                    "no below_m on the last band (it reaches all the way up)",
                    got=show(bands[last].below_m),
                    at=(last, "below_m"),
                )
            )
        tops = [(i, b.below_m) for i, b in enumerate(bands) if b.below_m is not None]
        for (_, low), (i, high) in zip(tops, tops[1:], strict=False):
            if high <= low:
                errors.append(
                    fail(
                        f"below_m above the band before ({show(low)} m)",
                        got=show(high),
                        at=(i, "below_m"),
                    )
                )
        raise_all(type(self).__name__, errors, bands)
        return self


class SiteIn(_Model):
    """The site's weather: ``temperature_c`` (None: ISA at the origin's elevation)."""

    temperature_c: Celsius = None


class TopIn(_Model):
    """The top level: which sections exist. Each section is validated by its own model."""

    version: Annotated[int, PlainValidator(_version)]
    name: Text = None
    origin: Any = None
    aircraft: Any = None
    planner: Any = None
    deconfliction: Any = None
    mission: Any = None
    site: Any = None
    wind: Any = None
    vehicles: Any
    no_fly_zones: Any = None


#: the model of each top-level section (for validation and for "did you mean" suggestions)
SECTIONS: dict[str, type[BaseModel]] = {
    "origin": OriginIn,
    "aircraft": AircraftIn,
    "planner": PlannerIn,
    "deconfliction": DeconflictionIn,
    "mission": MissionIn,
    "site": SiteIn,
    "wind": WindBandIn,
    "vehicles": VehicleIn,
    "no_fly_zones": ZoneIn,
}
