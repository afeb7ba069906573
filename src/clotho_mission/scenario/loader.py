"""Read a scenario file (DESIGN.md, "Scenario file") into a validated :class:`Scenario`.

The loader is the file edge of the scenario stage: YAML in, frozen ENU values out. It never lets a
traceback through: every mistake it finds becomes a :class:`~clotho_mission.errors.Problem`
(file, key path, what was expected and what was got), and all of them are raised together as one
:class:`~clotho_mission.errors.ScenarioError`.

Order of work, so that one mistake hides as few others as possible:

1. YAML syntax (``file:line``), duplicate keys, the top-level keys.
2. Each section, each vehicle and each zone against its own pydantic model (schema.py).
3. Merging: ``aircraft:`` defaults with each vehicle's ``aircraft:`` overrides (key by key; a
   vehicle that gives ``min_turn_radius`` or ``bank_max_deg`` replaces the default's turn spec),
   ``mission:`` likewise; then the cross-key rules (speed ordering, exactly one turn spec, ...).
4. Geometry in the ENU frame: zones (>= 3 distinct vertices, simple), start/goal/landing points
   outside every zone grown by ``planner.margin``, ids unique, ``deconfliction.priority`` known.

The origin may be omitted when every position is ``{lat, lon}``; it is then the centroid of the
start points (on the ellipsoid's unit sphere, so it also works across the antimeridian), alt 0.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from pydantic import BaseModel, ValidationError
from shapely.geometry.polygon import orient
from shapely.validation import explain_validity

from clotho_mission.errors import Problem, ScenarioError
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.limits import bank_from_kappa, turn_limits
from clotho_mission.scenario import schema
from clotho_mission.scenario.geojson_zones import GeoJsonReader, ZoneDraft
from clotho_mission.scenario.messages import Loc, fields_at, key_path, show, suggest
from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    DeconflictionSettings,
    LandSettings,
    MissionSettings,
    Origin,
    PlannerSettings,
    Pose,
    Ring,
    Scenario,
    SpeedLimits,
    TakeoffSettings,
    Vehicle,
    Zone,
    compass_deg_to_enu_rad,
)
from clotho_mission.scenario.yaml_lines import parse_yaml

#: the only scenario format version this tool reads
SCENARIO_VERSION = 1
#: points farther than this from the origin are refused: almost always swapped lat/lon
MAX_RANGE_M = 200_000.0


def load_scenario(path: str | Path) -> Scenario:
    """Read, validate and convert a scenario file; raise :class:`ScenarioError` with all problems."""
    source = Path(path)
    name = str(path)
    try:
        text = source.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError.single(name, "", "file not found") from None
    except IsADirectoryError:
        raise ScenarioError.single(name, "", "expected a scenario file, got a directory") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError.single(name, "", f"cannot read: {exc}") from None
    raw, lines, duplicates = parse_yaml(text, name)
    loader = _Loader(name, source, lines)
    for problem, line in duplicates:
        loader.add(problem, line)
    return loader.run(raw)


# --------------------------------------------------------------------------------------------
# the loader proper


@dataclass
class _Loader:
    name: str
    source: Path
    lines: dict[Loc, int]
    problems: list[Problem] = field(default_factory=list)
    _rank: list[float] = field(default_factory=list)

    # ---- problems

    def add(self, problem: Problem, line: int | None = None) -> None:
        """Record a problem; they are reported in file order (line), other files after."""
        self.problems.append(problem)
        if problem.file != self.name:
            self._rank.append(2e9)
        else:
            self._rank.append(float(line) if line is not None else 1e9)

    def problem(self, loc: Loc, message: str, *, file: str | None = None) -> None:
        line = self._line(loc) if file is None else None
        suffix = f" (line {line})" if line is not None else ""
        self.add(Problem(file or self.name, key_path(loc), message + suffix), line)

    def error(self) -> ScenarioError:
        order = sorted(range(len(self.problems)), key=lambda i: (self._rank[i], i))
        return ScenarioError([self.problems[i] for i in order])

    def _line(self, loc: Loc) -> int | None:
        for cut in range(len(loc), -1, -1):
            line = self.lines.get(loc[:cut])
            if line is not None:
                return line if cut > 0 else None
        return None

    def validate(self, model: type[BaseModel], data: Any, loc: Loc) -> Any:
        """``model`` validated from ``data``, or None after recording its problems."""
        try:
            return model.model_validate(data)
        except ValidationError as exc:
            for err in exc.errors(include_url=False):
                if err["type"] == "invalid_key":
                    continue  # reported with its line while reading the YAML
                self.problem(loc + tuple(err["loc"]), self._message(model, err))
            return None

    def _message(self, model: type[BaseModel], err: Any) -> str:
        kind = err["type"]
        got = show(err.get("input"))
        if kind == "clotho":
            ctx = err.get("ctx") or {}
            text = f"expected {ctx.get('expect', '?')}, got {got}"
            if ctx.get("suggest"):
                text += f"; did you mean {ctx['suggest']}?"
            return text
        if kind == "missing":
            return "required key is missing"
        if kind == "extra_forbidden":
            key = str(err["loc"][-1])
            options = fields_at(model, err["loc"][:-1])
            best = suggest(key, options)
            if best:
                return f'unknown key "{key}"; did you mean "{best}"?'
            return f'unknown key "{key}"; expected one of: {", ".join(options)}'
        if kind in ("model_type", "model_attributes_type", "dict_type"):
            return f"expected a mapping of keys to values, got {got}"
        if kind in ("list_type", "tuple_type"):
            return f"expected a list, got {got}"
        return f"{err['msg']}, got {got}"

    # ---- the whole file

    def run(self, raw: Any) -> Scenario:
        if not isinstance(raw, dict):
            got = "an empty file" if raw is None else show(raw)
            self.problem((), f"expected a mapping with `version: 1` and `vehicles:`, got {got}")
            raise self.error()
        top = self.validate(schema.TopIn, raw, ())
        version = raw.get("version")
        if "version" in raw and (
            isinstance(version, bool) or not isinstance(version, int) or version != 1
        ):
            self.problem(
                ("version",),
                f"expected {SCENARIO_VERSION} (the scenario format this tool reads), got {show(version)}",
            )

        sections: dict[str, Any] = {}
        for key in ("origin", "aircraft", "planner", "deconfliction", "mission"):
            data = raw.get(key)
            sections[key] = (
                None if data is None else self.validate(schema.SECTIONS[key], data, (key,))
            )
        failed = {k for k, v in sections.items() if v is None and raw.get(k) is not None}

        vehicles_in = self._items(raw, "vehicles", schema.VehicleIn, required=True)
        raw_ids = self._vehicle_ids(raw.get("vehicles"))
        zones_in = self._items(raw, "no_fly_zones", schema.ZoneIn, required=False)

        origin = self._origin(
            sections["origin"], "origin" in failed, vehicles_in, zones_in, sections["mission"]
        )
        frame = EnuFrame(origin) if origin is not None else None

        planner = self._planner(sections["planner"])
        margin = planner.margin_m if "planner" not in failed else 0.0
        zones = self._zones(zones_in, frame)
        aircraft = self._aircraft(sections["aircraft"], "aircraft" in failed, vehicles_in)
        radii = [a[0].min_turn_radius_m for a in aircraft if a is not None]
        mission = self._mission(
            sections["mission"], ("mission",), frame, turn_radius_m=max(radii, default=None)
        )
        vehicles = self._vehicles(vehicles_in, aircraft, sections["mission"], frame)
        deconfliction = self._deconfliction(sections["deconfliction"], raw_ids)
        if frame is not None:
            self._clearance(vehicles_in, sections["mission"], zones, margin, frame)

        if self.problems or top is None or origin is None:
            if not self.problems:  # cannot happen: every None above recorded a problem
                self.add(Problem(self.name, "", "invalid scenario"))
            raise self.error()
        assert mission is not None and deconfliction is not None
        scenario_name = top.name if top.name is not None else self.source.stem
        echo = self._echo(
            scenario_name, origin, raw, sections, vehicles_in, aircraft, zones, planner,
            deconfliction, mission,
        )  # fmt: skip
        return Scenario(
            name=scenario_name,
            source=self.name,
            origin=origin,
            vehicles=tuple(v for v in vehicles if v is not None),
            zones=tuple(z for z, _ in zones),
            planner=planner,
            deconfliction=deconfliction,
            mission=mission,
            echo=echo,
        )

    def _items(
        self, raw: dict[str, Any], key: str, model: type[BaseModel], *, required: bool
    ) -> list[Any]:
        """Each list item validated on its own; None where an item failed."""
        data = raw.get(key)
        if data is None:
            if required and key in raw:
                self.problem((key,), "expected a non-empty list, got null")
            return []
        if not isinstance(data, list):
            self.problem((key,), f"expected a list, got {show(data)}")
            return []
        if required and not data:
            self.problem((key,), "expected a non-empty list, got []")
        return [self.validate(model, item, (key, i)) for i, item in enumerate(data)]

    def _vehicle_ids(self, items: Any) -> list[str] | None:
        """The vehicle ids as written (also of vehicles with other mistakes); duplicates flagged.

        None when some vehicle has no usable id: then an id elsewhere (priority) cannot be judged.
        """
        ids: list[str] = []
        seen: dict[str, int] = {}
        complete = isinstance(items, list) and bool(items)
        for i, item in enumerate(items if isinstance(items, list) else []):
            vid = item.get("id") if isinstance(item, dict) else None
            if not isinstance(vid, str) or not schema.VEHICLE_ID_PATTERN.match(vid):
                complete = False
                continue
            if vid in seen:
                self.problem(
                    ("vehicles", i, "id"),
                    f'expected a unique vehicle id, got "{vid}" again (also vehicles[{seen[vid]}])',
                )
                complete = False
                continue
            seen[vid] = i
            ids.append(vid)
        return ids if complete else None

    # ---- origin and positions

    def _positions(
        self, vehicles_in: list[Any], zones_in: list[Any], mission: Any
    ) -> Iterator[tuple[Loc, schema.PositionIn]]:
        for i, v in enumerate(vehicles_in):
            if v is None:
                continue
            yield ("vehicles", i, "start"), v.start
            yield ("vehicles", i, "goal"), v.goal
            if v.mission is not None and v.mission.land is not None:
                yield ("vehicles", i, "mission", "land", "point"), v.mission.land.point
        if mission is not None and mission.land is not None:
            yield ("mission", "land", "point"), mission.land.point
        for i, z in enumerate(zones_in):
            if z is None or z.polygon is None:
                continue
            for j, p in enumerate(z.polygon):
                yield ("no_fly_zones", i, "polygon", j), p
            for h, hole in enumerate(z.holes or []):
                for j, p in enumerate(hole):
                    yield ("no_fly_zones", i, "holes", h, j), p

    def _origin(
        self,
        given: schema.OriginIn | None,
        failed: bool,
        vehicles_in: list[Any],
        zones_in: list[Any],
        mission_in: schema.MissionIn | None,
    ) -> Origin | None:
        if given is not None:
            return Origin(given.lat, given.lon, given.alt if given.alt is not None else 0.0)
        if failed:
            return None
        local = [
            loc
            for loc, p in self._positions(vehicles_in, zones_in, mission_in)
            if not p.is_geodetic
        ]
        if local:
            self.problem(
                ("origin",),
                "required key is missing: positions given as {east, north} (first at "
                f"{key_path(local[0])}) need an origin {{lat: .., lon: .., alt: ..}}",
            )
            return None
        starts = [v.start for v in vehicles_in if v is not None]
        if not starts:
            return None
        return _centroid([(p.lat, p.lon) for p in starts])

    def _enu(self, p: schema.PositionIn, frame: EnuFrame) -> tuple[float, float]:
        if p.lat is not None and p.lon is not None:
            return frame.point_to_plane(p.lat, p.lon)
        assert p.east is not None and p.north is not None
        return (p.east, p.north)

    def _in_range(self, loc: Loc, point: tuple[float, float], *, file: str | None = None) -> bool:
        distance = math.hypot(*point)
        if distance <= MAX_RANGE_M:
            return True
        self.problem(
            loc,
            f"expected a point within {MAX_RANGE_M / 1000:.0f} km of the origin, got one "
            f"{distance / 1000:.0f} km away (lat and lon swapped?)",
            file=file,
        )
        return False

    # ---- planner, deconfliction

    def _planner(self, given: schema.PlannerIn | None) -> PlannerSettings:
        d = PlannerSettings()
        if given is None:
            return d
        return PlannerSettings(
            grid_points=_or(given.grid_points, d.grid_points),
            directions=_or(given.directions, d.directions),
            margin_m=_or(given.margin, d.margin_m),
            corner_routes=_or(given.corner_routes, d.corner_routes),
        )

    def _deconfliction(
        self, given: schema.DeconflictionIn | None, known: list[str] | None
    ) -> DeconflictionSettings | None:
        d = DeconflictionSettings()
        ids = known or []
        if given is None:
            return DeconflictionSettings(priority=tuple(dict.fromkeys(ids)))
        priority: list[str] = []
        for i, vid in enumerate(given.priority or []):
            if vid in priority:
                self.problem(
                    ("deconfliction", "priority", i),
                    f'expected each vehicle once, got "{vid}" a second time',
                )
            elif known is not None and vid not in ids:
                # suggest first among the vehicles the list has not named yet
                best = suggest(vid, [i for i in ids if i not in priority]) or suggest(vid, ids)
                hint = f'; did you mean "{best}"?' if best else ""
                self.problem(
                    ("deconfliction", "priority", i),
                    f'expected a vehicle id ({", ".join(ids)}), got "{vid}"{hint}',
                )
            priority.append(vid)
        # vehicles the list leaves out follow in the order of `vehicles:`
        priority += [vid for vid in dict.fromkeys(ids) if vid not in priority]
        layers = list(given.altitude_layers or [])
        for i, layer in enumerate(layers):
            if layer in layers[:i]:
                self.problem(
                    ("deconfliction", "altitude_layers", i),
                    f"expected distinct altitudes, got {show(layer)} twice",
                )
        return DeconflictionSettings(
            safety_distance_m=_or(given.safety_distance, d.safety_distance_m),
            priority=tuple(priority),
            arrival=_or(given.arrival, d.arrival),  # type: ignore[arg-type]
            altitude_layers_m=tuple(layers),
            time_limit_s=_or(given.time_limit_s, d.time_limit_s),
            start_tolerance_s=_or(given.start_tolerance_s, d.start_tolerance_s),
        )

    # ---- aircraft

    def _aircraft(
        self, defaults: schema.AircraftIn | None, failed: bool, vehicles_in: list[Any]
    ) -> list[tuple[Aircraft, dict[str, Any]] | None]:
        """Per vehicle: its merged aircraft and the merged dict (for the echo), or None."""
        out: list[tuple[Aircraft, dict[str, Any]] | None] = [None] * len(vehicles_in)
        if failed:
            return out  # the defaults' own problems are reported; merging would only add noise
        base = defaults.model_dump(exclude_none=True) if defaults is not None else {}
        base_problems = _aircraft_problems(base)
        # wrong values in the defaults are wrong whoever uses them; a key the defaults leave out
        # is a problem only for a vehicle that does not give it either
        inherited: dict[tuple[Loc, str], None] = {
            p: None for p in base_problems if not p[1].startswith("required key is missing")
        }
        for i, v in enumerate(vehicles_in):
            if v is None:
                continue
            merged = _merge_aircraft(
                base, v.aircraft.model_dump(exclude_none=True) if v.aircraft else {}
            )
            problems = _aircraft_problems(merged)
            for sub, message in problems:
                if (sub, message) in base_problems:
                    inherited[(sub, message)] = None
                else:
                    self.problem(("vehicles", i, "aircraft") + sub, message)
            if not problems:
                out[i] = (_build_aircraft(merged), merged)
        for sub, message in inherited:
            self.problem(("aircraft",) + sub, message)
        return out

    # ---- mission

    def _mission(
        self,
        given: schema.MissionIn | None,
        loc: Loc,
        frame: EnuFrame | None,
        *,
        own: schema.MissionIn | None = None,
        turn_radius_m: float | None = None,
    ) -> MissionSettings | None:
        """Mission settings from the scenario's ``mission:`` (and a vehicle's overrides).

        ``turn_radius_m`` is the largest minimum turn radius of the aircraft these settings apply
        to: loiter circles default to 1.2 times it (rounded up to 10 m), since a circle tighter
        than the aircraft can turn is flown wide, and a given ``loiter_radius`` below it is an
        error. The hold sits at least three loiter radii upstream of A, so a released aircraft
        has room to line up with the start route.
        """
        values: dict[str, Any] = {}
        if given is not None:
            values.update(
                {
                    k: getattr(given, k)
                    for k in given.model_fields_set
                    if getattr(given, k) is not None
                }
            )
        if own is not None:
            values.update(
                {k: getattr(own, k) for k in own.model_fields_set if getattr(own, k) is not None}
            )
        d = MissionSettings()
        if turn_radius_m is not None:
            radius_key = (
                ("loiter_radius" in own.model_fields_set)
                if own is not None
                else ("loiter_radius" in values)
            )
            if "loiter_radius" not in values:
                values["loiter_radius"] = max(
                    d.loiter_radius_m, 10.0 * math.ceil(1.2 * turn_radius_m / 10.0)
                )
            elif radius_key and values["loiter_radius"] < turn_radius_m:
                self.problem(
                    loc + ("loiter_radius",),
                    f"expected at least the aircraft's minimum turn radius {turn_radius_m:g} m "
                    f"(a tighter circle is flown wide), got {values['loiter_radius']:g}",
                )
            if "hold_distance" not in values:
                values["hold_distance"] = max(d.hold_distance_m, 3.0 * values["loiter_radius"])
        end = values.get("end", d.end)
        land_in: schema.LandIn | None = values.get("land")
        if end == "land" and land_in is None:
            # report where the `end: land` is that lacks a landing
            where = loc if own is not None and own.end == "land" else ("mission",)
            if own is None or own.end == "land":
                self.problem(
                    where + ("land",),
                    "required key is missing: `end: land` needs `land: {point: .., heading: ..}`",
                )
            return None
        land = None
        if land_in is not None:
            if frame is None:
                return None
            e, n = self._enu(land_in.point, frame)
            land = LandSettings(e, n, compass_deg_to_enu_rad(land_in.heading))
        takeoff = None
        takeoff_in: schema.TakeoffIn | None = values.get("takeoff")
        if takeoff_in is not None:
            t = TakeoffSettings()
            takeoff = TakeoffSettings(
                pitch_deg=_or(takeoff_in.pitch_deg, t.pitch_deg),
                altitude_m=_or(takeoff_in.altitude, t.altitude_m),
            )
        return MissionSettings(
            autopilot=values.get("autopilot", d.autopilot),
            start=values.get("start", d.start),
            end=end,
            land=land,
            takeoff=takeoff,
            max_deviation_m=values.get("max_deviation", d.max_deviation_m),
            speed_step_ms=values.get("speed_step", d.speed_step_ms),
            max_items=values.get("max_items", d.max_items),
            loiter_radius_m=values.get("loiter_radius", d.loiter_radius_m),
            hold_distance_m=values.get("hold_distance", d.hold_distance_m),
        )

    # ---- vehicles

    def _vehicles(
        self,
        vehicles_in: list[Any],
        aircraft: list[tuple[Aircraft, dict[str, Any]] | None],
        mission_in: schema.MissionIn | None,
        frame: EnuFrame | None,
    ) -> list[Vehicle | None]:
        out: list[Vehicle | None] = []
        for i, v in enumerate(vehicles_in):
            if v is None:
                out.append(None)
                continue
            own_mission = None
            if v.mission is not None:
                own_mission = self._mission(
                    mission_in,
                    ("vehicles", i, "mission"),
                    frame,
                    own=v.mission,
                    turn_radius_m=aircraft[i][0].min_turn_radius_m if aircraft[i] else None,  # type: ignore[index]
                )
            if frame is None or aircraft[i] is None:
                out.append(None)
                continue
            start = self._enu(v.start, frame)
            goal = self._enu(v.goal, frame)
            ok = self._in_range(("vehicles", i, "start"), start)
            ok = self._in_range(("vehicles", i, "goal"), goal) and ok
            entry = aircraft[i]
            assert entry is not None
            out.append(
                Vehicle(
                    id=v.id,
                    start=Pose(start[0], start[1], compass_deg_to_enu_rad(v.start_heading)),
                    goal=Pose(goal[0], goal[1], compass_deg_to_enu_rad(v.goal_heading)),
                    altitude_m=v.altitude,
                    aircraft=entry[0],
                    mission=own_mission,
                )
                if ok
                else None
            )
        return out

    # ---- zones

    def _zones(
        self, zones_in: list[Any], frame: EnuFrame | None
    ) -> list[tuple[Zone, shapely.Polygon]]:
        drafts: list[ZoneDraft] = []
        for i, z in enumerate(zones_in):
            if z is None or frame is None:
                continue
            loc: Loc = ("no_fly_zones", i)
            if z.geojson is not None:
                drafts.extend(self._geojson_zones(z.geojson, loc, frame))
                continue
            assert z.polygon is not None
            exterior = [self._enu(p, frame) for p in z.polygon]
            holes = [[self._enu(p, frame) for p in hole] for hole in (z.holes or [])]
            drafts.append(
                ZoneDraft(
                    loc, self.name, key_path(loc), z.id or f"zone{i + 1}", exterior, holes,
                    "inline",
                )
            )  # fmt: skip
        out: list[tuple[Zone, shapely.Polygon]] = []
        seen: dict[str, str] = {}
        for draft in drafts:
            where = draft.key if draft.file == self.name else f"{draft.file} {draft.key}"
            if draft.id in seen:
                self._zone_problem(
                    draft, ".id" if draft.source == "inline" else "",
                    f'expected a unique zone id, got "{draft.id}" again (also {seen[draft.id]})',
                )  # fmt: skip
                continue
            seen[draft.id] = where
            zone = self._zone(draft)
            if zone is not None:
                out.append(zone)
        return out

    def _zone_problem(self, draft: ZoneDraft, sub: str, message: str) -> None:
        """A problem at ``sub`` (".polygon[3]", "[0][2]", ...) below the zone's own key."""
        if draft.file == self.name:
            self.problem(draft.loc + tuple(_split(sub)), message)
        else:
            self.add(Problem(draft.file, draft.key + sub, message))

    def _zone(self, draft: ZoneDraft) -> tuple[Zone, shapely.Polygon] | None:
        inline = draft.source == "inline"
        rings = [(".polygon" if inline else "[0]", draft.exterior)]
        rings += [
            (f".holes[{h}]" if inline else f"[{h + 1}]", hole) for h, hole in enumerate(draft.holes)
        ]
        cleaned: list[list[tuple[float, float]]] = []
        ok = True
        for sub, ring in rings:
            far = [j for j, point in enumerate(ring) if math.hypot(*point) > MAX_RANGE_M]
            if far:
                distance = math.hypot(*ring[far[0]])
                hint = "GeoJSON is [lon, lat]: swapped?" if not inline else "lat and lon swapped?"
                self._zone_problem(
                    draft, f"{sub}[{far[0]}]",
                    f"expected a point within {MAX_RANGE_M / 1000:.0f} km of the origin, got one "
                    f"{distance / 1000:.0f} km away ({hint})",
                )  # fmt: skip
                ok = False
                continue
            points = _clean_ring(ring)
            if len(points) < 3:
                self._zone_problem(
                    draft, sub,
                    f"expected a polygon of at least 3 distinct vertices, got {len(points)}",
                )  # fmt: skip
                ok = False
            cleaned.append(points)
        if not ok:
            return None
        polygon = shapely.Polygon(cleaned[0], cleaned[1:])
        if not polygon.is_valid:
            self._zone_problem(
                draft, ".polygon" if inline else "",
                f"expected a simple polygon (edges must not cross), got "
                f"{_validity(explain_validity(polygon))}",
            )  # fmt: skip
            return None
        polygon = orient(polygon, sign=1.0)
        exterior: Ring = tuple((float(x), float(y)) for x, y in polygon.exterior.coords[:-1])
        holes = tuple(
            tuple((float(x), float(y)) for x, y in ring.coords[:-1]) for ring in polygon.interiors
        )
        return Zone(id=draft.id, exterior=exterior, holes=holes, source=draft.source), polygon

    def _geojson_zones(self, file: str, loc: Loc, frame: EnuFrame) -> list[ZoneDraft]:
        path = self.source.parent / file
        shown = str(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            self.problem(
                loc + ("geojson",),
                f"expected an existing GeoJSON file, got {show(file)} (no file {shown})",
            )
            return []
        except (OSError, UnicodeDecodeError) as exc:
            self.problem(loc + ("geojson",), f"cannot read {shown}: {exc}")
            return []
        except json.JSONDecodeError as exc:
            self.add(Problem(f"{shown}:{exc.lineno}", "", f"not valid JSON: {exc.msg}"))
            return []
        reader = GeoJsonReader(shown, file)
        drafts = reader.read(doc, loc, frame)
        for problem in reader.problems:
            self.add(problem)
        if not drafts and not reader.problems:
            self.problem(
                loc + ("geojson",),
                f"expected at least one Polygon or MultiPolygon in {shown}, got none",
            )
        return drafts

    # ---- clearance of start, goal and landing points

    def _clearance(
        self,
        vehicles_in: list[Any],
        mission_in: schema.MissionIn | None,
        zones: list[tuple[Zone, shapely.Polygon]],
        margin: float,
        frame: EnuFrame,
    ) -> None:
        if not zones:
            return
        polygons = [p for _, p in zones]
        checks: list[tuple[Loc, str, schema.PositionIn]] = []
        for i, v in enumerate(vehicles_in):
            if v is None:
                continue
            checks += [
                (("vehicles", i, "start"), "start", v.start),
                (("vehicles", i, "goal"), "goal", v.goal),
            ]
            if v.mission is not None and v.mission.land is not None:
                checks.append(
                    (
                        ("vehicles", i, "mission", "land", "point"),
                        "landing point",
                        v.mission.land.point,
                    )
                )
        if mission_in is not None and mission_in.land is not None:
            checks.append((("mission", "land", "point"), "landing point", mission_in.land.point))
        if not checks:
            return
        points = shapely.points([self._enu(p, frame) for _, _, p in checks])
        # one vectorised distance matrix: checks x zones
        distance = shapely.distance(points[:, None], np.asarray(polygons, dtype=object)[None, :])
        for (loc, what, _), row in zip(checks, distance, strict=True):
            for (zone, _), d in zip(zones, row, strict=True):
                if d == 0.0:
                    self.problem(
                        loc,
                        f'expected a {what} outside every no-fly zone, got one inside zone "{zone.id}"',
                    )
                elif d <= margin:
                    self.problem(
                        loc,
                        f"expected a {what} farther than planner.margin = {show(margin)} m from "
                        f'every no-fly zone, got {d:.1f} m from zone "{zone.id}"',
                    )

    # ---- the echo for fleet_plan.json

    def _echo(
        self,
        name: str,
        origin: Origin,
        raw: dict[str, Any],
        sections: dict[str, Any],
        vehicles_in: list[Any],
        aircraft: list[tuple[Aircraft, dict[str, Any]] | None],
        zones: list[tuple[Zone, shapely.Polygon]],
        planner: PlannerSettings,
        deconfliction: DeconflictionSettings,
        mission: MissionSettings,
    ) -> dict[str, Any]:
        echo: dict[str, Any] = {
            "version": SCENARIO_VERSION,
            "name": name,
            "origin": {"lat": origin.lat_deg, "lon": origin.lon_deg, "alt": origin.alt_m},
        }
        if sections["aircraft"] is not None:
            echo["aircraft"] = sections["aircraft"].model_dump(exclude_none=True)
        echo["planner"] = {
            "grid_points": planner.grid_points,
            "directions": planner.directions,
            "margin": planner.margin_m,
            "corner_routes": planner.corner_routes,
        }
        echo["deconfliction"] = {
            "safety_distance": deconfliction.safety_distance_m,
            "priority": list(deconfliction.priority),
            "arrival": deconfliction.arrival,
            "altitude_layers": list(deconfliction.altitude_layers_m),
            "time_limit_s": deconfliction.time_limit_s,
            "start_tolerance_s": deconfliction.start_tolerance_s,
        }
        echo["mission"] = _mission_echo(sections["mission"], mission)
        vehicles = []
        for v, entry in zip(vehicles_in, aircraft, strict=True):
            assert v is not None and entry is not None
            item: dict[str, Any] = {
                "id": v.id,
                "start": v.start.echo(),
                "start_heading": v.start_heading,
                "goal": v.goal.echo(),
                "goal_heading": v.goal_heading,
                "altitude": v.altitude,
                "aircraft": entry[1],
            }
            if v.mission is not None:
                item["mission"] = _dump(v.mission)
            vehicles.append(item)
        echo["vehicles"] = vehicles
        echo["no_fly_zones"] = [self._zone_echo(zone, origin) for zone, _ in zones]
        return json.loads(json.dumps(echo))  # a plain, independent JSON tree

    def _zone_echo(self, zone: Zone, origin: Origin) -> dict[str, Any]:
        # zones are echoed in ENU exactly as used (oriented, cleaned), so the plan is self-contained
        out: dict[str, Any] = {
            "id": zone.id,
            "polygon": [{"east": e, "north": n} for e, n in zone.exterior],
        }
        if zone.holes:
            out["holes"] = [[{"east": e, "north": n} for e, n in ring] for ring in zone.holes]
        return out


# --------------------------------------------------------------------------------------------
# helpers


def _or(value: Any, default: Any) -> Any:
    return default if value is None else value


def _split(key: str) -> list[str | int]:
    """'.holes[1]' -> ['holes', 1] (the inverse of _key_path, for sub-keys)."""
    parts: list[str | int] = []
    for chunk in key.replace("[", ".[").split("."):
        if not chunk:
            continue
        parts.append(int(chunk[1:-1]) if chunk.startswith("[") else chunk)
    return parts


def _centroid(points: list[tuple[float | None, float | None]]) -> Origin:
    """Mean direction of the points on the unit sphere (robust across the antimeridian)."""
    x = y = z = 0.0
    for lat, lon in points:
        assert lat is not None and lon is not None
        phi, lam = math.radians(lat), math.radians(lon)
        x += math.cos(phi) * math.cos(lam)
        y += math.cos(phi) * math.sin(lam)
        z += math.sin(phi)
    lat_deg = math.degrees(math.atan2(z, math.hypot(x, y)))
    lon_deg = math.degrees(math.atan2(y, x))
    return Origin(lat_deg, lon_deg, 0.0)


def _clean_ring(ring: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Drop repeated consecutive vertices and the closing vertex."""
    out: list[tuple[float, float]] = []
    for p in ring:
        if not out or math.dist(p, out[-1]) > 1e-9:
            out.append(p)
    while len(out) > 1 and math.dist(out[0], out[-1]) <= 1e-9:
        out.pop()
    return out


def _validity(reason: str) -> str:
    """shapely's explain_validity text ("Self-intersection[x y]") in words, ENU metres."""
    head, _, rest = reason.partition("[")
    coords = rest.rstrip("]").split()
    if len(coords) >= 2:
        try:
            e, n = float(coords[0]), float(coords[1])
            return f"{head.strip().lower()} at east {e:.1f} m, north {n:.1f} m"
        except ValueError:
            pass
    return reason.lower()


def _merge_aircraft(base: dict[str, Any], own: dict[str, Any]) -> dict[str, Any]:
    merged = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    if "min_turn_radius" in own or "bank_max_deg" in own:
        # a vehicle's own turn spec replaces the default's, whichever form either uses
        merged.pop("min_turn_radius", None)
        merged.pop("bank_max_deg", None)
    for key, value in own.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def _aircraft_problems(a: dict[str, Any]) -> list[tuple[Loc, str]]:
    """Cross-key rules of a merged aircraft: (sub key path, message) per problem."""
    out: list[tuple[Loc, str]] = []
    radius, bank = a.get("min_turn_radius"), a.get("bank_max_deg")
    if radius is not None and bank is not None:
        out.append(((), "expected one of min_turn_radius and bank_max_deg, got both"))
    elif radius is None and bank is None:
        out.append(
            (
                ("min_turn_radius",),
                "required key is missing: give min_turn_radius (m) or bank_max_deg (deg)",
            )
        )
    if a.get("bank_rate_max_deg_s") is None:
        out.append((("bank_rate_max_deg_s",), "required key is missing (the roll rate, deg/s)"))
    for group, keys in (("speed", ("min", "max", "cruise")), ("accel", ("min", "max"))):
        values = a.get(group)
        if values is None:
            out.append(((group,), "required key is missing"))
            continue
        for key in keys:
            if values.get(key) is None:
                out.append(((group, key), "required key is missing"))
    speed = a.get("speed") or {}
    lo, hi, cruise = speed.get("min"), speed.get("max"), speed.get("cruise")
    if lo is not None and hi is not None and lo > hi:
        out.append((("speed", "max"), f"expected max >= min = {show(lo)} m/s, got {show(hi)}"))
    elif lo is not None and hi is not None and cruise is not None and not lo <= cruise <= hi:
        out.append(
            (
                ("speed", "cruise"),
                f"expected cruise within [min, max] = [{show(lo)}, {show(hi)}] m/s, got {show(cruise)}",
            )
        )
    return out


def _build_aircraft(a: dict[str, Any]) -> Aircraft:
    speed = SpeedLimits(a["speed"]["min"], a["speed"]["max"], a["speed"]["cruise"])
    accel = AccelLimits(a["accel"]["min"], a["accel"]["max"])
    limits = turn_limits(
        speed_ms=speed.max_ms,
        bank_rate_max_deg_s=a["bank_rate_max_deg_s"],
        min_turn_radius_m=a.get("min_turn_radius"),
        bank_max_deg=a.get("bank_max_deg"),
    )
    return Aircraft(
        kappa_max_per_m=limits.kappa_max,
        sigma_max_per_m2=limits.sigma_max,
        min_turn_radius_m=limits.min_turn_radius_m,
        bank_max_deg=math.degrees(bank_from_kappa(limits.kappa_max, speed.max_ms)),
        bank_rate_max_deg_s=a["bank_rate_max_deg_s"],
        speed=speed,
        accel=accel,
    )


def _dump(model: BaseModel) -> dict[str, Any]:
    """A section as given (None left out), positions as written."""
    return model.model_dump(exclude_none=True)


def _mission_echo(given: schema.MissionIn | None, m: MissionSettings) -> dict[str, Any]:
    out: dict[str, Any] = {
        "autopilot": m.autopilot,
        "start": m.start,
        "end": m.end,
        "max_deviation": m.max_deviation_m,
        "speed_step": m.speed_step_ms,
        "max_items": m.max_items,
        "loiter_radius": m.loiter_radius_m,
        "hold_distance": m.hold_distance_m,
    }
    if given is not None and given.land is not None:
        out["land"] = {"point": given.land.point.echo(), "heading": given.land.heading}
    if m.takeoff is not None:
        out["takeoff"] = {"pitch_deg": m.takeoff.pitch_deg, "altitude": m.takeoff.altitude_m}
    return out
