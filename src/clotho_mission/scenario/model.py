"""The validated scenario as frozen values: ENU metres, radians, m/s — what every later stage reads.

These are pure values. Nothing here reads files or depends on pyproj or shapely; the loader
(:mod:`clotho_mission.scenario.loader`) builds them from a scenario file, after which positions are
in the scenario's local East-North-Up frame (metres from the origin) and headings are ENU math
angles (0 = east, counter-clockwise, radians). Files speak compass degrees; see
:func:`compass_deg_to_enu_rad`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

Point2 = tuple[float, float]
Ring = tuple[Point2, ...]

Arrival = Literal["simultaneous", "cruise"]
Autopilot = Literal["ardupilot", "px4"]
StartMode = Literal["hold", "immediate"]
EndMode = Literal["loiter", "rtl", "land"]


def compass_deg_to_enu_rad(compass_deg: float) -> float:
    """Compass heading (0 = north, clockwise, degrees) to ENU math angle in (-pi, pi].

    heading_rad = radians(90 - compass_deg), wrapped: compass 45 -> pi/4, 67.5 -> pi/8,
    180 -> -pi/2.
    """
    rad = math.radians(90.0 - compass_deg)
    # wrap into (-pi, pi] so that equal headings compare equal
    rad = math.remainder(rad, math.tau)
    if rad <= -math.pi:
        rad += math.tau
    return rad


def enu_rad_to_compass_deg(heading_rad: float) -> float:
    """ENU math angle (radians) back to a compass heading in [0, 360) degrees."""
    deg = (90.0 - math.degrees(heading_rad)) % 360.0
    # a value a hair below 360 after the modulo is 0 to the user
    return 0.0 if deg >= 360.0 - 1e-12 else deg


@dataclass(frozen=True)
class Origin:
    """The ENU frame's origin: WGS84 latitude/longitude (degrees) and altitude (m).

    ``alt_m`` is used as the height of the topocentric origin above the ellipsoid; mission
    altitudes are relative to home, so the geoid offset never matters downstream.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True)
class SpeedLimits:
    """Admissible airspeeds (m/s): ``min_ms <= cruise_ms <= max_ms``, ``min_ms > 0``."""

    min_ms: float
    max_ms: float
    cruise_ms: float


@dataclass(frozen=True)
class AccelLimits:
    """Admissible tangential accelerations (m/s^2): ``min_ms2 < 0 < max_ms2``."""

    min_ms2: float
    max_ms2: float


@dataclass(frozen=True)
class Aircraft:
    """An aircraft's performance, with its turn limits already evaluated at ``speed.max_ms``.

    ``kappa_max_per_m`` is paper eq. (3); ``sigma_max_per_m2`` the per-metre form of eq. (4),
    g * phi_dot_max * sec^2(phi_max) / v^3 (see :mod:`clotho_mission.geometry.limits`).
    ``min_turn_radius_m`` and ``bank_max_deg`` are both filled: whichever the file gave, and the
    other derived from it at ``speed.max_ms``. Build a ``TurnLimits`` with
    ``TurnLimits(a.kappa_max_per_m, a.sigma_max_per_m2)``.
    """

    kappa_max_per_m: float
    sigma_max_per_m2: float
    min_turn_radius_m: float
    bank_max_deg: float
    bank_rate_max_deg_s: float
    speed: SpeedLimits
    accel: AccelLimits


@dataclass(frozen=True)
class Pose:
    """A position in the ENU frame (m) with an ENU math heading (rad, 0 = east, CCW)."""

    east_m: float
    north_m: float
    heading_rad: float


@dataclass(frozen=True)
class LandSettings:
    """Landing for ``mission.end: land``: touchdown point (ENU m) and approach heading (ENU rad)."""

    east_m: float
    north_m: float
    approach_heading_rad: float


@dataclass(frozen=True)
class TakeoffSettings:
    """An optional NAV_TAKEOFF: climb pitch (deg, as MAVLink param1) and altitude above home (m)."""

    pitch_deg: float = 15.0
    altitude_m: float = 50.0


@dataclass(frozen=True)
class MissionSettings:
    """How trajectories become MAVLink missions (the mission issue's ``mission:`` keys).

    ``hold_distance_m`` is how far upstream of the start point A (against the start heading) the
    centre of the NAV_LOITER_UNLIM hold is placed for ``start: hold``.
    """

    autopilot: Autopilot = "ardupilot"
    start: StartMode = "hold"
    end: EndMode = "loiter"
    land: LandSettings | None = None
    takeoff: TakeoffSettings | None = None
    max_deviation_m: float = 3.0
    speed_step_ms: float = 0.5
    max_items: int = 300
    loiter_radius_m: float = 80.0
    hold_distance_m: float = 400.0


@dataclass(frozen=True)
class Vehicle:
    """One aircraft of the fleet: start A and goal B (ENU poses), cruise altitude above home.

    ``mission`` is set only when the vehicle overrides some ``mission:`` keys; it is then the full,
    merged settings. Use :meth:`Scenario.mission_for` to get the settings that apply.
    """

    id: str
    start: Pose
    goal: Pose
    altitude_m: float
    aircraft: Aircraft
    mission: MissionSettings | None = None


@dataclass(frozen=True)
class Zone:
    """A polygonal no-fly zone in ENU metres.

    Rings are not closed (the first vertex is not repeated); the exterior is counter-clockwise and
    holes are clockwise (shapely's ``orient(sign=1.0)`` convention). Build a shapely polygon with
    ``shapely.Polygon(zone.exterior, zone.holes)``; this module stays free of shapely.
    """

    id: str
    exterior: Ring
    holes: tuple[Ring, ...] = ()
    #: where the zone came from: "inline" or "<geojson file>#<feature index>"
    source: str = "inline"

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(min_east, min_north, max_east, max_north) of the exterior."""
        east = [p[0] for p in self.exterior]
        north = [p[1] for p in self.exterior]
        return (min(east), min(north), max(east), max(north))


@dataclass(frozen=True)
class PlannerSettings:
    """Graph planner parameters: the paper's m (grid points) and n (directions), zone growth."""

    grid_points: int = 16
    directions: int = 6
    margin_m: float = 0.0
    corner_routes: bool = True
    tangent_routes: bool = True
    refine: bool = True


@dataclass(frozen=True)
class DeconflictionSettings:
    """Time deconfliction parameters (paper section 4).

    ``priority`` lists every vehicle id, highest priority first (the loader fills it with the
    order of ``vehicles`` and appends any vehicle the file did not list).
    ``start_tolerance_s`` is the start-time error (either way, relative between any two aircraft)
    the plan must survive. 0 plans separation for exact timing only, as the paper does; such plans
    typically break R_safe with 0.1 s of error, while aircraft released from holds pass their
    start points seconds apart, hence the default of 2 s.
    ``speed_headroom_ms`` is airspeed the schedule leaves unused at each end of every aircraft's
    range (it plans ground speeds in ``[min + h, max - h]``) for the time-keeping controller to
    correct with: a schedule that runs at the range's limit leaves the controller no authority
    there, and gusts and airspeed bias then move the aircraft along its path unchecked. 0 (the
    paper's choice) plans over the whole range; None (unset) lets the planner choose: 0 in still
    air, in a wind the most of 1 / 0.5 / 0 m/s the fleet can be deconflicted with
    (:mod:`clotho_mission.timing.headroom`).
    """

    safety_distance_m: float = 20.0
    priority: tuple[str, ...] = ()
    arrival: Arrival = "simultaneous"
    altitude_layers_m: tuple[float, ...] = ()
    time_limit_s: float = 10.0
    start_tolerance_s: float = 2.0
    speed_headroom_ms: float | None = None


@dataclass(frozen=True)
class Site:
    """The site's weather. ``temperature_c`` None means the ISA temperature at the origin's
    elevation (used to turn true airspeed into the autopilot's equivalent airspeed)."""

    temperature_c: float | None = None


@dataclass(frozen=True)
class WindBand:
    """A steady wind from the top of the band below up to ``below_m`` (m above home; None: all
    the way up). ``from_deg`` is the compass direction it blows FROM (meteorological)."""

    speed_ms: float
    from_deg: float
    below_m: float | None = None

    @property
    def vector_ms(self) -> Point2:
        """(east, north) velocity of the air in m/s: it moves toward ``from_deg + 180``."""
        toward = math.radians(self.from_deg + 180.0)
        return (self.speed_ms * math.sin(toward), self.speed_ms * math.cos(toward))


@dataclass(frozen=True)
class Wind:
    """The scenario's wind by altitude band, lowest first; no bands is still air.

    An altitude exactly at a band's ``below_m`` belongs to the band above it.
    """

    bands: tuple[WindBand, ...] = ()

    @property
    def is_still(self) -> bool:
        return all(b.speed_ms == 0.0 for b in self.bands)

    def band_at(self, altitude_m: float) -> WindBand | None:
        """The band that holds ``altitude_m`` (m above home), None in still air."""
        for band in self.bands:
            if band.below_m is None or altitude_m < band.below_m:
                return band
        return self.bands[-1] if self.bands else None

    def vector_at(self, altitude_m: float) -> Point2:
        """(east, north) air velocity in m/s at ``altitude_m`` above home; (0, 0) in still air."""
        band = self.band_at(altitude_m)
        return band.vector_ms if band is not None else (0.0, 0.0)


@dataclass(frozen=True)
class Scenario:
    """A whole validated scenario.

    ``site`` and ``wind`` are the weather (defaults: ISA, still air). ``source`` is the scenario
    file's path as given; ``echo`` the validated scenario as a JSON-able
    dict (defaults filled, GeoJSON zones inlined as lat/lon polygons) for fleet_plan.json; it is
    itself a valid scenario document. Treat it as read-only.
    """

    name: str
    source: str
    origin: Origin
    vehicles: tuple[Vehicle, ...]
    zones: tuple[Zone, ...]
    planner: PlannerSettings
    deconfliction: DeconflictionSettings
    mission: MissionSettings
    site: Site = Site()
    wind: Wind = Wind()
    echo: dict[str, Any] = field(default_factory=dict, compare=False, hash=False, repr=False)

    def vehicle(self, vehicle_id: str) -> Vehicle:
        """The vehicle with this id (KeyError if there is none)."""
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise KeyError(vehicle_id)

    def mission_for(self, vehicle_id: str) -> MissionSettings:
        """The mission settings that apply to one vehicle: its overrides, else the scenario's."""
        own = self.vehicle(vehicle_id).mission
        return own if own is not None else self.mission

    @property
    def vehicles_by_priority(self) -> tuple[Vehicle, ...]:
        """Vehicles in ``deconfliction.priority`` order, highest first."""
        by_id = {v.id: v for v in self.vehicles}
        return tuple(by_id[i] for i in self.deconfliction.priority)
