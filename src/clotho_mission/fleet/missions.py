"""Which mission each vehicle of a fleet gets: from a fleet plan, or from its own mission file.

A fleet file names its missions in one of three ways (DESIGN.md, "Fleet file"): a scenario that is
planned on the fly, a fleet_plan.json, or a .plan / .waypoints file per vehicle. Planning a
scenario is the pipeline's job (a higher stage), so the caller hands in the planned fleet plan, or
a function that produces it; this module only picks each vehicle's items and checks that they fit
the vehicle (known id, same autopilot convention).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from clotho_mission.errors import FleetFileError, Problem, VerificationError
from clotho_mission.fleet.config import FleetConfig, VehicleConfig
from clotho_mission.mission.items import CMD_NAV_WAYPOINT, FRAME_GLOBAL, Home, MissionItem

#: the autopilot a mission is assumed to be for when nothing says otherwise
DEFAULT_AUTOPILOT = "ardupilot"


@dataclass(frozen=True)
class VehicleMission:
    """The items one vehicle is to hold, the autopilot convention they follow, and their origin."""

    vehicle: str
    items: tuple[MissionItem, ...]
    autopilot: str
    source: str
    #: the home the plan assumes (None: take an ArduPilot mission's item 0)
    home: Home | None = None
    #: the plan's mission.max_deviation (None: not known, e.g. a mission file)
    max_deviation_m: float | None = None

    @property
    def planned_home(self) -> Home | None:
        """The plan's home: given, or an ArduPilot mission's item 0 (a global NAV_WAYPOINT)."""
        if self.home is not None or self.autopilot != "ardupilot" or not self.items:
            return self.home
        first = self.items[0]
        if (
            first.command == CMD_NAV_WAYPOINT
            and first.frame == FRAME_GLOBAL
            and (first.x or first.y)
        ):
            return Home.from_item(first)
        return None


def needs_fleet_plan(config: FleetConfig) -> bool:
    """True when some vehicle takes its mission from the fleet's scenario or fleet plan."""
    return any(v.mission is None for v in config.vehicles)


def resolve_missions(
    config: FleetConfig, fleet_plan: Callable[[], Any] | Any | None = None
) -> dict[str, VehicleMission]:
    """Each vehicle's mission, keyed by vehicle id, in fleet-file order.

    ``fleet_plan`` is a FleetPlan (``.vehicles[i].id`` and ``.mission.items``), or a function
    returning one (called only if some vehicle needs it), or None to read the fleet file's
    ``plan:``. Raises FleetFileError naming every vehicle whose mission cannot be found or does
    not fit.
    """
    problems: list[Problem] = []
    missions: dict[str, VehicleMission] = {}
    plan_vehicles: dict[str, Any] = {}
    plan_name = ""
    if needs_fleet_plan(config):
        plan = fleet_plan() if callable(fleet_plan) else fleet_plan
        if plan is None:
            if config.plan is None:
                raise FleetFileError.single(
                    str(config.source), "scenario", "the scenario must be planned first"
                )
            from clotho_mission.formats.fleet_plan import read_fleet_plan

            plan = read_fleet_plan(config.plan)
        plan_name = str(config.plan or config.scenario or "the fleet plan")
        failed = tuple(getattr(plan, "verification", ()) or ())
        if failed:
            # a plan whose dense re-check found a violation never reaches a vehicle
            raise VerificationError(
                f"{plan_name} failed verification ({len(failed)} violation(s)); re-plan it "
                "before uploading:\n  " + "\n  ".join(failed)
            )
        plan_vehicles = {str(v.id): v for v in plan.vehicles}
    for vehicle in config.vehicles:
        key = f"vehicles.{vehicle.id}"
        home, max_deviation = None, None
        if vehicle.mission is not None:
            items, autopilot = _read_mission_file(vehicle.mission, vehicle.autopilot)
            source = str(vehicle.mission)
        elif vehicle.id in plan_vehicles:
            entry = plan_vehicles[vehicle.id].mission
            items = tuple(entry.items)
            autopilot = getattr(entry, "autopilot", None)
            source = plan_name
            home = getattr(entry, "home", None)
            max_deviation = _max_deviation(getattr(plan, "scenario_echo", None), vehicle.id)
        else:
            known = ", ".join(plan_vehicles) or "none"
            problems.append(
                Problem(
                    str(config.source),
                    key,
                    f"no vehicle {vehicle.id!r} in {plan_name} (it has: {known}); "
                    "rename it or give it its own `mission:` file",
                )
            )
            continue
        problem = _fit_problem(config, vehicle, items, autopilot, source)
        if problem is not None:
            problems.append(problem)
            continue
        missions[vehicle.id] = VehicleMission(
            vehicle=vehicle.id,
            items=tuple(item.with_seq(seq) for seq, item in enumerate(items)),
            autopilot=vehicle.autopilot or autopilot or DEFAULT_AUTOPILOT,
            source=source,
            home=home if isinstance(home, Home) else None,
            max_deviation_m=max_deviation,
        )
    if problems:
        raise FleetFileError(problems)
    return missions


def _max_deviation(echo: Mapping[str, Any] | None, vehicle_id: str) -> float | None:
    """mission.max_deviation of one vehicle from a fleet plan's scenario echo (None: absent)."""
    if not isinstance(echo, Mapping):
        return None
    sections = [
        v.get("mission")
        for v in echo.get("vehicles") or ()
        if isinstance(v, Mapping) and v.get("id") == vehicle_id
    ]
    for section in [*sections, echo.get("mission")]:
        if isinstance(section, Mapping):
            for key in ("max_deviation", "max_deviation_m"):
                if isinstance(section.get(key), int | float):
                    return float(section[key])
    return None


def _fit_problem(
    config: FleetConfig,
    vehicle: VehicleConfig,
    items: Sequence[MissionItem],
    autopilot: str | None,
    source: str,
) -> Problem | None:
    key = f"vehicles.{vehicle.id}"
    if not items:
        return Problem(str(config.source), f"{key}.mission", f"{source} holds no mission items")
    if vehicle.autopilot and autopilot and vehicle.autopilot != autopilot:
        # ArduPilot missions carry home as item 0, PX4 missions do not: uploading one to the other
        # shifts every index (DO_JUMP targets, the release item) and flies a wrong first leg.
        return Problem(
            str(config.source),
            f"{key}.autopilot",
            f"the vehicle is {vehicle.autopilot} but its mission in {source} was made for "
            f"{autopilot}; plan it for {vehicle.autopilot} (scenario `mission: {{autopilot: ...}}`)",
        )
    return None


def _read_mission_file(
    path: Path, autopilot: str | None
) -> tuple[tuple[MissionItem, ...], str | None]:
    """Items (numbered for ``autopilot``: ArduPilot has home as item 0, PX4 not) and, if the
    file says, the autopilot of a .plan or .waypoints file."""
    if path.suffix.lower() == ".plan":
        from clotho_mission.formats.qgc_plan import read_plan

        loaded: Any = read_plan(path, autopilot=autopilot)
    else:
        from clotho_mission.formats.waypoints import read_waypoints

        loaded = read_waypoints(path, autopilot=autopilot or DEFAULT_AUTOPILOT)
        if autopilot is None:
            return tuple(loaded.items), None
    items = getattr(loaded, "items", loaded)
    autopilot = getattr(loaded, "autopilot", None)
    return tuple(items), autopilot if isinstance(autopilot, str) else None
