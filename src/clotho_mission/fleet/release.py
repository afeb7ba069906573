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

This module is the adapter: the links (GLOBAL_POSITION_INT in, DO_SET_MISSION_CURRENT out), the
clock and the threads. What to do and when, and what to refuse, is decided by the pure
:mod:`clotho_mission.fleet.release_core`; every worker thread hands its outcome back as its return
value.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.errors import ClothoError, MissionError
from clotho_mission.fleet import release_core as core
from clotho_mission.fleet import release_timing as timing
from clotho_mission.fleet.clock import Clock, SystemClock
from clotho_mission.fleet.config import FleetConfig, VehicleConfig
from clotho_mission.fleet.links import LinkOpener, LinkPool, confirm_target
from clotho_mission.fleet.missions import VehicleMission
from clotho_mission.fleet.release_core import (
    CIRCLING_POLL_S,
    CIRCLING_WAIT_S,
    COMMAND_LATENCY_S,
    REFINE_LEADS_S,
    Observation,
    PlannedRelease,
    ReleaseGeometry,
    eas_to_tas,
)
from clotho_mission.fleet.release_items import release_geometry, release_item, release_target
from clotho_mission.fleet.release_timing import MAX_RETIME_S, Correction
from clotho_mission.fleet.release_wind import wind_vector
from clotho_mission.fleet.runner import (
    check_autopilot,
    heartbeat_timeout_for,
    mission_client,
    strip_vehicle,
)
from clotho_mission.fleet.truth import Tuning, release_model
from clotho_mission.flight.release_model import PursuitModel

__all__ = [
    "COMMAND_LATENCY_S",
    "MAX_RETIME_S",
    "REFINE_LEADS_S",
    "Observation",
    "PlannedRelease",
    "PositionSource",
    "ReleaseGeometry",
    "ReleaseResult",
    "eas_to_tas",
    "read_global_position",
    "release_fleet",
    "release_geometry",
    "release_item",
    "wait_until",
]

#: how long to wait for a GLOBAL_POSITION_INT after asking for one
POSITION_TIMEOUT_S = 2.0
#: how long to wait, after the position, for the WIND asked for with it (ArduPilot: tens of ms)
WIND_TIMEOUT_S = 0.3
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
    #: ... its predicted flight from the release to A (vehicle s) and d arrival / d release there
    time_to_a_s: float | None = None
    sensitivity: float | None = None
    #: the schedule's release instant, and the corrections fresh positions asked for before it
    planned_release_at_utc_s: float | None = None
    corrections: tuple[Correction, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "sysid": self.sysid,
            "seq": self.seq,
            "acknowledged": self.acknowledged,
            "sent_at_utc_s": self.sent_at_utc_s,
            "release_at_utc_s": self.release_at_utc_s,
            "predicted_a_utc_s": self.predicted_a_utc_s,
            "time_to_a_s": self.time_to_a_s,
            "sensitivity": self.sensitivity,
            "planned_release_at_utc_s": self.planned_release_at_utc_s,
            "corrections": [
                {"lead_s": c.lead_s, "moved_s": c.moved_s, "applied": c.applied}
                for c in self.corrections
            ],
            "error": self.error,
        }


#: reads one vehicle's position: (link, sysid, compid, clock) -> Observation, or None if it has none
PositionSource = Callable[[Any, int, int, Clock], "Observation | None"]


def read_global_position(link: Any, sysid: int, compid: int, clock: Clock) -> Observation | None:
    """Ask the vehicle for one GLOBAL_POSITION_INT and one WIND (MAV_CMD_REQUEST_MESSAGE) and
    wait for them.

    Older queued copies are dropped first, so the answers are fresh. None when no position
    comes within :data:`POSITION_TIMEOUT_S` (MAVSDK's simulated vehicles publish none). The
    wind is asked for, not taken from the stream: the mission download just before the first
    observation clears the link's queue, and in ArduPlane SITL every release of a 10 m/s flight
    was then predicted in still air (a 400 s run-in predicted at 180 s). A vehicle that sends no
    WIND within :data:`WIND_TIMEOUT_S` (PX4 has none) is observed without one.
    """
    for name in ("GLOBAL_POSITION_INT", "WIND"):
        link.drain(source_system=sysid, source_component=compid, types=(name,))
    for message_id in (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, apm.MAVLINK_MSG_ID_WIND):
        link.send_command_long(sysid, compid, mavlink.MAV_CMD_REQUEST_MESSAGE, (float(message_id),))
    msg = link.recv(
        ("GLOBAL_POSITION_INT",),
        source_system=sysid,
        source_component=compid,
        timeout_s=POSITION_TIMEOUT_S,
    )
    if msg is None:
        return None
    observed_at = clock.time()
    wind = link.recv(
        ("WIND",), source_system=sysid, source_component=compid, timeout_s=WIND_TIMEOUT_S
    )
    # vx is north, vy east (cm/s)
    return Observation(
        observed_at,
        msg.lat / 1e7,
        msg.lon / 1e7,
        msg.vx / 100.0,
        msg.vy / 100.0,
        msg.alt / 1000.0,
        wind=wind_vector(float(wind.speed), float(wind.direction))
        if wind is not None and getattr(wind, "get_type", lambda: "")() == "WIND"
        else None,
    )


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
    winds: Mapping[str, tuple[float, float]] | None = None,
    check_winds: Callable[[Mapping[str, tuple[float, float]]], str | None] | None = None,
) -> list[ReleaseResult]:
    """Release every vehicle to its first route item A; see the module docstring.

    ``winds``: each vehicle's expected wind at its hold (the air's east, north velocity, m/s; the
    scenario's ``wind:``), used by the timed release unless the vehicle reports its own (WIND).
    ``check_winds`` (timed release): the winds the vehicles report, before any is released, in;
    a reason to refuse the whole fleet, or None (fleet.wind_guard).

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
    ids = [v.id for v in config.vehicles]
    with LinkPool(config, open_link, clock) as pool:

        def prepare(vehicle: VehicleConfig) -> _Prepared | ReleaseResult:
            sysid = vehicle.sysid  # the configured one until the vehicle is heard
            try:
                link = pool.get(vehicle.connection)
                timeout = heartbeat_timeout_s or heartbeat_timeout_for(vehicle)
                peer = confirm_target(link, vehicle, timeout, clock)
                sysid = int(peer.sysid)
                planned = missions.get(vehicle.id) if missions else None
                return _prepare(link, peer, vehicle, planned, clock, simultaneous, model, tuning)
            except ClothoError as exc:
                error = strip_vehicle(str(exc), vehicle.id)
                return ReleaseResult(vehicle.id, None, False, error=error, sysid=sysid)
            except Exception as exc:  # never let one vehicle stop the others
                return ReleaseResult(
                    vehicle.id, None, False, error=f"unexpected {type(exc).__name__}: {exc}"
                )

        with ThreadPoolExecutor(max_workers=max(1, len(ids))) as workers:
            outcomes = dict(zip(ids, workers.map(prepare, config.vehicles), strict=True))
        results = {k: r for k, r in outcomes.items() if isinstance(r, ReleaseResult)}
        prepared = {k: p for k, p in outcomes.items() if isinstance(p, _Prepared)}
        going, refusals = core.all_or_none(ids, prepared, allow_partial)
        results.update(_refused(refusals, prepared))
        if going and simultaneous:
            results.update(_release_together([prepared[v] for v in going], at_utc_s, clock))
        elif going:
            timed = _Timed(
                clock, model, position_source or read_global_position, time_scale, winds or {},
                check_winds,
            )  # fmt: skip
            ready = {v: prepared[v] for v in going}
            results.update(timed.release(ready, at_utc_s, allow_partial, on_schedule))
    return [results[v] for v in ids]


@dataclass(frozen=True)
class _Prepared:
    client: Any
    seq: int  # A
    sysid: int
    link: Any
    vehicle: VehicleConfig
    geometry: ReleaseGeometry | None
    model: PursuitModel | None = None  # the vehicle's own tuning (timed release)
    target: int | None = None  # the item made current: A, or the run-in's speed item before it


def _prepare(
    link: Any,
    peer: Any,
    vehicle: VehicleConfig,
    planned: VehicleMission | None,
    clock: Clock,
    simultaneous: bool,
    model: PursuitModel,
    tuning: Tuning | None,
) -> _Prepared:
    """Check the mission on board against the plan, find the release item (raises)."""
    sysid = int(peer.sysid)
    rules = check_autopilot(vehicle, planned, peer) if planned else "generic"
    client = mission_client(link, vehicle, sysid, clock, rules)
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
    target = release_target(on_board, seq)
    if simultaneous:
        return _Prepared(client, seq, sysid, link, vehicle, None, target=target)
    geometry = release_geometry(on_board, seq, vehicle.id)
    own = release_model(model, link, vehicle, peer, planned, clock, tuning)
    return _Prepared(client, seq, sysid, link, vehicle, geometry, own, target)


def _refused(
    refusals: Sequence[core.Refusal], prepared: Mapping[str, _Prepared]
) -> dict[str, ReleaseResult]:
    """The core's refusals as results: those vehicles stay in their holds."""
    return {
        r.id: ReleaseResult(
            r.id, prepared[r.id].seq, False, error=r.reason, sysid=prepared[r.id].sysid
        )
        for r in refusals
    }


def _send(p: _Prepared, clock: Clock, **extra: Any) -> ReleaseResult:
    """Set the current item, return the outcome (never raises)."""
    vid = p.vehicle.id
    sent_at = clock.time()
    error = None
    try:
        # a run-in speed item as the target: the autopilot runs it and reports A current
        p.client.set_current(p.seq if p.target is None else p.target, reported_seq=p.seq)
    except ClothoError as exc:
        error = strip_vehicle(str(exc), vid)
    except Exception as exc:
        error = f"unexpected {type(exc).__name__}: {exc}"
    return ReleaseResult(vid, p.seq, error is None, sent_at, error, p.sysid, **extra)  # type: ignore[arg-type]


def _release_together(
    ready: Sequence[_Prepared], at_utc_s: float | None, clock: Clock
) -> dict[str, ReleaseResult]:
    wait_until(at_utc_s, clock)
    barrier = threading.Barrier(len(ready))

    def release(p: _Prepared) -> ReleaseResult:
        barrier.wait()  # all threads leave together: one moment for the fleet
        return _send(p, clock)

    with ThreadPoolExecutor(max_workers=len(ready)) as workers:
        return {p.vehicle.id: r for p, r in zip(ready, workers.map(release, ready), strict=True)}


@dataclass(frozen=True)
class _Timed:
    """The timed release's I/O: reads positions, sleeps and sends; the core decides."""

    clock: Clock
    model: PursuitModel
    read_position: PositionSource
    time_scale: float
    winds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    check_winds: Callable[[Mapping[str, tuple[float, float]]], str | None] | None = None
    _winds: dict[str, tuple[float, float] | None] = field(default_factory=dict)  # last WIND

    def release(
        self,
        ready: Mapping[str, _Prepared],
        at_utc_s: float | None,
        allow_partial: bool,
        on_schedule: Callable[[list[PlannedRelease]], None] | None,
    ) -> dict[str, ReleaseResult]:
        """Observe, schedule (refusing what cannot be timed), release each at its instant."""
        scale = self.time_scale
        geometries = {v: p.geometry for v, p in ready.items() if p.geometry is not None}
        if at_utc_s is not None:
            wait_until(core.observe_at(geometries, at_utc_s, scale), self.clock)
        observations, results, still = self._observe_circling(ready, geometries)
        timeable = [v for v in ready if v not in results]
        results.update(_refused(core.untimeable(timeable, observations, still), ready))
        observed = {
            v: obs for v in ready if v not in results and (obs := observations.get(v)) is not None
        }
        if self.check_winds is not None and observed:
            measured = {v: o.wind for v, o in observed.items() if o.wind is not None}
            reason = self.check_winds(measured)
            if reason is not None:  # the fleet was deconflicted as a whole: none goes
                held = [core.Refusal(v, reason) for v in ready if v not in results]
                results.update(_refused(held, ready))
                return results
        models = {v: ready[v].model or self.model for v in observed}
        now = self.clock.time()
        prediction = core.predict(geometries, models, observed, now, at_utc_s, scale, self.winds)
        # predicting took time: the core allows for it from a second reading of the clock
        plans, refusals = core.choose(prediction, self.clock.time(), at_utc_s, scale)
        results.update(_refused(refusals, ready))
        # a vehicle that cannot be timed has its refusal; the others go only with allow_partial
        going, refusals = core.all_or_none(list(ready), plans, allow_partial)
        results.update(_refused(refusals, ready))
        if going:
            if on_schedule is not None:
                on_schedule([plans[v].row for v in going])
            with ThreadPoolExecutor(max_workers=len(going)) as workers:
                sent = workers.map(lambda v: self._release_one(ready[v], plans[v]), going)
                results.update(zip(going, sent, strict=True))
        return results

    def _observe_circling(
        self, ready: Mapping[str, _Prepared], geometries: Mapping[str, ReleaseGeometry]
    ) -> tuple[dict[str, Observation | None], dict[str, ReleaseResult], list[str]]:
        """Read every vehicle, and re-read those not circling their holds for up to about a
        loiter turn: the readings, the failed readings' results, the vehicles still not circling."""
        observations: dict[str, Observation | None] = {}
        failed: dict[str, ReleaseResult] = {}

        def observe(v: str) -> Observation | ReleaseResult | None:
            p = ready[v]
            try:
                return self._read(v, p)
            except ClothoError as exc:
                return ReleaseResult(v, p.seq, False, error=strip_vehicle(str(exc), v))

        def gather(vehicles: Sequence[str]) -> None:
            with ThreadPoolExecutor(max_workers=len(vehicles)) as workers:
                for v, got in zip(vehicles, workers.map(observe, vehicles), strict=True):
                    if isinstance(got, ReleaseResult):
                        failed[v] = got
                    else:
                        observations[v] = got

        gather(list(ready))
        waited = 0.0
        while True:
            live = {v: g for v, g in geometries.items() if v not in failed}
            todo = core.not_circling(live, observations)
            if not todo or waited >= CIRCLING_WAIT_S:
                return observations, failed, todo
            self.clock.sleep(CIRCLING_POLL_S / self.time_scale)
            waited += CIRCLING_POLL_S
            gather(todo)

    def _read(self, vehicle_id: str, p: _Prepared) -> Observation | None:
        """One observation; a WIND come late (SITL: A 11.5 s off) is asked again once, or the last."""
        obs = self.read_position(p.link, p.sysid, p.vehicle.compid, self.clock)
        if obs is not None and obs.wind is None and vehicle_id not in self._winds:
            obs = self.read_position(p.link, p.sysid, p.vehicle.compid, self.clock) or obs
            self._winds[vehicle_id] = obs.wind  # None: it sends none (PX4), not asked again
        if obs is not None and obs.wind is not None:
            self._winds[vehicle_id] = obs.wind
        elif obs is not None and self._winds.get(vehicle_id) is not None:
            obs = replace(obs, wind=self._winds[vehicle_id])
        return obs

    def _release_one(self, p: _Prepared, plan: core.Plan) -> ReleaseResult:
        """Run one vehicle's timing machine on the clock: wait, re-read, re-time, send."""
        assert p.geometry is not None
        state = timing.start_timing(
            p.vehicle.id, plan, p.geometry, self.time_scale, now_s=self.clock.time()
        )
        while True:
            wait_until(timing.next_wake_s(state), self.clock)
            state, commands = timing.step(state, timing.Tick(self.clock.time()))
            for command in commands:
                if isinstance(command, timing.Release):
                    return _send(
                        p,
                        self.clock,
                        release_at_utc_s=command.release_at_utc_s,
                        predicted_a_utc_s=command.predicted_a_utc_s,
                        time_to_a_s=command.time_to_a_s,
                        sensitivity=command.sensitivity,
                        planned_release_at_utc_s=command.planned_release_at_utc_s,
                        corrections=command.corrections,
                    )
                try:
                    obs = self._read(p.vehicle.id, p)
                except ClothoError:
                    obs = None  # keep the last estimate
                state, _ = timing.step(state, timing.Observed(obs))


def wait_until(at_utc_s: float | None, clock: Clock) -> None:
    """Sleep on ``clock`` until its wall time reaches ``at_utc_s`` (at once if None or past)."""
    if at_utc_s is None:
        return
    while True:
        remaining = at_utc_s - clock.time()
        if remaining <= 0:
            return
        clock.sleep(min(remaining, _WAIT_STEP_S))
