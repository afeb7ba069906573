"""No-fly zones from GeoJSON files (RFC 7946: positions are [lon, lat(, alt)])."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from clotho_mission.errors import Problem
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.scenario.messages import Loc, show


@dataclass
class ZoneDraft:
    """A zone read from the file, before the geometry checks."""

    loc: Loc  # where in the scenario file (for messages)
    file: str  # the file that holds it (the scenario or a GeoJSON file)
    key: str  # key path inside that file
    id: str
    exterior: list[tuple[float, float]]
    holes: list[list[tuple[float, float]]]
    source: str


@dataclass
class GeoJsonReader:
    shown: str  # the file's path as shown in messages
    given: str  # the path as written in the scenario
    problems: list[Problem] = field(default_factory=list)

    def fail(self, key: str, message: str) -> None:
        self.problems.append(Problem(self.shown, key, message))

    def read(self, doc: Any, loc: Loc, frame: EnuFrame) -> list[ZoneDraft]:
        if not isinstance(doc, dict):
            self.fail("", f"expected a GeoJSON object, got {show(doc)}")
            return []
        kind = doc.get("type")
        if kind == "FeatureCollection":
            features = doc.get("features")
            if not isinstance(features, list):
                self.fail("features", f"expected a list of features, got {show(features)}")
                return []
            items = [(f"features[{i}]", f, i) for i, f in enumerate(features)]
        elif kind == "Feature":
            items = [("", doc, 0)]
        elif kind in ("Polygon", "MultiPolygon"):
            items = [("", {"type": "Feature", "geometry": doc, "properties": {}}, 0)]
        else:
            self.fail(
                "type",
                f"expected FeatureCollection, Feature, Polygon or MultiPolygon, got {show(kind)}",
            )
            return []
        drafts: list[ZoneDraft] = []
        for key, feature, index in items:
            drafts.extend(self._feature(key, feature, index, loc, frame))
        return drafts

    def _feature(
        self, key: str, feature: Any, index: int, loc: Loc, frame: EnuFrame
    ) -> list[ZoneDraft]:
        dot = f"{key}." if key else ""
        if not isinstance(feature, dict) or feature.get("type") != "Feature":
            self.fail(key, f"expected a Feature, got {show(feature)}")
            return []
        geometry = feature.get("geometry")
        if geometry is None:
            return []  # a feature without geometry is allowed by RFC 7946 and has no zone
        if not isinstance(geometry, dict):
            self.fail(f"{dot}geometry", f"expected a geometry object, got {show(geometry)}")
            return []
        kind = geometry.get("type")
        if kind not in ("Polygon", "MultiPolygon"):
            return []  # points, lines, ... are not zones
        coords = geometry.get("coordinates")
        polygons = [coords] if kind == "Polygon" else coords
        if not isinstance(polygons, list):
            self.fail(f"{dot}geometry.coordinates", f"expected a list of rings, got {show(coords)}")
            return []
        props = feature.get("properties") if isinstance(feature.get("properties"), dict) else {}
        assert isinstance(props, dict)
        base = next(
            (
                str(v)
                for v in (props.get("id"), props.get("name"), feature.get("id"))
                if v not in (None, "")
            ),
            f"{self.given}#{index}",
        )
        drafts = []
        for k, polygon in enumerate(polygons):
            where = f"{dot}geometry.coordinates" + (f"[{k}]" if kind == "MultiPolygon" else "")
            rings = self._rings(where, polygon, frame)
            if rings is None:
                continue
            zone_id = base if len(polygons) == 1 else f"{base}-{k + 1}"
            drafts.append(
                ZoneDraft(
                    loc, self.shown, where, zone_id, rings[0], rings[1:],
                    f"{self.given}#{index}",
                )
            )  # fmt: skip
        return drafts

    def _rings(
        self, where: str, polygon: Any, frame: EnuFrame
    ) -> list[list[tuple[float, float]]] | None:
        if not isinstance(polygon, list) or not polygon:
            self.fail(where, f"expected a list of linear rings, got {show(polygon)}")
            return None
        rings: list[list[tuple[float, float]]] = []
        for r, ring in enumerate(polygon):
            if not isinstance(ring, list):
                self.fail(
                    f"{where}[{r}]", f"expected a list of [lon, lat] positions, got {show(ring)}"
                )
                return None
            lons: list[float] = []
            lats: list[float] = []
            for j, pos in enumerate(ring):
                ok = (
                    isinstance(pos, list)
                    and len(pos) in (2, 3)
                    and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in pos)
                    and -180 <= pos[0] <= 180
                    and -90 <= pos[1] <= 90
                )
                if not ok:
                    self.fail(
                        f"{where}[{r}][{j}]",
                        f"expected a [lon, lat] position in degrees (lon in [-180, 180], lat in "
                        f"[-90, 90]), got {show(pos)}",
                    )
                    return None
                lons.append(float(pos[0]))
                lats.append(float(pos[1]))
            e, n = frame.to_plane(lats, lons)
            rings.append([(float(x), float(y)) for x, y in zip(e, n, strict=True)])
        return rings
