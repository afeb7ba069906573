"""The whole pipeline for a validated scenario: paths, timing, missions, verification.

scenario -> planning (per aircraft) -> timing (fleet deconfliction) -> mission (items per aircraft)
-> independent verification -> a :class:`FleetPlan`. The faces (cli, daemon) call this; nothing
below imports it. It reads and writes no files: the plan command writes what it returns.
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from typing import Any

from clotho_mission.errors import ScenarioError, VerificationError, WindError
from clotho_mission.fleet_paths import (  # re-exported: the pipeline's first stage
    PathJob,
    PendingPaths,
    default_workers,
    fleet_winds,
    plan_fleet_paths,
    plan_paths,
    planner_config,
    start_fleet_paths,
)
from clotho_mission.forked import Forked
from clotho_mission.formats.fleet_plan import (
    FleetPlan,
    MissionRecord,
    Separation,
    VehiclePlan,
)
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.wind import airspeed_for_ms
from clotho_mission.mission.build import build_mission
from clotho_mission.mission.densify import grown_zone_union
from clotho_mission.mission.values import Mission
from clotho_mission.planning import PlannedPath
from clotho_mission.safety.finer_missions import (
    commanded_only_losses,
    finer_settings,
    refine_commanded_losses,
)
from clotho_mission.safety.fleet import Flight, WholeFlightReport, check_whole_flights
from clotho_mission.safety.loiter_ring import LoiterScaling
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
from clotho_mission.timing.ground_speed import ground_speed_limits
from clotho_mission.timing.headroom import deconflict_with_headroom, headroom_candidates
from clotho_mission.timing.verify import Violation

__all__ = [
    "PathJob",
    "PendingPaths",
    "PlanRun",
    "Progress",
    "default_workers",
    "fleet_winds",
    "plan_fleet_paths",
    "plan_paths",
    "plan_scenario",
    "planner_config",
    "run_pipeline",
    "start_fleet_paths",
]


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
    #: what the hold and end-loiter placement moved or could not separate, and which missions
    #: were built finer for the commanded flight's sake (safety.finer_missions)
    placement_notes: tuple[str, ...] = ()
    #: CPU seconds per stage (this process and its finished children: the planning pool, the
    #: verification helper), which on a shared machine is what an idle one would take for the
    #: serial stages
    stage_cpu_s: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.verification.ok


def cpu_s() -> float:
    """User + system CPU seconds of this process and of its children that have finished."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run_pipeline(
    scenario: Scenario,
    progress: Progress | None = None,
    workers: int | None = None,
    planning: PendingPaths | None = None,
    on_paths: Callable[[dict[str, PlannedPath]], None] | None = None,
    on_timing: Callable[[FleetTiming], None] | None = None,
) -> PlanRun:
    """Plan, deconflict, build missions and verify every vehicle of ``scenario``.

    ``workers`` is how many processes plan the paths (:func:`plan_fleet_paths`; None: one per
    core, 1: serial); the result does not depend on it. ``planning``: the paths' planning already
    started (:func:`start_fleet_paths` of this scenario, e.g. before this module was imported);
    the stage time "planning" then runs from its start. ``on_paths(paths)`` and
    ``on_timing(timing)`` are called as soon as the paths and the schedules are known (the plan
    command draws its plots meanwhile); they must not change what they are given.

    Raises PlanningError (no path), DeconflictionError (speed and every fallback failed) or
    MissionError (items cannot be written). A plan whose verification finds violations is still
    returned, with ``ok`` False, so that its reports can show them.
    """

    def tell(stage: str, done: int, total: int, message: str = "") -> None:
        if progress is not None:
            progress(stage, done, total, message)

    times: dict[str, float] = {}
    cpu: dict[str, float] = {}
    c0 = cpu_s()
    frame = EnuFrame(scenario.origin)
    vehicles = scenario.vehicles
    pending = start_fleet_paths(scenario, workers) if planning is None else planning
    # in a wind: turns at the worst ground speed, the schedule in ground speed (geometry.wind)
    winds = fleet_winds(scenario)
    wind_top_ms = max((b.speed_ms for b in scenario.wind.bands), default=0.0)
    # the missions and files convert to lat/lon: pyproj's import and the frame's transformer
    # (~0.1 s) are paid here, while the planning processes run, instead of after them
    frame.point_to_geodetic(0.0, 0.0)
    tell("planning", 0, len(vehicles), "")
    paths = pending.result(progress=lambda done, total, vid: tell("planning", done, total, vid))
    times["planning"] = time.perf_counter() - pending.started
    cpu["planning"] = cpu_s() - c0
    if on_paths is not None:
        on_paths(paths)

    t0, c0 = time.perf_counter(), cpu_s()
    try:
        ground = {
            v.id: ground_speed_limits(v.id, paths[v.id].path, v.aircraft.speed, winds[v.id])
            for v in vehicles
        }
    except WindError as e:  # the scenario's wind is what makes it impossible
        raise ScenarioError.single(scenario.source or "scenario", "wind", str(e)) from e
    _check_headroom(scenario, ground)
    timing_vehicles = [
        TimingVehicle(v.id, paths[v.id].path, v.altitude_m, ground[v.id], v.aircraft.accel)
        for v in vehicles
    ]
    timing = deconflict_with_headroom(
        partial(
            deconflict,
            timing_vehicles,
            progress=lambda done, total, msg: tell("deconfliction", done, total, msg),
            # a forked helper searches the conflicts of large fleets ahead (timing.pair_search)
            spawn=partial(Forked, workers != 1),
        ),
        scenario.deconfliction,
        headroom_candidates(scenario.deconfliction, wind_top_ms > 0, list(ground.values())),
    )
    times["deconfliction"] = time.perf_counter() - t0
    cpu["deconfliction"] = cpu_s() - c0
    if on_timing is not None:
        on_timing(timing)

    # the dense verification needs only the schedules: a helper process runs it meanwhile
    verifying = Forked(
        workers != 1,
        partial(
            verify_fleet,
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
        ),
    )
    try:
        return _finish(
            scenario, progress, paths, timing, verifying, times, cpu, frame, wind_top_ms, workers
        )
    finally:
        verifying.close()


def _finish(
    scenario: Scenario,
    tell_progress: Progress | None,
    paths: dict[str, PlannedPath],
    timing: FleetTiming,
    verifying: Forked[VerificationReport],
    times: dict[str, float],
    cpu: dict[str, float],
    frame: EnuFrame,
    wind_top_ms: float,
    workers: int | None = None,
) -> PlanRun:
    """run_pipeline after the deconfliction: placement and missions, the verification."""
    vehicles = scenario.vehicles

    def tell(stage: str, done: int, total: int, message: str = "") -> None:
        if tell_progress is not None:
            tell_progress(stage, done, total, message)

    t0, c0 = time.perf_counter(), cpu_s()

    safety = scenario.deconfliction.safety_distance_m
    placements, notes = place_fleet(
        [
            _placed_aircraft(scenario, vid, paths[vid], timing)
            for vid in scenario.deconfliction.priority
        ],
        safety,
        grown_zone_union(scenario.zones, scenario.planner.margin_m),
        # room for two commanded flights, each within its mission's deviation tolerance of the plan
        margin_m=2.0 * max(scenario.mission_for(v.id).max_deviation_m for v in vehicles),
    )

    def mission(vid: str, placement: Placement, level: int = 0) -> Mission:
        """``level``: the tolerances halved that many times (safety.finer_missions)."""
        vt = timing.vehicle(vid)
        v = scenario.vehicle(vid)
        settings = finer_settings(scenario.mission_for(vid), level)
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
            hold_wind_ms=wind_top_ms,  # as placement flew its run-in (safety.placement)
        )

    # the missions are independent: a forked helper builds the second half meanwhile
    ids = [v.id for v in vehicles]
    half = (len(ids) + 1) // 2
    later = Forked(
        workers != 1 and len(ids) > 1,
        lambda: [mission(vid, placements[vid]) for vid in ids[half:]],
    )
    missions: dict[str, Mission] = {}
    try:
        for k, vid in enumerate(ids[:half]):
            tell("missions", k, len(ids), vid)
            missions[vid] = mission(vid, placements[vid])
    except BaseException:
        later.close()  # not left running behind the error
        raise
    tell("missions", half, len(ids))
    missions.update(zip(ids[half:], later.result(), strict=True))
    tell("missions", len(ids), len(ids))
    times["missions"] = time.perf_counter() - t0
    cpu["missions"] = cpu_s() - c0

    t0, c0 = time.perf_counter(), cpu_s()
    report = verifying.result()

    def flights_of(missions: Mapping[str, Mission]) -> list[Flight]:
        return [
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

    flights = flights_of(missions)
    # each model's report is the same alone: a forked helper checks "planned" meanwhile (it
    # inherits the run-ins placement flew), else both in one call (sharing one run-in batch)
    planned = Forked(
        workers != 1, lambda: check_whole_flights(flights, frame, safety, ("planned",))
    )
    if planned.forked:
        try:
            commanded = check_whole_flights(flights, frame, safety, ("commanded",))
        except BaseException:
            planned.close()
            raise
        whole = (*planned.result(), *commanded)
    else:
        whole = check_whole_flights(flights, frame, safety, ("planned", "commanded"))
    if commanded_only_losses(whole):  # tight pairs the items' tolerances close: finer missions
        finer = refine_commanded_losses(
            missions,
            whole,
            lambda vid, level: mission(vid, placements[vid], level),
            lambda ms: check_whole_flights(flights_of(ms), frame, safety),
        )
        missions, whole = finer.missions, finer.whole_flight
        notes = [*notes, *finer.notes]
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
    cpu["verification"] = cpu_s() - c0

    plan = FleetPlan(
        name=scenario.name,
        origin=scenario.origin,
        zones=scenario.zones,
        margin_m=scenario.planner.margin_m,
        # the headroom the schedule was made with (chosen in a wind when the scenario is silent)
        deconfliction=replace(scenario.deconfliction, speed_headroom_ms=timing.speed_headroom_ms),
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
                    speed_schedule=missions[v.id].speed_schedule,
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
    return PlanRun(plan, paths, timing, missions, report, times, whole, tuple(notes), cpu)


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
    if h is None:  # chosen (timing.headroom): only headrooms that leave a band are tried
        return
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
        LoiterScaling.for_site(
            settings.autopilot, scenario.origin.alt_m, scenario.site.temperature_c
        ),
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
