"""The whole-flight check of a fleet: occupancies as planned and as commanded, and the verdict.

``planned``: the route is the planned trajectory on the planned curve (continued straight to the
mission's last route waypoint when the end is placed beyond B). ``commanded``: the route is what
the items command (:func:`clotho_mission.mission.as_flown.as_commanded_trajectory`: the legs at
the commanded speeds). Everything else (holds, run-ins, ends) is read from the items in both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from clotho_mission.flight.release_model import SITL_MODEL, PursuitModel
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.wind import airspeed_for_ms
from clotho_mission.mission.as_flown import as_commanded_trajectory
from clotho_mission.mission.items import MissionItem
from clotho_mission.safety.loiter_ring import LoiterScaling, flown_hold
from clotho_mission.safety.occupancy import (
    Occupancy,
    Track,
    extend_track,
    mission_shape,
    occupancy,
    planned_track,
    runin_key,
)
from clotho_mission.safety.runin import runin_legs
from clotho_mission.safety.search import search_approaches
from clotho_mission.safety.separation import (
    PhaseApproach,
    losses,
    per_phase_minimum,
)
from clotho_mission.scenario.model import Aircraft
from clotho_mission.timing.trajectory import Trajectory

Model = Literal["planned", "commanded"]


@dataclass(frozen=True)
class Flight:
    """What the check needs of one vehicle."""

    id: str
    items: tuple[MissionItem, ...]
    path: Path
    trajectory: Trajectory
    altitude_m: float
    aircraft: Aircraft
    rtl_altitude_m: float = 100.0
    autopilot: str = "ardupilot"
    #: the site temperature the speeds were converted at (None: ISA)
    site_temperature_c: float | None = None
    #: the steady wind (east, north m/s) at the route's altitude: the commanded route flies in it
    wind_en_ms: tuple[float, float] = (0.0, 0.0)
    #: the strongest wind (m/s) its loiters may see: widens their rings (occupancy.loiter_band_m)
    wind_max_ms: float = 0.0


@dataclass(frozen=True)
class WholeFlightReport:
    """Every pair's closest approach per pair of phases, for one model of the flight."""

    model: Model
    safety_distance_m: float
    approaches: tuple[PhaseApproach, ...]
    per_phase: dict[str, PhaseApproach] = field(default_factory=dict)

    @property
    def losses(self) -> list[PhaseApproach]:
        return losses(self.approaches, self.safety_distance_m)

    @property
    def advice(self) -> list[PhaseApproach]:
        return [a for a in self.approaches if a.advisory and a.min_m < self.safety_distance_m]

    @property
    def min_m(self) -> float:
        return min((a.min_m for a in self.approaches if not a.advisory), default=math.inf)

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "min_m": None if math.isinf(self.min_m) else self.min_m,
            "phases": [
                {
                    "phases": key,
                    "a": a.a,
                    "phase_a": a.phase_a,
                    "b": a.b,
                    "phase_b": a.phase_b,
                    "min_m": a.min_m,
                    "t_s": a.t_s,
                    "place_en_m": list(a.place_en_m) if a.place_en_m is not None else None,
                }
                for key, a in self.per_phase.items()
            ],
            "losses": [a.message(self.safety_distance_m) for a in self.losses],
            "advice": [a.message(self.safety_distance_m) for a in self.advice],
        }


def route_track(flight: Flight, frame: Any, model: Model) -> Track:
    """The timed route from A to the mission's last route waypoint (t = 0 at A)."""
    if model == "commanded":
        c = as_commanded_trajectory(
            flight.items,
            frame,
            autopilot=flight.autopilot,
            site_temperature_c=flight.site_temperature_c,
            wind_en_ms=flight.wind_en_ms,
        )
        return Track(c.t_s, c.east_m, c.north_m, c.up_m)
    traj = flight.trajectory
    track = planned_track(flight.path, traj, flight.altitude_m)
    shape = mission_shape(flight.items, frame)
    last = flight.items[shape.route_last]
    e, n, _ = frame.to_enu(last.lat_deg, last.lon_deg, _home_alt_m(frame) + last.z)
    return extend_track(track, (float(e), float(n), float(last.z)), float(traj.v_ms[-1]))


def _home_alt_m(frame: Any) -> float:
    origin = getattr(frame, "origin", None)
    return float(origin.alt_m) if origin is not None else 0.0


def runin_speed_ms(flight: Flight) -> float:
    """The true airspeed of the hold and the run-in into A."""
    v_a = float(flight.trajectory.v_ms[0])  # in still air the planned speed is the airspeed
    if flight.wind_en_ms != (0.0, 0.0):  # in wind it is a ground speed: the airspeed at A
        v_a = float(airspeed_for_ms(v_a, flight.path.start_pose[2], flight.wind_en_ms))
    return v_a


def flight_occupancy(
    flight: Flight,
    frame: Any,
    model: Model,
    release_model: PursuitModel = SITL_MODEL,
    track: Track | None = None,
) -> Occupancy:
    """One vehicle's whole flight under ``model`` (``track``: its :func:`route_track`, when the
    caller has it)."""
    if track is None:
        track = route_track(flight, frame, model)
    return occupancy(
        flight.id,
        flight.items,
        frame,
        track,
        turn_radius_m=flight.aircraft.min_turn_radius_m,
        runin_speed_ms=runin_speed_ms(flight),
        release_model=release_model,
        rtl_altitude_m=flight.rtl_altitude_m,
        wind_ms=flight.wind_max_ms,
        loiter_airspeed_ms=flight.aircraft.speed.max_ms,
        loiter_scaling=loiter_scaling(flight, frame),
    )


def loiter_scaling(flight: Flight, frame: Any) -> LoiterScaling | None:
    """How ``flight``'s autopilot scales its loiters at the site (:mod:`.loiter_ring`)."""
    return LoiterScaling.for_site(flight.autopilot, _home_alt_m(frame), flight.site_temperature_c)


def check_whole_flight(
    flights: Sequence[Flight],
    frame: Any,
    safety_distance_m: float,
    model: Model = "planned",
    release_model: PursuitModel = SITL_MODEL,
) -> WholeFlightReport:
    """The whole-flight separation of a fleet under one model (module docstring): every loss and
    piece of advice, and the closest approach per pair of phases, found through a spatial index
    (:func:`clotho_mission.safety.search.search_approaches`, the same as comparing every pair)."""
    return check_whole_flights(flights, frame, safety_distance_m, (model,), release_model)[0]


def check_whole_flights(
    flights: Sequence[Flight],
    frame: Any,
    safety_distance_m: float,
    models: Sequence[Model] = ("planned", "commanded"),
    release_model: PursuitModel = SITL_MODEL,
) -> tuple[WholeFlightReport, ...]:
    """:func:`check_whole_flight` under each of ``models``, each report the same as alone. What
    costs is shared: the run-in legs of every vehicle under every model are flown in one batch
    (:func:`clotho_mission.safety.runin.runin_legs`; a run-in flies into A as the route track
    starts it, which the two models place apart by the items' coordinate rounding, so they are
    distinct legs, flown together)."""
    tracks = {m: [route_track(f, frame, m) for f in flights] for m in models}
    keys = []
    for k, f in enumerate(flights):
        shape = mission_shape(f.items, frame)
        if shape.hold is None:
            continue
        hold, v_a = flown_hold(shape.hold, loiter_scaling(f, frame)), runin_speed_ms(f)
        for m in models:
            a_en = (float(tracks[m][k].east_m[0]), float(tracks[m][k].north_m[0]))
            keys.append(
                runin_key(
                    hold, a_en, v_a, release_model, hold_speed_ms=v_a * shape.hold_speed_ratio
                )
            )
    runin_legs(keys)  # one batch; occupancy() below finds them remembered
    reports = []
    for m in models:
        occupancies = [
            flight_occupancy(f, frame, m, release_model, track)
            for f, track in zip(flights, tracks[m])
        ]
        approaches = search_approaches(occupancies, safety_distance_m)
        reports.append(
            WholeFlightReport(
                m, safety_distance_m, tuple(approaches), per_phase_minimum(approaches)
            )
        )
    return tuple(reports)
