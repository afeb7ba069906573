"""A vehicle's time keeper from a fleet plan: shared by the daemon and ``start --keep-time``.

:func:`keeper_for` reads what :class:`clotho_mission.control.keeper.ScheduleKeeper` needs from
the plan: the vehicle's path and trajectory, the plan's ENU frame, the aircraft's airspeed range
(the law never commands outside it), the mission's autopilot (its DO_CHANGE_SPEED convention),
the origin's elevation and the site temperature (for the EAS conversion, as the mission's own
speed items were converted), the seqs of the mission's speed items, and the route's waypoints
(A to B, from the mission's shape) with their arc lengths on the path, so the keeper knows from
MISSION_CURRENT which part of the route a vehicle is on, and when it is before A or past B.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from clotho_mission.control import progress, speed_law
from clotho_mission.control.keeper import RouteItems, ScheduleKeeper
from clotho_mission.control.runin import RunInLine
from clotho_mission.errors import MissionError
from clotho_mission.formats.fleet_plan import FleetPlan, fleet_plan_from_dict
from clotho_mission.mission.airspeed import true_airspeed_ms
from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED, CMD_NAV_WAYPOINT
from clotho_mission.safety.occupancy import mission_shape


def keeper_for(
    plan: FleetPlan,
    vehicle_id: str,
    airspeed_range: tuple[float | None, float | None] = (None, None),
    **law: Any,
) -> ScheduleKeeper:
    """The keeper of ``vehicle_id`` in ``plan``; ``law`` overrides SpeedLawParams' defaults.

    ``airspeed_range``: the vehicle's own commandable airspeeds (its autopilot's convention, e.g.
    ArduPlane's AIRSPEED_MIN/MAX, EAS; None: not known); the keeper commands inside both them and
    the plan's aircraft range (the autopilot ignores a DO_CHANGE_SPEED outside its own).
    Raises MissionError when the vehicle has no trajectory or mission (a plan cut short)."""
    v = plan.vehicle(vehicle_id)
    if v.trajectory is None or v.mission is None:
        raise MissionError(vehicle_id, "the plan has no trajectory or mission to keep time on")
    site = plan.scenario_echo.get("site") or {}
    temperature = site.get("temperature_c") if isinstance(site, dict) else None
    temperature = None if temperature is None else float(temperature)
    lo, hi = v.aircraft.speed.min_ms, v.aircraft.speed.max_ms
    alt_amsl = plan.origin.alt_m + v.altitude_m
    own = [
        None
        if x is None
        else float(
            true_airspeed_ms(
                x,
                v.mission.autopilot,
                alt_amsl,
                temperature,
                temperature_alt_amsl_m=plan.origin.alt_m,
            )
        )  # fmt: skip
        for x in airspeed_range
    ]
    lo = lo if own[0] is None else max(lo, own[0])
    hi = hi if own[1] is None else min(hi, own[1])
    if not lo < hi:
        raise MissionError(
            vehicle_id,
            f"no airspeed to keep time with: the plan's {v.aircraft.speed.min_ms:g}.."
            f"{v.aircraft.speed.max_ms:g} m/s and the vehicle's {airspeed_range} do not overlap",
        )
    track = progress.PathTrack.from_path(v.path)
    return ScheduleKeeper(
        track=track,
        trajectory=v.trajectory,
        frame=plan.frame,
        params=speed_law.SpeedLawParams(lo, hi, **law),
        autopilot=v.mission.autopilot,
        home_amsl_m=plan.origin.alt_m,
        altitude_m=v.altitude_m,
        temperature_c=temperature,
        speed_item_seqs=frozenset(
            seq  # as uploaded: the items numbered in order (fleet.missions)
            for seq, item in enumerate(v.mission.items)
            if item.command == CMD_DO_CHANGE_SPEED
        ),
        route=route_items(plan, v.mission.items, track),
        runin=runin_line(plan, v.mission.items),
        speed_schedule=v.mission.speed_schedule,
    )


def runin_line(plan: FleetPlan, items: Any) -> RunInLine | None:
    """The line a released aircraft flies into A (from its hold's centre, control.runin), None
    when the mission has no hold before A (nothing is released: nothing to keep before A)."""
    numbered = [item.with_seq(k) for k, item in enumerate(items)]
    try:
        shape = mission_shape(numbered, plan.frame)
    except ValueError:
        return None
    if shape.hold is None:
        return None
    a = numbered[shape.route_first]
    e, n, _ = plan.frame.to_enu(a.lat_deg, a.lon_deg, plan.origin.alt_m + a.z)
    before = numbered[shape.route_first - 1]
    speed = None  # the release's run-in speed item (mission.hold_speed), if it has one
    if shape.hold_speed_ratio != 1.0 and before.command == CMD_DO_CHANGE_SPEED:
        speed = float(before.param2)
    try:
        return RunInLine(float(e), float(n), shape.hold[0], shape.hold[1], airspeed_ms=speed)
    except ValueError:  # a hold centred on A
        return None


def route_items(plan: FleetPlan, items: Any, track: progress.PathTrack) -> RouteItems | None:
    """The route's NAV_WAYPOINT seqs (as uploaded: numbered in order) from A to B and their arc
    lengths on the path; None when the mission has no route of two waypoints."""
    numbered = [item.with_seq(k) for k, item in enumerate(items)]
    try:
        shape = mission_shape(numbered, plan.frame)
    except ValueError:
        return None
    seqs = [
        k
        for k in range(shape.route_first, shape.route_last + 1)
        if numbered[k].command == CMD_NAV_WAYPOINT
    ]
    if len(seqs) < 2:
        return None
    home = plan.origin.alt_m
    enu = [plan.frame.to_enu(numbered[k].lat_deg, numbered[k].lon_deg, home + numbered[k].z)
           for k in seqs]  # fmt: skip
    arcs = progress.waypoint_arcs_m(track, [p[0] for p in enu], [p[1] for p in enu])
    return RouteItems(tuple(seqs), tuple(float(x) for x in arcs))


def keeper_factory(
    current_plan: Callable[[], Any], **law: Any
) -> Callable[[Any, float], ScheduleKeeper]:
    """A ``KeeperFactory`` (daemon.timekeeper) of schedule keepers: ``current_plan()`` gives the
    fleet-plan document (a dict) or FleetPlan the vehicle flies, read when a flight's keeper is
    made (its frame, origin and site are not in the VehiclePlan the daemon hands over)."""

    def make(vehicle_plan: Any, t0_utc_s: float) -> ScheduleKeeper:
        plan = current_plan()
        if plan is None:
            raise MissionError(vehicle_plan.id, "no plan to keep time on")
        if not isinstance(plan, FleetPlan):
            plan = fleet_plan_from_dict(plan)
        return keeper_for(plan, vehicle_plan.id, **law)

    return make
