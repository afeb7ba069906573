"""Release a fleet from its hold: `clotho-mission start`.

The mission skeleton parks each aircraft in a NAV_LOITER_UNLIM hold before its route. Releasing it
means setting its current mission item to the first route item A, the first NAV_WAYPOINT after the
hold (MAV_CMD_DO_SET_MISSION_CURRENT, acknowledged per vehicle). Nothing is armed here. Every
vehicle is connected and its on-board mission checked first.

Timed release (the default): the plan's t = 0 is every aircraft's passage of A, and the flight
from the hold circle into A takes a time that depends on where on the circle the aircraft is. So
each vehicle's position is read (GLOBAL_POSITION_INT, asked for with MAV_CMD_REQUEST_MESSAGE), the
pursuit model of :mod:`clotho_mission.flight.release_model` predicts its passage of A for every
release instant over the next loiter turns, and the earliest common passage instant T0 (or
``at_utc_s``, which then means T0) fixes each vehicle's own release time. Shortly before its
release each vehicle's position is read again and its release instant corrected. A vehicle that
reports no position cannot be timed: it is not released (nor the rest, unless ``allow_partial``)
and the error says so; nothing falls back silently to one moment.

Simultaneous release (``simultaneous=True``, ``start --simultaneous``): all vehicle threads wait at
a barrier for the release moment (``at_utc_s``, on an injected clock) and send together.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.errors import ClothoError, MissionError
from clotho_mission.fleet.clock import Clock, SystemClock
from clotho_mission.fleet.config import FleetConfig, VehicleConfig
from clotho_mission.fleet.links import LinkOpener, LinkPool, confirm_target
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.fleet.runner import _mission_client, check_autopilot, heartbeat_timeout_for
from clotho_mission.fleet.runner import _strip_vehicle as _strip
from clotho_mission.fleet.truth import Tuning, release_model
from clotho_mission.flight.release_model import (
    ArrivalCurve,
    FlightState,
    Hold,
    PhaseTable,
    PursuitModel,
    arrival_curve,
    best_common_arrival,
    earliest_common_arrival,
    loiter_period_s,
    retime_release,
    schedule_for,
)
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.airspeed import eas_to_tas_factor
from clotho_mission.mission.items import MissionItem
from clotho_mission.scenario.model import Origin

#: how long to wait for a GLOBAL_POSITION_INT after asking for one
POSITION_TIMEOUT_S = 2.0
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
#: the largest correction (vehicle seconds) a fresh position may make to a release
MAX_RETIME_S = 3.0
#: fleet-clock seconds from our release instant to the autopilot acting on it (threads, link,
#: the autopilot's loop): under 0.02 s at SITL speedup 10 (no bias left in 45 releases)
COMMAND_LATENCY_S = 0.01
#: loiter turns ahead over which a release is sought
HORIZON_TURNS = 2.0

#: longest single sleep while waiting for --at, so a long wait stays interruptible
_WAIT_STEP_S = 1.0


@dataclass(frozen=True)
class ReleaseResult:
    """One vehicle's release: which item it was set to, when, and whether it acknowledged."""

    id: str
    seq: int | None
    acknowledged: bool
    sent_at_utc_s: float | None = None
    error: str | None = None
    sysid: int | None = None
    #: timed release: the planned release instant and the predicted passage of A (fleet clock)
    release_at_utc_s: float | None = None
    predicted_a_utc_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "sysid": self.sysid,
            "seq": self.seq,
            "acknowledged": self.acknowledged,
            "sent_at_utc_s": self.sent_at_utc_s,
            "release_at_utc_s": self.release_at_utc_s,
            "predicted_a_utc_s": self.predicted_a_utc_s,
            "error": self.error,
        }


@dataclass(frozen=True)
class Observation:
    """A vehicle's position and ground velocity, and the fleet-clock time it was received."""

    clock_s: float
    lat_deg: float
    lon_deg: float
    vn_ms: float
    ve_ms: float
    alt_amsl_m: float | None = None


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

    def local(self) -> tuple[EnuFrame, Hold, tuple[float, float]]:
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


#: reads one vehicle's position: (link, sysid, compid, clock) -> Observation, or None if it has none
PositionSource = Callable[[Any, int, int, Clock], "Observation | None"]


def read_global_position(link: Any, sysid: int, compid: int, clock: Clock) -> Observation | None:
    """Ask the vehicle for one GLOBAL_POSITION_INT (MAV_CMD_REQUEST_MESSAGE) and wait for it.

    Older queued copies are dropped first, so the answer is fresh. None when none comes within
    :data:`POSITION_TIMEOUT_S` (MAVSDK's simulated vehicles publish no position).
    """
    link.drain(source_system=sysid, source_component=compid, types=("GLOBAL_POSITION_INT",))
    link.send_command_long(
        sysid,
        compid,
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        (float(mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT),),
    )
    msg = link.recv(
        ("GLOBAL_POSITION_INT",),
        source_system=sysid,
        source_component=compid,
        timeout_s=POSITION_TIMEOUT_S,
    )
    if msg is None:
        return None
    # vx is north, vy east (cm/s)
    return Observation(
        clock.time(),
        msg.lat / 1e7,
        msg.lon / 1e7,
        msg.vx / 100.0,
        msg.vy / 100.0,
        msg.alt / 1000.0,
    )


def release_geometry(
    items: Sequence[MissionItem], seq: int, vehicle: str = "vehicle"
) -> ReleaseGeometry:
    """The hold (the last NAV_LOITER_UNLIM before ``seq``), its airspeed (the last
    DO_CHANGE_SPEED airspeed before the hold, None if none) and A (item ``seq``)."""
    hold_index = max(
        (i for i in range(seq) if items[i].command == mavlink.MAV_CMD_NAV_LOITER_UNLIM),
        default=None,
    )
    if hold_index is None:
        raise MissionError(vehicle, f"no NAV_LOITER_UNLIM hold before item {seq}")
    hold = items[hold_index]
    speed = None
    for it in items[:hold_index]:
        if it.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0 and it.param1 == 0:
            speed = float(it.param2)
    radius = float(hold.param3)
    if radius == 0:
        raise MissionError(vehicle, f"the hold (item {hold_index}) has no loiter radius (param3)")
    a = items[seq]
    return ReleaseGeometry(
        hold.lat_deg, hold.lon_deg, abs(radius), radius > 0, speed, a.lat_deg, a.lon_deg
    )


def release_item(items: Sequence[MissionItem], vehicle: str = "vehicle") -> int:
    """Index of the first route item: the first NAV_WAYPOINT after the first NAV_LOITER_UNLIM.

    Raises MissionError when the mission has no hold (it would start on its own) or nothing after
    the hold to release to.
    """
    hold = next(
        (i for i, it in enumerate(items) if it.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM), None
    )
    if hold is None:
        raise MissionError(
            vehicle,
            "its mission has no NAV_LOITER_UNLIM hold, so there is nothing to release "
            "(plan with `mission: {start: hold}`)",
        )
    for index in range(hold + 1, len(items)):
        if items[index].command == mavlink.MAV_CMD_NAV_WAYPOINT:
            return index
    raise MissionError(vehicle, f"its mission has no NAV_WAYPOINT after the hold (item {hold})")


def release_fleet(
    config: FleetConfig,
    missions: Mapping[str, VehicleMission] | None = None,
    *,
    at_utc_s: float | None = None,
    clock: Clock | None = None,
    open_link: LinkOpener | None = None,
    heartbeat_timeout_s: float | None = None,
    allow_partial: bool = False,
    simultaneous: bool = False,
    model: PursuitModel | None = None,
    position_source: PositionSource | None = None,
    time_scale: float = 1.0,
    on_schedule: Callable[[list[PlannedRelease]], None] | None = None,
    tuning: Tuning | None = None,
) -> list[ReleaseResult]:
    """Release every vehicle to its first route item A; see the module docstring.

    Timed (default): each vehicle at its own instant so that all pass A at one predicted instant
    T0 (``at_utc_s`` if given, else the earliest the fleet can make). ``simultaneous``: all at
    ``at_utc_s`` (or now). ``time_scale`` is vehicle seconds per fleet-clock second (a SITL speed-up;
    1 for aircraft). ``position_source`` reads a vehicle's position (default
    :func:`read_global_position`); ``on_schedule`` sees the schedule before the first release.

    The release index is found in the mission read back from the vehicle (what it will fly); if
    ``missions`` gives the planned mission, the on-board one must match it, else that vehicle is
    not released. If any vehicle cannot be prepared, none is released (the fleet was
    deconflicted as a whole), unless ``allow_partial``.
    """
    clock = clock or SystemClock()
    model = model or PursuitModel()
    # the command's latency in vehicle seconds is part of every release-to-A time
    model = replace(model, lag_s=model.lag_s + COMMAND_LATENCY_S * time_scale)
    read_position = position_source or read_global_position
    vehicles = list(config.vehicles)
    prepared: dict[str, _Prepared] = {}
    results: dict[str, ReleaseResult] = {}
    with LinkPool(config, open_link, clock) as pool:

        def prepare(vehicle: VehicleConfig) -> None:
            sysid = vehicle.sysid
            try:
                link = pool.get(vehicle.connection)
                timeout = heartbeat_timeout_s or heartbeat_timeout_for(vehicle)
                peer = confirm_target(link, vehicle, timeout, clock)
                sysid = int(peer.sysid)
                planned = missions.get(vehicle.id) if missions else None
                rules = check_autopilot(vehicle, planned, peer) if planned else "generic"
                client = _mission_client(link, vehicle, sysid, clock, rules)
                on_board = tuple(client.download())
                if planned is not None:
                    differences = list(client.verify(planned.items, on_board, rules))
                    if differences:
                        raise MissionError(
                            vehicle.id,
                            f"the mission on board differs from the plan ({differences[0]}); "
                            "run `clotho-mission upload` first",
                        )
                seq = release_item(on_board, vehicle.id)
                geometry = None if simultaneous else release_geometry(on_board, seq, vehicle.id)
                own = None if simultaneous else release_model(model, link, vehicle, peer, planned, clock, tuning)  # fmt: skip
                prepared[vehicle.id] = _Prepared(client, seq, sysid, link, vehicle, geometry, own)
            except ClothoError as exc:
                results[vehicle.id] = ReleaseResult(
                    vehicle.id, None, False, error=_strip(str(exc), vehicle.id), sysid=sysid
                )
            except Exception as exc:  # never let one vehicle stop the others
                results[vehicle.id] = ReleaseResult(
                    vehicle.id, None, False, error=f"unexpected {type(exc).__name__}: {exc}"
                )

        with ThreadPoolExecutor(max_workers=max(1, len(vehicles))) as workers:
            list(workers.map(prepare, vehicles))

        ready = _all_or_partial(vehicles, prepared, results, allow_partial)
        if ready and simultaneous:
            _release_together(ready, prepared, results, at_utc_s, clock)
        elif ready:
            plans = _schedule(
                ready, prepared, results, at_utc_s, clock, model, read_position, time_scale
            )
            ready = _all_or_partial(
                ready, {k: v for k, v in prepared.items() if k in plans}, results, allow_partial
            )
            plans = {v.id: plans[v.id] for v in ready}
            if plans:
                if on_schedule is not None:
                    on_schedule([plans[v.id].row for v in ready])
                with ThreadPoolExecutor(max_workers=len(ready)) as workers:
                    list(
                        workers.map(
                            lambda v: _release_timed(
                                prepared[v.id],
                                plans[v.id],
                                results,
                                clock,
                                model,
                                read_position,
                                time_scale,
                            ),
                            ready,
                        )
                    )
    return [results[v.id] for v in vehicles]


@dataclass(frozen=True)
class _Prepared:
    client: Any
    seq: int
    sysid: int
    link: Any
    vehicle: VehicleConfig
    geometry: ReleaseGeometry | None
    model: PursuitModel | None = None  # the vehicle's own tuning (timed release)


@dataclass(frozen=True)
class _Plan:
    row: PlannedRelease
    t0_utc_s: float
    hold: Hold
    frame: EnuFrame
    target: tuple[float, float]
    table: PhaseTable | None = None


def _all_or_partial(
    vehicles: Sequence[VehicleConfig],
    prepared: Mapping[str, _Prepared],
    results: dict[str, ReleaseResult],
    allow_partial: bool,
) -> list[VehicleConfig]:
    """The vehicles still to release; all or none unless ``allow_partial``."""
    ready = [v for v in vehicles if v.id in prepared]
    if len(ready) < len(vehicles) and not allow_partial:
        missing = ", ".join(v.id for v in vehicles if v.id not in prepared)
        for vehicle in ready:
            p = prepared[vehicle.id]
            if vehicle.id in results:
                continue
            results[vehicle.id] = ReleaseResult(
                vehicle.id,
                p.seq,
                False,
                error=f"not released: {missing} not ready (use --partial to release the rest)",
                sysid=p.sysid,
            )
        return []
    return ready


def _send(
    p: _Prepared, results: dict[str, ReleaseResult], clock: Clock, **extra: float | None
) -> None:
    """Set the current item, record the outcome (never raises)."""
    vid = p.vehicle.id
    sent_at = clock.time()
    error = None
    try:
        p.client.set_current(p.seq)
    except ClothoError as exc:
        error = _strip(str(exc), vid)
    except Exception as exc:
        error = f"unexpected {type(exc).__name__}: {exc}"
    results[vid] = ReleaseResult(vid, p.seq, error is None, sent_at, error, p.sysid, **extra)  # type: ignore[arg-type]


def _release_together(
    ready: Sequence[VehicleConfig],
    prepared: Mapping[str, _Prepared],
    results: dict[str, ReleaseResult],
    at_utc_s: float | None,
    clock: Clock,
) -> None:
    wait_until(at_utc_s, clock)
    barrier = threading.Barrier(len(ready))

    def release(vehicle: VehicleConfig) -> None:
        barrier.wait()  # all threads leave together: one moment for the fleet
        _send(prepared[vehicle.id], results, clock)

    with ThreadPoolExecutor(max_workers=len(ready)) as workers:
        list(workers.map(release, ready))


def _horizon_s(geometry: ReleaseGeometry, hold: Hold, speed_ms: float) -> float:
    """Vehicle seconds of releases to consider: HORIZON_TURNS loiter turns."""
    return HORIZON_TURNS * 2 * math.pi * hold.radius_m / speed_ms + 5.0


def _at_window_s(geometry: ReleaseGeometry, hold: Hold, speed_ms: float) -> float:
    """Vehicle seconds before ``--at`` at which to predict: the release horizon plus the way to A."""
    way = math.hypot(hold.east_m, hold.north_m) + hold.radius_m
    return _horizon_s(geometry, hold, speed_ms) + 2.0 * way / speed_ms + 10.0


def _schedule(
    ready: Sequence[VehicleConfig],
    prepared: Mapping[str, _Prepared],
    results: dict[str, ReleaseResult],
    at_utc_s: float | None,
    clock: Clock,
    model: PursuitModel,
    read_position: PositionSource,
    time_scale: float,
) -> dict[str, _Plan]:
    """Observe every vehicle, predict, and choose T0 and the release instants (fleet clock)."""
    local = {}
    for v in ready:
        geometry = prepared[v.id].geometry
        assert geometry is not None
        local[v.id] = geometry.local()
    if at_utc_s is not None:
        # a far --at: predict from positions read shortly before, not now (the circle prediction
        # drifts); the window covers the release horizon plus the way to A
        window = max(
            _at_window_s(prepared[v.id].geometry, local[v.id][1], _speed(prepared[v.id], None))  # type: ignore[arg-type]
            for v in ready
        )
        wait_until(at_utc_s - window / time_scale - SCHEDULE_LEAD_S, clock)

    observations: dict[str, Observation | None] = {}

    def observe(v: VehicleConfig) -> None:
        p = prepared[v.id]
        try:
            observations[v.id] = read_position(p.link, p.sysid, v.compid, clock)
        except ClothoError as exc:
            results[v.id] = ReleaseResult(v.id, p.seq, False, error=_strip(str(exc), v.id))

    with ThreadPoolExecutor(max_workers=len(ready)) as workers:
        list(workers.map(observe, ready))
    # Every aircraft must be circling its hold, not still joining it: a prediction round the
    # circle from an aircraft crossing it is wrong by tens of seconds (seen in SITL). Re-read
    # the ones that are not, for up to about a loiter turn.
    waited = 0.0
    while True:
        todo = [
            v
            for v in ready
            if v.id not in results
            and not _circling(prepared[v.id], local[v.id], observations.get(v.id))
        ]
        if not todo or waited >= CIRCLING_WAIT_S:
            break
        clock.sleep(CIRCLING_POLL_S / time_scale)
        waited += CIRCLING_POLL_S
        with ThreadPoolExecutor(max_workers=len(todo)) as workers:
            list(workers.map(observe, todo))
    for v in todo:
        obs = observations.get(v.id)
        if obs is not None:
            results[v.id] = ReleaseResult(
                v.id,
                prepared[v.id].seq,
                False,
                error=f"is not circling its hold (still {CIRCLING_WAIT_S:.0f} s after the first "
                "reading: off the circle or not flying round it), so its release cannot be "
                "timed; wait until it circles, or `start --simultaneous`",
                sysid=prepared[v.id].sysid,
            )
    now = clock.time()
    origin = now  # curves in fleet-clock seconds after `origin`
    curves: dict[str, ArrivalCurve] = {}
    periods: dict[str, float] = {}
    tables: dict[str, PhaseTable] = {}
    for v in ready:
        p = prepared[v.id]
        obs = observations.get(v.id)
        if v.id in results:
            continue
        if obs is None:
            results[v.id] = ReleaseResult(
                v.id,
                p.seq,
                False,
                error="reports no position (GLOBAL_POSITION_INT), so its release cannot be timed; "
                "`start --simultaneous` releases every vehicle at one moment instead",
                sysid=p.sysid,
            )
            continue
        frame, hold, target = local[v.id]
        state = p.geometry.state(frame, obs)  # type: ignore[union-attr]
        speed = _speed(p, state, obs.alt_amsl_m)
        hold = Hold(hold.east_m, hold.north_m, hold.radius_m, hold.clockwise, speed)
        local[v.id] = (frame, hold, target)
        periods[v.id] = loiter_period_s(state, hold)
        # vehicle seconds after the observation: the earliest release leaves time to refine
        first = (now - obs.clock_s + SCHEDULE_LEAD_S) * time_scale + REFINE_LEAD_S
        last = first + max(_horizon_s(p.geometry, hold, speed), loiter_period_s(state, hold))  # type: ignore[arg-type]
        if at_utc_s is not None:
            last = max(last, (at_utc_s - obs.clock_s) * time_scale)
        curve = arrival_curve(
            state, hold, target, earliest_s=first, latest_s=last, model=p.model or model, step_s=0.1
        )
        tables[v.id] = PhaseTable.from_curve(state, hold, curve)
        shift = obs.clock_s - origin
        curves[v.id] = ArrivalCurve(
            curve.release_s / time_scale + shift,
            curve.arrival_s / time_scale + shift,
            curve.step_s / time_scale,
        )
    # a vehicle without a position has its error; the others are scheduled among themselves and
    # released only with allow_partial (the caller decides)
    if not curves:
        return {}
    # computing the curves took time: no release before now + the lead (and the refinement)
    ready_at = clock.time() + SCHEDULE_LEAD_S + REFINE_LEAD_S / time_scale - origin
    curves = {k: c.trimmed(ready_at) for k, c in curves.items()}
    not_before = -math.inf if at_utc_s is None else at_utc_s - origin

    def refuse_all(error: str) -> dict[str, _Plan]:
        """No schedule: every ready vehicle stays in its hold, with the reason."""
        for v in ready:
            if v.id not in results:
                results[v.id] = ReleaseResult(
                    v.id, prepared[v.id].seq, False, error=error, sysid=prepared[v.id].sysid
                )
        return {}

    try:
        t0 = earliest_common_arrival(list(curves.values()), not_before)
        if at_utc_s is None:
            # a loiter turn later at most, if that spares an aircraft a turn-round after release
            t0 = best_common_arrival(list(curves.values()), t0, max(periods.values()) / time_scale)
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
    for v in ready:
        if v.id not in curves:
            continue
        s = schedule_for(curves[v.id], t0, origin)
        frame, hold, target = local[v.id]
        row = PlannedRelease(v.id, s.release_s, s.arrival_s, s.time_to_a_s * time_scale)
        plans[v.id] = _Plan(row, origin + t0, hold, frame, target, tables.get(v.id))
    return plans


def _circling(
    p: _Prepared, local: tuple[EnuFrame, Hold, tuple[float, float]], obs: Observation | None
) -> bool:
    """Whether an observation shows the aircraft on its hold circle, flying round it (no
    observation counts as circling here: it gets its own error)."""
    if obs is None or p.geometry is None:
        return True
    frame, hold, _ = local
    state = p.geometry.state(frame, obs)
    re, rn = state.east_m - hold.east_m, state.north_m - hold.north_m
    radius = math.hypot(re, rn)
    if abs(radius - hold.radius_m) > CIRCLING_RADIUS_TOLERANCE * hold.radius_m:
        return False
    speed = max(state.speed_ms, 0.1)
    radial = (re * state.ve_ms + rn * state.vn_ms) / max(radius, 1.0)
    return abs(radial) < CIRCLING_RADIAL_TOLERANCE * speed and state.speed_ms > 3.0


def _speed(p: _Prepared, state: FlightState | None, alt_amsl_m: float | None = None) -> float:
    """The hold's commanded airspeed as true airspeed, else the observed ground speed, else 20.

    The commanded airspeed first: in a loiter the ground speed swings by +-1 m/s with the bank
    and the energy controller (measured in SITL), and one sample of it, carried over a
    1 km run-in, missed A by seconds. ArduPlane's airspeed demand is equivalent airspeed; without
    wind the ground speed is the true airspeed, so it is scaled by :func:`eas_to_tas` at the
    observed altitude.
    """
    if p.geometry is not None and p.geometry.airspeed_ms:
        return p.geometry.airspeed_ms * eas_to_tas(alt_amsl_m or 0.0)
    if state is not None and state.speed_ms > 0.5:
        return state.speed_ms
    return 20.0


def eas_to_tas(alt_amsl_m: float) -> float:
    """TAS / EAS in ISA (mission.airspeed.eas_to_tas_factor), altitude clipped to the troposphere."""
    return eas_to_tas_factor(max(-500.0, min(alt_amsl_m, 11000.0)))


def _release_timed(
    p: _Prepared,
    plan: _Plan,
    results: dict[str, ReleaseResult],
    clock: Clock,
    model: PursuitModel,
    read_position: PositionSource,
    time_scale: float,
) -> None:
    """Wait for this vehicle's release, re-time it from fresh positions, send."""
    release_at = plan.row.release_at_utc_s
    if p.geometry is not None and plan.table is not None:
        for lead in REFINE_LEADS_S:
            wait_until(release_at - lead / time_scale, clock)
            try:
                obs = read_position(p.link, p.sysid, p.vehicle.compid, clock)
            except ClothoError:
                obs = None
            if obs is None:
                continue  # keep the last estimate
            retimed = retime_release(
                plan.table,
                p.geometry.state(plan.frame, obs),
                plan.hold,
                (plan.t0_utc_s - obs.clock_s) * time_scale,
                (release_at - obs.clock_s) * time_scale,
                window_s=2.0 * lead + 5.0,
            )
            if retimed is None:
                continue
            moved = obs.clock_s + retimed / time_scale - release_at
            # a large move means the reading or the circle model is off, not the plan: in SITL
            # one of 9 releases was moved 9 s the wrong way; keep corrections to MAX_RETIME_S
            if abs(moved) * time_scale <= MAX_RETIME_S:
                release_at += moved
    wait_until(release_at, clock)
    _send(
        p,
        results,
        clock,
        release_at_utc_s=release_at,
        predicted_a_utc_s=plan.row.predicted_a_utc_s,
    )


def _iso(seconds: float) -> str:
    from datetime import datetime, timezone

    return datetime.fromtimestamp(seconds, tz=timezone.utc).isoformat(timespec="milliseconds")


def wait_until(at_utc_s: float | None, clock: Clock) -> None:
    """Sleep on ``clock`` until its wall time reaches ``at_utc_s`` (at once if None or past)."""
    if at_utc_s is None:
        return
    while True:
        remaining = at_utc_s - clock.time()
        if remaining <= 0:
            return
        clock.sleep(min(remaining, _WAIT_STEP_S))
