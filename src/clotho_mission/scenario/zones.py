"""No-fly zones of a scenario: inline polygons and GeoJSON files, as checked ENU polygons.

Each zone needs at least three distinct vertices, a simple outline (edges that do not cross)
and points within range of the origin; ids are unique (``zone<N>`` by default). Rings are
cleaned (repeated and closing vertices dropped) and oriented: exterior counter-clockwise,
holes clockwise, as :class:`~clotho_mission.scenario.model.Zone` promises.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry.polygon import orient
from shapely.validation import explain_validity

from clotho_mission.errors import Problem
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.scenario.geojson_zones import GeoJsonReader, ZoneDraft
from clotho_mission.scenario.messages import Loc, key_path, show
from clotho_mission.scenario.model import Ring, Zone
from clotho_mission.scenario.positions import out_of_range, to_enu
from clotho_mission.scenario.problems import Problems

ZonePolygon = tuple[Zone, shapely.Polygon]


def build_zones(
    problems: Problems, source: Path, zones_in: list[Any], frame: EnuFrame | None
) -> list[ZonePolygon]:
    """The valid zones (with their shapely polygons); problems recorded for the others."""
    drafts: list[ZoneDraft] = []
    for i, z in enumerate(zones_in):
        if z is None or frame is None:
            continue
        loc: Loc = ("no_fly_zones", i)
        if z.geojson is not None:
            drafts.extend(_geojson_zones(problems, source, z.geojson, loc, frame))
            continue
        assert z.polygon is not None
        exterior = [to_enu(p, frame) for p in z.polygon]
        holes = [[to_enu(p, frame) for p in hole] for hole in (z.holes or [])]
        drafts.append(
            ZoneDraft(
                loc, problems.name, key_path(loc), z.id or f"zone{i + 1}", exterior, holes,
                "inline",
            )
        )  # fmt: skip
    out: list[ZonePolygon] = []
    seen: dict[str, str] = {}
    for draft in drafts:
        where = draft.key if draft.file == problems.name else f"{draft.file} {draft.key}"
        if draft.id in seen:
            _zone_problem(
                problems, draft, ".id" if draft.source == "inline" else "",
                f'expected a unique zone id, got "{draft.id}" again (also {seen[draft.id]})',
            )  # fmt: skip
            continue
        seen[draft.id] = where
        zone = _zone(problems, draft)
        if zone is not None:
            out.append(zone)
    return out


def _zone_problem(problems: Problems, draft: ZoneDraft, sub: str, message: str) -> None:
    """A problem at ``sub`` (".polygon[3]", "[0][2]", ...) below the zone's own key."""
    if draft.file == problems.name:
        problems.at(draft.loc + tuple(_split(sub)), message)
    else:
        problems.add(Problem(draft.file, draft.key + sub, message))


def _zone(problems: Problems, draft: ZoneDraft) -> ZonePolygon | None:
    inline = draft.source == "inline"
    rings = [(".polygon" if inline else "[0]", draft.exterior)]
    rings += [
        (f".holes[{h}]" if inline else f"[{h + 1}]", hole) for h, hole in enumerate(draft.holes)
    ]
    cleaned: list[list[tuple[float, float]]] = []
    ok = True
    hint = "lat and lon swapped?" if inline else "GeoJSON is [lon, lat]: swapped?"
    for sub, ring in rings:
        far = [(j, reason) for j, p in enumerate(ring) if (reason := out_of_range(p, hint))]
        if far:
            _zone_problem(problems, draft, f"{sub}[{far[0][0]}]", far[0][1])
            ok = False
            continue
        points = _clean_ring(ring)
        if len(points) < 3:
            _zone_problem(
                problems, draft, sub,
                f"expected a polygon of at least 3 distinct vertices, got {len(points)}",
            )  # fmt: skip
            ok = False
        cleaned.append(points)
    if not ok:
        return None
    polygon = shapely.Polygon(cleaned[0], cleaned[1:])
    if not polygon.is_valid:
        _zone_problem(
            problems, draft, ".polygon" if inline else "",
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


def _geojson_zones(
    problems: Problems, source: Path, file: str, loc: Loc, frame: EnuFrame
) -> list[ZoneDraft]:
    path = source.parent / file
    shown = str(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        problems.at(
            loc + ("geojson",),
            f"expected an existing GeoJSON file, got {show(file)} (no file {shown})",
        )
        return []
    except (OSError, UnicodeDecodeError) as exc:
        problems.at(loc + ("geojson",), f"cannot read {shown}: {exc}")
        return []
    except json.JSONDecodeError as exc:
        problems.add(Problem(f"{shown}:{exc.lineno}", "", f"not valid JSON: {exc.msg}"))
        return []
    reader = GeoJsonReader(shown, file)
    drafts = reader.read(doc, loc, frame)
    for problem in reader.problems:
        problems.add(problem)
    if not drafts and not reader.problems:
        problems.at(
            loc + ("geojson",),
            f"expected at least one Polygon or MultiPolygon in {shown}, got none",
        )
    return drafts


def _split(key: str) -> list[str | int]:
    """'.holes[1]' -> ['holes', 1] (the inverse of key_path, for sub-keys)."""
    parts: list[str | int] = []
    for chunk in key.replace("[", ".[").split("."):
        if not chunk:
            continue
        parts.append(int(chunk[1:-1]) if chunk.startswith("[") else chunk)
    return parts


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


def zone_echo(zone: Zone) -> dict[str, Any]:
    """A zone in ENU exactly as used (oriented, cleaned), so the plan is self-contained."""
    out: dict[str, Any] = {
        "id": zone.id,
        "polygon": [{"east": e, "north": n} for e, n in zone.exterior],
    }
    if zone.holes:
        out["holes"] = [[{"east": e, "north": n} for e, n in ring] for ring in zone.holes]
    return out
