"""The release's pure core: when to release each vehicle from its hold, and when to refuse.

No threads, links or clocks here (h11 style: the caller brings its own I/O and time): every
function takes the time it needs, observations are values, and what to do comes back as commands
(:class:`Observe`, :class:`Release`, :class:`Refusal`). :mod:`clotho_mission.fleet.release` is
the adapter that reads positions, sends DO_SET_MISSION_CURRENT and sleeps; a companion-computer
daemon can drive the same core for its one vehicle.

* the gate: all vehicles or none unless partial release is allowed (:func:`all_or_none`);
* the fitness rules: a vehicle must report a position and circle its hold (:func:`circling`,
  :func:`untimeable`);
* the schedule: from each vehicle's observed position on its hold and the pursuit model of
  :mod:`clotho_mission.flight.release_model`, the earliest common passage of A, T0 (or the
  requested ``--at``), and each vehicle's release instant (:func:`predict`, :func:`choose`);
* the timing of one vehicle's release, a state machine, is :mod:`.release_timing`'s.

Times are fleet-clock Unix seconds; ``time_scale`` is vehicle seconds per fleet-clock second.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, replace
from datetime import datetime, timezone

from clotho_mission.flight.air_mass import pooled_winds
from clotho_mission.flight.l1_batch import SpeedRamp
from clotho_mission.flight.release_model import (
    ArrivalCurve,
    FlightState,
    Hold,
    PhaseTable,
    PursuitModel,
    arrival_curve,
    best_common_arrival,
    earliest_common_arrival,
    hold_turn_s,
    loiter_period_s,
    schedule_for,
)
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.airspeed import eas_to_tas_factor
from clotho_mission.mission.autopilot_speed import ARDUPLANE
from clotho_mission.scenario.model import Origin

#: seconds (fleet clock) between computing the schedule and the earliest release
SCHEDULE_LEAD_S = 1.0
#: vehicle seconds before its release at which a vehicle's position is read again (each time
#: the release is re-aimed at the planned point of the circle)
REFINE_LEADS_S = (10.0, 3.0)
REFINE_LEAD_S = REFINE_LEADS_S[0]
#: an aircraft "circles its hold" within this fraction of the radius, with a radial speed
#: below this fraction of its speed (SITL holds 108-128 m on 120 m, radial speed < 0.2 V)
CIRCLING_RADIUS_TOLERANCE = 0.25
CIRCLING_RADIAL_TOLERANCE = 0.35
#: vehicle seconds to wait for every aircraft to circle its hold, and between readings
CIRCLING_WAIT_S = 60.0
CIRCLING_POLL_S = 2.0
#: fleet-clock s a release may be off (threads, link): the least moved by it are preferred
RELEASE_ERROR_S = 0.5
#: fleet-clock seconds from our release instant to the autopilot acting on it (threads, link,
#: the autopilot's loop): under 0.02 s at SITL speedup 10 (no bias left in 45 releases)
COMMAND_LATENCY_S = 0.01
#: loiter turns ahead over which a release is sought (a prediction that takes long on a loaded
#: host leaves less of it: seconds of wall time are ten times as many at a SITL speed-up of 10)
HORIZON_TURNS = 4.0

Local = tuple[EnuFrame, Hold, tuple[float, float]]


@dataclass(frozen=True)
class Observation:
    """A vehicle's position and ground velocity, and the fleet-clock time it was received."""

    clock_s: float
    lat_deg: float
    lon_deg: float
    vn_ms: float
    ve_ms: float
    alt_amsl_m: float | None = None
    wind: tuple[float, float] | None = None  # the vehicle's own estimate (WIND), east, north


def hold_wind(obs: Observation, expected: tuple[float, float] | None) -> tuple[float, float]:
    """The wind the release is predicted in: the vehicle's own estimate when it sends one (it is
    measured now, where the aircraft flies: the autopilot's EKF from airspeed and ground
    velocity), else the scenario's (a forecast for the site), else still air."""
    if obs.wind is not None and all(math.isfinite(x) for x in obs.wind):
        return obs.wind
    return expected if expected is not None else (0.0, 0.0)


@dataclass(frozen=True)
class ReleaseGeometry:
    """What a timed release needs from the mission on board: the hold and the point A."""

    hold_lat_deg: float
    hold_lon_deg: float
    radius_m: float
    clockwise: bool
    airspeed_ms: float | None
    a_lat_deg: float
    a_lon_deg: float
    #: the airspeed item between the hold and A, which the release runs (None: none; the hold
    #: is flown faster than the run-in in wind, mission.hold_speed)
    runin_airspeed_ms: float | None = None

    def local(self) -> Local:
        """ENU frame centred on A, the hold in it, and A (the origin)."""
        frame = EnuFrame(Origin(self.a_lat_deg, self.a_lon_deg, 0.0))
        e, n, _ = frame.to_enu(self.hold_lat_deg, self.hold_lon_deg)
        hold = Hold(float(e), float(n), self.radius_m, self.clockwise, self.airspeed_ms or 0.0)
        return frame, hold, (0.0, 0.0)

    def state(self, frame: EnuFrame, obs: Observation) -> FlightState:
        e, n, _ = frame.to_enu(obs.lat_deg, obs.lon_deg)
        return FlightState(float(e), float(n), obs.ve_ms, obs.vn_ms)


@dataclass(frozen=True)
class PlannedRelease:
    """One row of a timed release schedule (fleet clock, Unix seconds)."""

    id: str
    release_at_utc_s: float
    predicted_a_utc_s: float
    time_to_a_s: float  # vehicle seconds from the release to A
    sensitivity: float = 1.0  # d arrival / d release: s late over A per s of late release


@dataclass(frozen=True)
class Plan:
    """One vehicle's scheduled release, with what re-timing it needs."""

    row: PlannedRelease
    t0_utc_s: float
    hold: Hold
    frame: EnuFrame
    target: tuple[float, float]
    table: PhaseTable | None = None


# -- commands the core gives -------------------------------------------------------------------


@dataclass(frozen=True)
class Refusal:
    """Command: do not release vehicle ``id``, and tell the operator ``reason``."""

    id: str
    reason: str


# -- the gate and the fitness rules --------------------------------------------------------------


def all_or_none(
    vehicles: Sequence[str], ready: Collection[str], allow_partial: bool
) -> tuple[list[str], list[Refusal]]:
    """The vehicles to go on with (in ``vehicles`` order), and refusals for the ready ones held
    back: the fleet was deconflicted as a whole, so all or none unless ``allow_partial``."""
    going = [v for v in vehicles if v in ready]
    if len(going) < len(vehicles) and not allow_partial:
        missing = ", ".join(v for v in vehicles if v not in ready)
        reason = f"not released: {missing} not ready (use --partial to release the rest)"
        return [], [Refusal(v, reason) for v in going]
    return going, []


def circling(geometry: ReleaseGeometry, obs: Observation | None) -> bool:
    """Whether an observation shows the aircraft on its hold circle, flying round it (no
    observation counts as circling here: it gets its own refusal, :func:`untimeable`)."""
    if obs is None:
        return True
    frame, hold, _ = geometry.local()
    state = geometry.state(frame, obs)
    re, rn = state.east_m - hold.east_m, state.north_m - hold.north_m
    radius = math.hypot(re, rn)
    if abs(radius - hold.radius_m) > CIRCLING_RADIUS_TOLERANCE * hold.radius_m:
        return False
    speed = max(state.speed_ms, 0.1)
    radial = (re * state.ve_ms + rn * state.vn_ms) / max(radius, 1.0)
    return abs(radial) < CIRCLING_RADIAL_TOLERANCE * speed and state.speed_ms > 3.0


def not_circling(
    geometries: Mapping[str, ReleaseGeometry], observations: Mapping[str, Observation | None]
) -> list[str]:
    """The vehicles whose last observation shows them not (yet) circling their holds: a
    prediction round the circle from an aircraft crossing it is wrong by tens of seconds (seen in
    SITL), so they are read again, for up to :data:`CIRCLING_WAIT_S`."""
    return [v for v, g in geometries.items() if not circling(g, observations.get(v))]


def untimeable(
    vehicles: Sequence[str],
    observations: Mapping[str, Observation | None],
    still_not_circling: Collection[str],
) -> list[Refusal]:
    """Refusals for the vehicles whose release cannot be timed: no position, or not circling."""
    refusals = []
    for v in vehicles:
        if v in still_not_circling and observations.get(v) is not None:
            refusals.append(
                Refusal(
                    v,
                    f"is not circling its hold (still {CIRCLING_WAIT_S:.0f} s after the first "
                    "reading: off the circle or not flying round it), so its release cannot be "
                    "timed; wait until it circles, or `start --simultaneous`",
                )
            )
        elif observations.get(v) is None:
            refusals.append(
                Refusal(
                    v,
                    "reports no position (GLOBAL_POSITION_INT), so its release cannot be timed; "
                    "`start --simultaneous` releases every vehicle at one moment instead",
                )
            )
    return refusals


# -- the schedule --------------------------------------------------------------------------------


def eas_to_tas(alt_amsl_m: float) -> float:
    """TAS / EAS in ISA (mission.airspeed.eas_to_tas_factor), altitude clipped to the troposphere."""
    return eas_to_tas_factor(max(-500.0, min(alt_amsl_m, 11000.0)))


def hold_speed(
    geometry: ReleaseGeometry, state: FlightState | None, alt_amsl_m: float | None = None
) -> float:
    """The hold's commanded airspeed as true airspeed, else the observed ground speed, else 20.

    The commanded airspeed first: in a loiter the ground speed swings by +-1 m/s with the bank
    and the energy controller (measured in SITL), and one sample of it, carried over a
    1 km run-in, missed A by seconds. ArduPlane's airspeed demand is equivalent airspeed; without
    wind the ground speed is the true airspeed, so it is scaled by :func:`eas_to_tas` at the
    observed altitude.
    """
    if geometry.airspeed_ms:
        return geometry.airspeed_ms * eas_to_tas(alt_amsl_m or 0.0)
    if state is not None and state.speed_ms > 0.5:
        return state.speed_ms
    return 20.0


def runin_ramp(geometry: ReleaseGeometry, hold_tas_ms: float) -> SpeedRamp | None:
    """The run-in's speed change when the release runs an airspeed item (ArduPlane's response),
    its true airspeed in the ratio of the two commands (both EAS at about the same altitude)."""
    run, hold = geometry.runin_airspeed_ms, geometry.airspeed_ms
    if not (run and hold) or run == hold:
        return None
    runin = hold_tas_ms * run / hold
    return SpeedRamp(runin, *ARDUPLANE.step_timing(hold_tas_ms, runin))


def horizon_s(hold: Hold, speed_ms: float) -> float:
    """Vehicle seconds of releases to consider: HORIZON_TURNS turns of the hold in its wind."""
    return HORIZON_TURNS * hold_turn_s(hold, speed_ms) + 5.0


def observe_at(
    geometries: Mapping[str, ReleaseGeometry], at_utc_s: float, time_scale: float
) -> float:
    """When to read the positions for a release at ``--at``: shortly before, not now (the circle
    prediction drifts); the window covers the release horizon plus the way to A."""

    def window_s(geometry: ReleaseGeometry) -> float:
        _, hold, _ = geometry.local()
        speed = hold_speed(geometry, None)
        way = math.hypot(hold.east_m, hold.north_m) + hold.radius_m
        return horizon_s(hold, speed) + 2.0 * way / speed + 10.0

    window = max(window_s(g) for g in geometries.values())
    return at_utc_s - window / time_scale - SCHEDULE_LEAD_S


@dataclass(frozen=True)
class Prediction:
    """Each observed vehicle's passage of A against its release instant, in fleet-clock seconds
    after ``origin``."""

    origin_s: float
    curves: Mapping[str, ArrivalCurve]
    periods_s: Mapping[str, float]
    local: Mapping[str, Local]
    tables: Mapping[str, PhaseTable]


def predict(
    geometries: Mapping[str, ReleaseGeometry],
    models: Mapping[str, PursuitModel],
    observations: Mapping[str, Observation],
    now_s: float,
    at_utc_s: float | None,
    time_scale: float,
    winds: Mapping[str, tuple[float, float]] | None = None,
) -> Prediction:
    """Predict, from each vehicle's observation at ``now_s``, its passage of A for every release
    over the next loiter turns (from the earliest release that leaves time to refine), in the
    wind the fleet's estimates pool (flight.air_mass), else :func:`hold_wind`'s."""
    curves, periods, tables, local = {}, {}, {}, {}  # by vehicle
    pooled = pooled_winds({v: o.wind for v, o in observations.items()}, winds,
                          {v: o.alt_amsl_m for v, o in observations.items()})  # fmt: skip
    for v, obs in observations.items():
        geometry = geometries[v]
        frame, hold, target = geometry.local()
        state = geometry.state(frame, obs)
        speed = hold_speed(geometry, state, obs.alt_amsl_m)
        we, wn = pooled.get(v) or hold_wind(obs, (winds or {}).get(v))
        hold = replace(hold, airspeed_ms=speed, wind_e_ms=we, wind_n_ms=wn,
                       ramp=runin_ramp(geometry, speed))  # fmt: skip
        local[v] = (frame, hold, target)
        periods[v] = loiter_period_s(state, hold)
        # vehicle seconds after the observation: the earliest release leaves time to refine
        first = (now_s - obs.clock_s + SCHEDULE_LEAD_S) * time_scale + REFINE_LEAD_S
        last = first + max(horizon_s(hold, speed), loiter_period_s(state, hold))
        if at_utc_s is not None:
            last = max(last, (at_utc_s - obs.clock_s) * time_scale)
        curve = arrival_curve(
            state, hold, target, earliest_s=first, latest_s=last, model=models[v], step_s=0.1
        )
        tables[v] = PhaseTable.from_curve(state, hold, curve)
        shift = obs.clock_s - now_s
        curves[v] = ArrivalCurve(
            curve.release_s / time_scale + shift,
            curve.arrival_s / time_scale + shift,
            curve.step_s / time_scale,
        )
    return Prediction(now_s, curves, periods, local, tables)


def choose(
    prediction: Prediction, ready_s: float, at_utc_s: float | None, time_scale: float
) -> tuple[dict[str, Plan], list[Refusal]]:
    """T0 and each vehicle's release instant, none before ``ready_s`` + the leads (the time the
    prediction was done); or, when there is no such T0, a refusal for every predicted vehicle."""
    origin = prediction.origin_s
    if not prediction.curves:
        return {}, []
    ready_at = ready_s + SCHEDULE_LEAD_S + REFINE_LEAD_S / time_scale - origin
    curves = {k: c.trimmed(ready_at) for k, c in prediction.curves.items()}
    not_before = -math.inf if at_utc_s is None else at_utc_s - origin

    def refuse_all(reason: str) -> tuple[dict[str, Plan], list[Refusal]]:
        return {}, [Refusal(v, reason) for v in curves]

    try:
        t0 = earliest_common_arrival(list(curves.values()), not_before)
        if at_utc_s is None:
            # a loiter turn later at most, if that spares an aircraft a turn-round after release
            period = max(prediction.periods_s.values()) / time_scale
            t0 = best_common_arrival(list(curves.values()), t0, period, within_s=RELEASE_ERROR_S)
    except ValueError:
        return refuse_all(
            "no common passage time over the start points within the prediction "
            "horizon (are all aircraft circling their holds?)"
        )
    if at_utc_s is not None and t0 > not_before + 1e-6:
        return refuse_all(
            f"--at is too early: the fleet can pass its start points at "
            f"{_iso(origin + t0)} at the earliest"
        )
    plans = {}
    for v, curve in curves.items():
        s = schedule_for(curve, t0, origin, RELEASE_ERROR_S)
        frame, hold, target = prediction.local[v]
        row = PlannedRelease(v, s.release_s, s.arrival_s, s.time_to_a_s * time_scale, s.slope)
        plans[v] = Plan(row, origin + t0, hold, frame, target, prediction.tables.get(v))
    return plans, []


def _iso(seconds: float) -> str:
    return datetime.fromtimestamp(seconds, tz=timezone.utc).isoformat(timespec="milliseconds")
