"""Read a scenario file (DESIGN.md, "Scenario file") into a validated :class:`Scenario`.

The loader is the file edge of the scenario stage, a thin reader: YAML in, frozen ENU values out.
It never lets a traceback through: every mistake becomes a :class:`~clotho_mission.errors.Problem`
(file, key path, what was expected and what was got), and all of them are raised together as one
:class:`~clotho_mission.errors.ScenarioError`, in file order.

Order of work, so that one mistake hides as few others as possible:

1. YAML syntax (``file:line``), duplicate keys (:mod:`.yaml_lines`), the top level.
2. Each section, each vehicle and each zone against its own pydantic model (:mod:`.schema`).
3. The origin and the ENU projection (:mod:`.positions`), the zones (:mod:`.zones`).
4. Defaults merged with each vehicle's overrides, into model values (:mod:`.settings`).
5. What needs several sections or the geometry (:mod:`.checks`): ids, clearance of start, goal
   and landing points.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel

from clotho_mission.errors import Problem, ScenarioError
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.scenario import checks, positions, schema, settings
from clotho_mission.scenario.echo import EchoParts, echo
from clotho_mission.scenario.messages import show
from clotho_mission.scenario.model import Scenario, Vehicle
from clotho_mission.scenario.problems import Problems
from clotho_mission.scenario.yaml_lines import read_yaml_file
from clotho_mission.scenario.zones import build_zones

#: the sections validated as one mapping each (vehicles and zones are validated item by item)
_SECTIONS = ("origin", "aircraft", "planner", "deconfliction", "mission", "site")


def load_scenario(path: str | Path) -> Scenario:
    """Read, validate and convert a scenario file; raise :class:`ScenarioError` with all problems."""
    raw, problems = read_yaml_file(path, ScenarioError, "a scenario file")
    return _read(problems, Path(path), raw)


def _read(problems: Problems, source: Path, raw: Any) -> Scenario:
    if not isinstance(raw, dict):
        got = "an empty file" if raw is None else show(raw)
        problems.at((), f"expected a mapping with `version: 1` and `vehicles:`, got {got}")
        raise problems.error(ScenarioError)
    top = problems.validate(schema.TopIn, raw)
    sections: dict[str, Any] = {
        key: None
        if raw.get(key) is None
        else problems.validate(schema.SECTIONS[key], raw[key], (key,))
        for key in _SECTIONS
    }
    failed = {k for k, v in sections.items() if v is None and raw.get(k) is not None}
    vehicles_in = _items(problems, raw, "vehicles", schema.VehicleIn, required=True)
    raw_ids = checks.vehicle_ids(problems, raw.get("vehicles"))
    zones_in = _items(problems, raw, "no_fly_zones", schema.ZoneIn, required=False)
    mission_in: schema.MissionIn | None = sections["mission"]

    origin = positions.origin(
        problems, sections["origin"], "origin" in failed, vehicles_in, zones_in, mission_in
    )
    frame = EnuFrame(origin) if origin is not None else None
    planner = settings.planner(sections["planner"])
    margin = planner.margin_m if "planner" not in failed else 0.0
    zones = build_zones(problems, source, zones_in, frame)
    aircraft = settings.aircraft(problems, sections["aircraft"], "aircraft" in failed, vehicles_in)
    radii = [a[0].min_turn_radius_m for a in aircraft if a is not None]
    mission = settings.mission(
        problems, mission_in, ("mission",), frame, turn_radius_m=max(radii, default=None)
    )
    vehicles = _vehicles(problems, vehicles_in, aircraft, mission_in, frame)
    checks.priority_known(problems, sections["deconfliction"], raw_ids)
    deconfliction = settings.deconfliction(sections["deconfliction"], raw_ids)
    wind = settings.wind(problems, raw.get("wind"))
    if wind is not None:
        checks.wind_within_reach(problems, wind, vehicles, isinstance(raw.get("wind"), dict))
    if frame is not None:
        checks.clearance(problems, vehicles_in, mission_in, zones, margin, frame)

    if problems or top is None or origin is None or mission is None or wind is None:
        if not problems:  # cannot happen: every None above recorded a problem
            problems.add(Problem(problems.name, "", "invalid scenario"))
        raise problems.error(ScenarioError)
    scenario_name = top.name if top.name is not None else source.stem
    site = settings.site(sections["site"])
    parts = EchoParts(
        name=scenario_name, origin=origin, aircraft_in=sections["aircraft"],
        mission_in=mission_in, vehicles_in=vehicles_in, aircraft=aircraft, zones=zones,
        planner=planner, deconfliction=deconfliction, mission=mission,
        site=site if raw.get("site") is not None else None, wind=wind if wind.bands else None,
    )  # fmt: skip
    return Scenario(
        name=scenario_name,
        source=problems.name,
        origin=origin,
        vehicles=tuple(v for v in vehicles if v is not None),
        zones=tuple(z for z, _ in zones),
        planner=planner,
        deconfliction=deconfliction,
        mission=mission,
        site=site,
        wind=wind,
        echo=echo(parts),
    )


def _items(
    problems: Problems, raw: dict[str, Any], key: str, model: type[BaseModel], *, required: bool
) -> list[Any]:
    """Each list item validated on its own; None where an item failed."""
    data = raw.get(key)
    if data is None:
        if required and key in raw:
            problems.at((key,), "expected a non-empty list, got null")
        return []
    if not isinstance(data, list):
        problems.at((key,), f"expected a list, got {show(data)}")
        return []
    if required and not data:
        problems.at((key,), "expected a non-empty list, got []")
    return [problems.validate(model, item, (key, i)) for i, item in enumerate(data)]


def _vehicles(
    problems: Problems,
    vehicles_in: list[Any],
    aircraft: list[settings.AircraftEntry | None],
    mission_in: schema.MissionIn | None,
    frame: EnuFrame | None,
) -> list[Vehicle | None]:
    out: list[Vehicle | None] = []
    for i, v in enumerate(vehicles_in):
        entry = aircraft[i] if v is not None else None
        own_mission = None
        if v is not None and v.mission is not None:
            own_mission = settings.mission(
                problems, mission_in, ("vehicles", i, "mission"), frame, own=v.mission,
                turn_radius_m=entry[0].min_turn_radius_m if entry is not None else None,
            )  # fmt: skip
        if v is None or frame is None or entry is None:
            out.append(None)
            continue
        start = positions.pose(v.start, v.start_heading, frame)
        goal = positions.pose(v.goal, v.goal_heading, frame)
        ok = positions.in_range(problems, ("vehicles", i, "start"), (start.east_m, start.north_m))
        ok = (
            positions.in_range(problems, ("vehicles", i, "goal"), (goal.east_m, goal.north_m))
            and ok
        )
        vehicle = Vehicle(v.id, start, goal, v.altitude, entry[0], own_mission)
        out.append(vehicle if ok else None)
    return out
