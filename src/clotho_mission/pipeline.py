"""The whole pipeline for a validated scenario: paths, timing, missions, verification.

scenario -> planning (per aircraft) -> timing (fleet deconfliction) -> mission (items per aircraft)
-> independent verification -> a :class:`FleetPlan`. The faces (cli, daemon) call this; nothing
below imports it. It reads and writes no files: the plan command writes what it returns.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from clotho_mission.errors import PlanningError, ScenarioError, VerificationError, WindError
from clotho_mission.formats.fleet_plan import (
    FleetPlan,
    MissionRecord,
    Separation,
    VehiclePlan,
)
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.geometry.wind import airspeed_for_ms, ground_turn_limits
from clotho_mission.mission.build import build_mission
from clotho_mission.mission.densify import grown_zone_union
from clotho_mission.mission.values import Mission
from clotho_mission.planning import PlannedPath, PlannerConfig, plan_path
from clotho_mission.safety.fleet import Flight, WholeFlightReport, check_whole_flights
from clotho_mission.safety.occupancy import planned_track
from clotho_mission.safety.placement import Aircraft as PlacedAircraft
from clotho_mission.safety.placement import Placement, place_fleet
from clotho_mission.scenario.model import Scenario, SpeedLimits
from clotho_mission.timing import (
    FleetTiming,
    TimingVehicle,
    VerificationReport,
    VerifyVehicle,
    deconflict,
    verify_fleet,
)
from clotho_mission.timing.deconflict import headroom_band
from clotho_mission.timing.ground_speed import ground_speed_limits, route_winds, strongest
from clotho_mission.timing.verify import Violation

#: progress(stage, done, total, message): stage is "planning", "deconfliction" or "missions"
Progress = Callable[[str, int, int, str], None]


@dataclass(frozen=True)
class PlanRun:
    """A pipeline run: the fleet plan plus what the reports and plots need."""

    plan: FleetPlan
    paths: dict[str, PlannedPath]
    timing: FleetTiming
    missions: dict[str, Mission]
    verification: VerificationReport
    stage_times_s: dict[str, float] = field(default_factory=dict)
    #: the whole-flight separation (every phase), as planned and as the items command it
    whole_flight: tuple[WholeFlightReport, ...] = ()
    #: what the hold and end-loiter placement moved or could not separate
    placement_notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.verification.ok


def planner_config(scenario: Scenario) -> PlannerConfig:
    return PlannerConfig.from_settings(scenario.planner)


def run_pipeline(
    scenario: Scenario, progress: Progress | None = None, workers: int | None = None
) -> PlanRun:
    """Plan, deconflict, build missions and verify every vehicle of ``scenario``.

    ``workers`` is how many processes plan the paths (:func:`plan_fleet_paths`; None: one per
    core, 1: serial); the result does not depend on it.

    Raises PlanningError (no path), DeconflictionError (speed and every fallback failed) or
    MissionError (items cannot be written). A plan whose verification finds violations is still
    returned, with ``ok`` False, so that its reports can show them.
    """

    def tell(stage: str, done: int, total: int, message: str = "") -> None:
        if progress is not None:
            progress(stage, done, total, message)

    times: dict[str, float] = {}
    frame = EnuFrame(scenario.origin)
    vehicles = scenario.vehicles
    t0 = time.perf_counter()
    # in a wind: turns at the worst ground speed, the schedule in ground speed (geometry.wind)
    winds = fleet_winds(scenario)
    wind_top_ms = max((b.speed_ms for b in scenario.wind.bands), default=0.0)
    tell("planning", 0, len(vehicles), "")
    paths = plan_fleet_paths(
        scenario,
        workers,
        progress=lambda done, total, vid: tell("planning", done, total, vid),
    )
    times["planning"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    try:
        ground = {
            v.id: ground_speed_limits(v.id, paths[v.id].path, v.aircraft.speed, winds[v.id])
            for v in vehicles
        }
    except WindError as e:  # the scenario's wind is what makes it impossible
        raise ScenarioError.single(scenario.source or "scenario", "wind", str(e)) from e
    _check_headroom(scenario, ground)
    timing = deconflict(
        [
            TimingVehicle(v.id, paths[v.id].path, v.altitude_m, ground[v.id], v.aircraft.accel)
            for v in vehicles
        ],
        scenario.deconfliction,
        progress=lambda done, total, msg: tell("deconfliction", done, total, msg),
    )
    times["deconfliction"] = time.perf_counter() - t0

    t0 = time.perf_counter()

    safety = scenario.deconfliction.safety_distance_m
    placements, notes = place_fleet(
        [
            _placed_aircraft(scenario, vid, paths[vid], timing)
            for vid in scenario.deconfliction.priority
        ],
        safety,
        grown_zone_union(scenario.zones, scenario.planner.margin_m),
    )

    def mission(vid: str, placement: Placement) -> Mission:
        vt = timing.vehicle(vid)
        v = scenario.vehicle(vid)
        settings = scenario.mission_for(vid)
        hold_altitude_m = None
        if placement.hold is not None:
            settings = replace(settings, hold_distance_m=placement.hold.distance_m)
            hold_altitude_m = placement.hold.altitude_m
        return build_mission(
            vid,
            paths[vid].path,
            vt.trajectory,
            vt.altitude_m,
            settings,
            frame,
            scenario.zones,
            v.aircraft,
            zone_margin_m=scenario.planner.margin_m,
            hold_altitude_m=hold_altitude_m,
            end_loiter=placement.end,
            site_temperature_c=scenario.site.temperature_c,
            wind_en_ms=scenario.wind.vector_at(vt.altitude_m),
        )

    missions: dict[str, Mission] = {}
    for k, v in enumerate(vehicles):
        tell("missions", k, len(vehicles), v.id)
        missions[v.id] = mission(v.id, placements[v.id])
    tell("missions", len(vehicles), len(vehicles))
    times["missions"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    report = verify_fleet(
        [
            VerifyVehicle(
                v.id,
                paths[v.id].path,
                timing.vehicle(v.id).trajectory,
                timing.vehicle(v.id).altitude_m,
                v.aircraft,
                scenario.wind.vector_at(timing.vehicle(v.id).altitude_m),
            )
            for v in vehicles
        ],
        scenario.zones,
        scenario.deconfliction.safety_distance_m,
        start_tolerance_s=scenario.deconfliction.start_tolerance_s,
    )
    flights = [
        Flight(
            v.id,
            missions[v.id].items,
            paths[v.id].path,
            timing.vehicle(v.id).trajectory,
            timing.vehicle(v.id).altitude_m,
            v.aircraft,
            autopilot=missions[v.id].autopilot,
            site_temperature_c=scenario.site.temperature_c,
            wind_en_ms=scenario.wind.vector_at(timing.vehicle(v.id).altitude_m),
            wind_max_ms=wind_top_ms,
        )
        for v in vehicles
    ]
    whole = check_whole_flights(flights, frame, safety, ("planned", "commanded"))
    extra = [
        Violation(
            "whole-flight",
            (hit.a, hit.b),
            f"{hit.message(safety)}, {w.model}{_hint(hit.phases)}",
            hit.t_s,
            hit.place_en_m,
        )
        for w in whole
        for hit in w.losses
    ]
    if extra:
        report = replace(report, violations=report.violations + tuple(extra))
    times["verification"] = time.perf_counter() - t0

    plan = FleetPlan(
        name=scenario.name,
        origin=scenario.origin,
        zones=scenario.zones,
        margin_m=scenario.planner.margin_m,
        deconfliction=scenario.deconfliction,
        vehicles=tuple(
            VehiclePlan(
                id=v.id,
                altitude_m=timing.vehicle(v.id).altitude_m,
                aircraft=v.aircraft,
                start=v.start,
                goal=v.goal,
                path=paths[v.id].path,
                trajectory=timing.vehicle(v.id).trajectory,
                mission=MissionRecord(
                    autopilot=missions[v.id].autopilot,
                    items=missions[v.id].items,
                    home=missions[v.id].home,
                ),
                metrics=_metrics(paths[v.id], timing, missions[v.id], v.id),
            )
            for v in vehicles
        ),
        separation=Separation(
            scenario.deconfliction.safety_distance_m, report.pairs, report.start_tolerance_s
        ),
        verification=tuple(v.message for v in report.violations),
        scenario_echo=scenario.echo,
    )
    return PlanRun(plan, paths, timing, missions, report, times, whole, tuple(notes))


#: plan_paths's job: (vehicle id, start Pose, goal Pose, turn limits)
PathJob = tuple[str, Any, Any, TurnLimits]


def default_workers(jobs: int) -> int:
    """One planning process per core this process may run on, never more than the jobs."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        cores = os.cpu_count() or 1
    return max(1, min(jobs, cores))


def plan_fleet_paths(
    scenario: Scenario,
    workers: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, PlannedPath]:
    """The shortest flyable path of every vehicle of ``scenario``, by vehicle id (in the
    scenario's order), planned by :func:`plan_paths` with ``workers`` processes."""
    winds = fleet_winds(scenario)
    jobs = []
    for v in scenario.vehicles:
        ac = v.aircraft
        # in a wind the turns must be flyable at the worst ground speed (geometry.wind)
        limits = ground_turn_limits(
            ac.kappa_max_per_m, ac.sigma_max_per_m2, ac.speed.max_ms, strongest(winds[v.id])
        )
        jobs.append((v.id, v.start, v.goal, limits))
    return plan_paths(jobs, scenario.zones, planner_config(scenario), workers, progress)


def fleet_winds(scenario: Scenario) -> dict[str, Any]:
    """Each vehicle's wind along its route (its altitude's bands), by vehicle id."""
    layers = scenario.deconfliction.altitude_layers_m
    return {v.id: route_winds(scenario.wind, v.altitude_m, layers) for v in scenario.vehicles}


def plan_paths(
    jobs: Sequence[PathJob],
    zones: Sequence[Any],
    config: PlannerConfig,
    workers: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, PlannedPath]:
    """Plan independent aircraft in parallel: ``planning.plan_path`` for each job, among the same
    ``zones`` with the same ``config``, in a pool of ``workers`` processes (None: one per core,
    :func:`default_workers`; 1: serially in this process). Each aircraft's planning is a pure
    function of its job, so the paths are identical whatever ``workers`` is (the tests check it);
    only ``stage_times_s`` differ. Returns the paths by vehicle id in the order of ``jobs``;
    ``progress(done, total, vehicle_id)`` is called as each finishes. A PlanningError of any
    aircraft is raised (the first one met in job order among those that failed).

    The pool forks this process when it runs no other thread (fast: nothing is imported again);
    with threads running (a progress display), it uses a fork server, which is safe but pays the
    imports once.
    """
    total = len(jobs)
    count = default_workers(total) if workers is None else workers
    if count < 1:
        raise ValueError(f"workers must be at least 1, got {count}")
    results: dict[str, PlannedPath | PlanningError] = {}
    if count == 1 or total <= 1:
        for k, job in enumerate(jobs):
            results[job[0]] = _plan_job(zones, config, job)
            if progress is not None:
                progress(k + 1, total, job[0])
    else:
        context: Any = multiprocessing.get_context("fork")
        if threading.active_count() > 1:
            context = multiprocessing.get_context("forkserver")
            context.set_forkserver_preload(["clotho_mission.pipeline"])
        with ProcessPoolExecutor(max_workers=min(count, total), mp_context=context) as pool:
            futures = {pool.submit(_plan_job, zones, config, job): job[0] for job in jobs}
            for done, future in enumerate(as_completed(futures), start=1):
                results[futures[future]] = future.result()
                if progress is not None:
                    progress(done, total, futures[future])
    out: dict[str, PlannedPath] = {}
    for vid, *_ in jobs:
        found = results[vid]
        if isinstance(found, PlanningError):
            raise PlanningError(found.vehicle, found.detail)
        out[vid] = found
    return out


def _plan_job(
    zones: Sequence[Any], config: PlannerConfig, job: PathJob
) -> PlannedPath | PlanningError:
    """One aircraft (run in a pool process): its path, or the PlanningError as a value."""
    vid, start, goal, limits = job
    try:
        return plan_path(start, goal, zones, limits, config, vehicle_id=vid)
    except PlanningError as exc:
        return exc


def plan_scenario(scenario: Scenario, progress: Progress | None = None) -> FleetPlan:
    """The verified fleet plan of ``scenario``; raises VerificationError if the check fails, so
    an unseparated or unflyable plan never reaches a vehicle."""
    run = run_pipeline(scenario, progress)
    if not run.ok:
        raise VerificationError(
            "the planned fleet failed verification:\n  " + "\n  ".join(run.plan.verification)
        )
    return run.plan


def _metrics(
    planned: PlannedPath, timing: FleetTiming, mission: Mission, vid: str
) -> dict[str, Any]:
    vt = timing.vehicle(vid)
    stats = mission.stats
    return {
        "length_m": planned.path.length_m,
        "graph_nodes": planned.graph_nodes,
        "graph_edges": planned.graph_edges,
        "planning_time_s": sum(planned.stage_times_s.values()),
        "reference_speed_ms": vt.reference_speed_ms,
        "reference_arrival_s": vt.reference_arrival_s,
        "arrival_s": vt.arrival_s,
        "delay_s": vt.delay_s,
        "solve_time_s": vt.solve_time_s,
        "solver_status": vt.status,
        # every decision the solver made, as the timing stage reports it (other, window, choice, ...)
        "conflicts": [asdict(c) for c in vt.conflicts],
        "mission_items": stats.item_count,
        "waypoints": stats.waypoint_count,
        "speed_changes": stats.speed_change_count,
        "max_leg_deviation_m": stats.max_leg_deviation_m,
        # mission.max_deviation, or more when the item budget forced a coarser densification
        "deviation_tolerance_m": stats.deviation_tolerance_m,
        "hold_altitude_m": mission.items[stats.hold_seq].z if stats.hold_seq is not None else None,
        "hold_zone_clearance_m": _finite(stats.hold_clearance_m),
        "end_zone_clearance_m": _finite(stats.end_clearance_m),
        "min_leg_zone_clearance_m": _finite(stats.min_zone_clearance_m),
    }


def _finite(x: float) -> float | None:
    """JSON has no infinity: no zones means no clearance figure."""
    return None if x == float("inf") else x


def _check_headroom(scenario: Scenario, ground: dict[str, SpeedLimits]) -> None:
    """``deconfliction.speed_headroom_ms`` must leave every aircraft a ground-speed band."""
    h = scenario.deconfliction.speed_headroom_ms
    for vid, g in ground.items():
        if headroom_band(g, h) is None:
            raise ScenarioError.single(
                scenario.source or "scenario",
                "deconfliction.speed_headroom_ms",
                f"expected less than half of {vid}'s ground-speed band {g.min_ms:g}..{g.max_ms:g} "
                f"m/s, got {h:g} m/s (no speed would be left to plan with)",
            )


def _placed_aircraft(
    scenario: Scenario, vid: str, planned: PlannedPath, timing: FleetTiming
) -> PlacedAircraft:
    """What hold and end-loiter placement needs of one aircraft."""
    vt = timing.vehicle(vid)
    settings = scenario.mission_for(vid)
    traj = vt.trajectory
    route = planned_track(planned.path, traj, vt.altitude_m)
    wind, heading_a = scenario.wind.vector_at(vt.altitude_m), planned.path.start_pose[2]
    return PlacedAircraft(
        vid,
        route,
        planned.path.start_pose,
        planned.path.end_pose,
        vt.altitude_m,
        settings.loiter_radius_m,
        settings.hold_distance_m if settings.start == "hold" else None,
        settings.end == "loiter",
        float(traj.v_ms[0]),
        float(traj.v_ms[-1]),
        # the strongest wind of any band widens the loiter rings (safety.occupancy.loiter_band_m)
        max((b.speed_ms for b in scenario.wind.bands), default=0.0),
        scenario.vehicle(vid).aircraft.speed.max_ms,
        None if wind == (0.0, 0.0) else float(airspeed_for_ms(traj.v_ms[0], heading_a, wind)),
    )


def _hint(phases: str) -> str:
    if "rtl" in phases:
        return (
            "; aircraft that end in RTL all return to one home at one RTL altitude: end them in "
            "placed loiters (mission.end: loiter) or land them one at a time"
        )
    if "takeoff" in phases:
        return "; the climb after takeoff crosses another aircraft's hold: launch it earlier or elsewhere"
    return ""
