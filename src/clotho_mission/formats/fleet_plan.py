"""fleet_plan.json: the tool's own versioned artifact, written by ``plan`` and read by every later
command (``verify``, ``export``, ``upload``, ``daemon``).

The keys DESIGN.md fixes (format, version, origin, scenario, vehicles[].id, .path.length_m,
.path.segments, .path.points, .trajectory, .mission, .metrics, separation) never change without a
version bump. Beyond them the file carries what an independent re-check needs without the scenario
file: the zones in ENU metres, each vehicle's aircraft limits and altitude, the deconfliction
settings. Floats are written with Python's shortest round-trip repr, so segments and trajectories
read back bit for bit; NaN mission parameters are written as null (as QGroundControl does).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from clotho_mission import __version__
from clotho_mission.errors import FormatError, Problem
from clotho_mission.formats.atomic import write_text_atomic
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.mission.items import Home, MissionItem
from clotho_mission.mission.values import SpeedSchedule
from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    DeconflictionSettings,
    Origin,
    Pose,
    SpeedLimits,
    Zone,
)
from clotho_mission.timing.trajectory import Trajectory
from clotho_mission.timing.verify import PairSeparation

FORMAT = "clotho-mission/fleet-plan"
VERSION = 1
#: DESIGN.md: path samples at most 5 m apart, trajectory samples at most 0.1 s apart
PATH_POINT_STEP_M = 5.0
TRAJECTORY_STEP_S = 0.1


@dataclass(frozen=True)
class MissionRecord:
    """A vehicle's MAVLink mission as planned: the autopilot it is for, its items and home, and
    its route's speed stretches as issued (the time keeper's feed-forward; None in plans written
    before it was kept: the keeper then follows the trajectory's speed)."""

    autopilot: str
    items: tuple[MissionItem, ...]
    home: Home
    speed_schedule: SpeedSchedule | None = None


@dataclass(frozen=True)
class VehiclePlan:
    """Everything planned for one vehicle. ``trajectory`` and ``mission`` are None only in plans
    cut short by an error (never in a plan that ``plan`` reports as good)."""

    id: str
    altitude_m: float
    aircraft: Aircraft
    start: Pose
    goal: Pose
    path: Path
    trajectory: Trajectory | None = None
    mission: MissionRecord | None = None
    metrics: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Separation:
    """The fleet's dense minimum pairwise distances (from the verification)."""

    safety_distance_m: float
    pairs: tuple[PairSeparation, ...]
    #: the start-time error (s, either way) every pair survives (inf: no pair ever comes close)
    start_tolerance_s: float = math.inf

    @property
    def min_m(self) -> float:
        return min((p.min_m for p in self.pairs), default=math.inf)


@dataclass(frozen=True)
class FleetPlan:
    """The planned fleet. ``verification`` is the list of problems the independent check found
    (empty when the plan is good)."""

    name: str
    origin: Origin
    zones: tuple[Zone, ...]
    margin_m: float
    deconfliction: DeconflictionSettings
    vehicles: tuple[VehiclePlan, ...]
    separation: Separation | None = None
    verification: tuple[str, ...] = ()
    scenario_echo: Mapping[str, Any] = field(default_factory=dict)

    @property
    def frame(self) -> EnuFrame:
        return EnuFrame(self.origin)

    def vehicle(self, vehicle_id: str) -> VehiclePlan:
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise KeyError(vehicle_id)


# -- writing -----------------------------------------------------------------------------------
def fleet_plan_to_dict(plan: FleetPlan) -> dict[str, Any]:
    frame = plan.frame
    return {
        "format": FORMAT,
        "version": VERSION,
        "generator": f"clotho-mission {__version__}",
        "name": plan.name,
        "origin": {
            "lat": plan.origin.lat_deg,
            "lon": plan.origin.lon_deg,
            "alt": plan.origin.alt_m,
        },
        "scenario": dict(plan.scenario_echo),
        "zones": [_zone_to_dict(z, frame) for z in plan.zones],
        "margin_m": plan.margin_m,
        "deconfliction": asdict(plan.deconfliction),
        "vehicles": [_vehicle_to_dict(v, frame) for v in plan.vehicles],
        "separation": _separation_to_dict(plan.separation) if plan.separation else None,
        "verification": {"ok": not plan.verification, "violations": list(plan.verification)},
    }


def write_fleet_plan(path: str | os.PathLike[str], plan: FleetPlan) -> None:
    """Write fleet_plan.json atomically.

    Compact (no indentation): the document holds tens of thousands of samples, and only the
    compact form runs in json's C encoder (an indented one is encoded in Python, ~0.5 s for an
    8-aircraft plan). ``python -m json.tool`` shows it indented.
    """
    text = json.dumps(fleet_plan_to_dict(plan), separators=(",", ":"), allow_nan=False)
    write_text_atomic(path, text + "\n")


def _zone_to_dict(zone: Zone, frame: EnuFrame) -> dict[str, Any]:
    def ring_latlon(ring: Sequence[tuple[float, float]]) -> list[list[float]]:
        e, n = np.asarray(ring, dtype=float).T
        lat, lon, _ = frame.to_geodetic(e, n)
        return [[round(float(a), 9), round(float(b), 9)] for a, b in zip(lat, lon)]

    return {
        "id": zone.id,
        "source": zone.source,
        "exterior_en_m": [list(p) for p in zone.exterior],
        "holes_en_m": [[list(p) for p in h] for h in zone.holes],
        "exterior_latlon": ring_latlon(zone.exterior),
    }


def _pose_to_dict(pose: Pose) -> dict[str, float]:
    return {"east_m": pose.east_m, "north_m": pose.north_m, "heading_rad": pose.heading_rad}


def _vehicle_to_dict(v: VehiclePlan, frame: EnuFrame) -> dict[str, Any]:
    samples = v.path.sample_spacing(PATH_POINT_STEP_M)
    out: dict[str, Any] = {
        "id": v.id,
        "altitude_m": v.altitude_m,
        "aircraft": asdict(v.aircraft),
        "start": _pose_to_dict(v.start),
        "goal": _pose_to_dict(v.goal),
        "path": {
            "length_m": v.path.length_m,
            "segments": [s.to_dict() for s in v.path.segments],
            "points": _latlon_points(frame, samples.east_m, samples.north_m, v.altitude_m),
        },
        "trajectory": None,
        "mission": None,
        "metrics": dict(v.metrics),
    }
    if v.trajectory is not None:
        dense = v.trajectory
        # resample only when needed: a trajectory read from a file is already dense enough, and
        # leaving it alone keeps write -> read -> write byte-identical
        if np.max(np.diff(dense.t_s)) > TRAJECTORY_STEP_S * (1 + 1e-9):
            dense = dense.resampled(TRAJECTORY_STEP_S)
        xy = dense.positions(v.path, dense.t_s)
        out["trajectory"] = {
            **dense.to_dict(),
            "points": _latlon_points(frame, xy.east_m, xy.north_m, v.altitude_m),
        }
    if v.mission is not None:
        out["mission"] = {
            "autopilot": v.mission.autopilot,
            "home": {
                "lat": v.mission.home.lat_deg,
                "lon": v.mission.home.lon_deg,
                "alt": v.mission.home.alt_m,
            },
            "items": [_item_to_dict(i) for i in v.mission.items],
        }
        sched = v.mission.speed_schedule
        if sched is not None:
            out["mission"]["speed_schedule"] = {
                "issue_t_s": list(sched.issue_t_s), "ground_ms": list(sched.ground_ms)
            }
    return out


def _latlon_points(frame: EnuFrame, east: Any, north: Any, altitude_m: float) -> list[list[float]]:
    lat, lon, _ = frame.to_geodetic(np.asarray(east), np.asarray(north))
    alt = round(float(altitude_m), 3)
    # tolist(): Python floats, the same values; rounding numpy scalars one by one costs 3x more
    return [[round(a, 9), round(b, 9), alt] for a, b in zip(lat.tolist(), lon.tolist())]


def _nan_to_none(value: float) -> float | None:
    return None if math.isnan(value) else value


def _item_to_dict(item: MissionItem) -> dict[str, Any]:
    return {
        "seq": item.seq,
        "frame": item.frame,
        "command": item.command,
        "params": [_nan_to_none(p) for p in item.param_list],
        "autocontinue": int(bool(item.autocontinue)),
    }


def _separation_to_dict(sep: Separation) -> dict[str, Any]:
    return {
        "min_m": sep.min_m if sep.pairs else None,  # one aircraft: no pair, no distance
        "safety_distance_m": sep.safety_distance_m,
        "start_tolerance_s": None if math.isinf(sep.start_tolerance_s) else sep.start_tolerance_s,
        "pairs": [
            {"a": p.a, "b": p.b, "min_m": p.min_m, "t_s": p.t_s, "place_en_m": list(p.place_en_m)}
            for p in sep.pairs
        ],
    }


# -- reading -----------------------------------------------------------------------------------
class _Reader:
    """Typed access to the JSON document that names the key path of anything missing or wrong."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, key: str, message: str) -> FormatError:
        return FormatError([Problem(self.file, key, message)])

    def get(self, data: Any, key: str, path: str, kind: type | tuple[type, ...]) -> Any:
        if not isinstance(data, Mapping) or key not in data:
            raise self.fail(path, "missing")
        value = data[key]
        if not isinstance(value, kind) or (kind in (int, float) and isinstance(value, bool)):
            names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
            raise self.fail(path, f"expected {names}, got {type(value).__name__}")
        return value

    def number(self, data: Any, key: str, path: str) -> float:
        return float(self.get(data, key, path, (int, float)))


def read_fleet_plan(path: str | os.PathLike[str]) -> FleetPlan:
    """Read and check a fleet_plan.json. Raises FormatError naming the file and the key."""
    name = str(path)
    try:
        text = FsPath(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise FormatError([Problem(name, "", f"cannot read: {exc.strerror or exc}")]) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(
            [Problem(name, f"line {exc.lineno}", f"not valid JSON: {exc.msg}")]
        ) from None
    return fleet_plan_from_dict(data, name)


def fleet_plan_from_dict(data: Any, file: str = "<fleet plan>") -> FleetPlan:
    r = _Reader(file)
    if not isinstance(data, Mapping):
        raise r.fail("", "expected a JSON object")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise r.fail("format", f'expected "{FORMAT}", got {json.dumps(fmt)}')
    version = data.get("version")
    if version != VERSION:
        raise r.fail(
            "version", f"expected {VERSION} (this is clotho-mission {__version__}), got {version!r}"
        )
    o = r.get(data, "origin", "origin", Mapping)
    origin = Origin(
        r.number(o, "lat", "origin.lat"),
        r.number(o, "lon", "origin.lon"),
        r.number(o, "alt", "origin.alt"),
    )
    try:
        zones = tuple(
            Zone(
                id=str(z["id"]),
                exterior=tuple((float(p[0]), float(p[1])) for p in z["exterior_en_m"]),
                holes=tuple(tuple((float(p[0]), float(p[1])) for p in h) for h in z["holes_en_m"]),
                source=str(z.get("source", "inline")),
            )
            for z in r.get(data, "zones", "zones", list)
        )
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise r.fail(
            "zones", f"expected zones with id, exterior_en_m and holes_en_m ({exc})"
        ) from None
    d = r.get(data, "deconfliction", "deconfliction", Mapping)
    try:
        deconfliction = DeconflictionSettings(
            safety_distance_m=float(d["safety_distance_m"]),
            priority=tuple(str(x) for x in d["priority"]),
            arrival=d["arrival"],
            altitude_layers_m=tuple(float(x) for x in d["altitude_layers_m"]),
            time_limit_s=float(d["time_limit_s"]),
            start_tolerance_s=float(d.get("start_tolerance_s", 0.0)),
            speed_headroom_ms=float(d.get("speed_headroom_ms") or 0.0),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise r.fail("deconfliction", f"incomplete deconfliction settings ({exc})") from None
    vehicles = tuple(
        _vehicle_from_dict(r, v, f"vehicles[{i}]")
        for i, v in enumerate(r.get(data, "vehicles", "vehicles", list))
    )
    sep_data = data.get("separation")
    separation = None
    if sep_data is not None:
        try:
            separation = Separation(
                safety_distance_m=float(sep_data["safety_distance_m"]),
                start_tolerance_s=math.inf
                if sep_data.get("start_tolerance_s") is None
                else float(sep_data["start_tolerance_s"]),
                pairs=tuple(
                    PairSeparation(
                        str(p["a"]),
                        str(p["b"]),
                        float(p["min_m"]),
                        float(p["t_s"]),
                        (float(p["place_en_m"][0]), float(p["place_en_m"][1])),
                    )
                    for p in sep_data["pairs"]
                ),
            )
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise r.fail("separation", f"malformed separation ({exc})") from None
    verification = data.get("verification") or {}
    return FleetPlan(
        name=str(data.get("name", "")),
        origin=origin,
        zones=zones,
        margin_m=float(data.get("margin_m", 0.0)),
        deconfliction=deconfliction,
        vehicles=vehicles,
        separation=separation,
        verification=tuple(str(v) for v in verification.get("violations", ())),
        scenario_echo=data.get("scenario") or {},
    )


def _vehicle_from_dict(r: _Reader, v: Any, key: str) -> VehiclePlan:
    vid = r.get(v, "id", f"{key}.id", str)
    p = r.get(v, "path", f"{key}.path", Mapping)
    try:
        segments = [
            Segment.from_dict(s) for s in r.get(p, "segments", f"{key}.path.segments", list)
        ]
        path = Path(tuple(segments))
    except (KeyError, TypeError, ValueError) as exc:
        raise r.fail(f"{key}.path.segments", f"malformed segment ({exc})") from None
    try:
        a = dict(r.get(v, "aircraft", f"{key}.aircraft", Mapping))
        aircraft = Aircraft(
            **{**a, "speed": SpeedLimits(**a["speed"]), "accel": AccelLimits(**a["accel"])}
        )
    except (KeyError, TypeError) as exc:
        raise r.fail(f"{key}.aircraft", f"malformed aircraft limits ({exc})") from None
    start, goal = (Pose(**r.get(v, name, f"{key}.{name}", Mapping)) for name in ("start", "goal"))
    trajectory = None
    if v.get("trajectory") is not None:
        try:
            trajectory = Trajectory.from_dict(v["trajectory"])
        except (KeyError, TypeError, ValueError) as exc:
            raise r.fail(f"{key}.trajectory", f"malformed trajectory ({exc})") from None
    mission = None
    m = v.get("mission")
    if m is not None:
        mission = _mission_from_dict(r, m, f"{key}.mission")
    return VehiclePlan(
        id=vid,
        altitude_m=r.number(v, "altitude_m", f"{key}.altitude_m"),
        aircraft=aircraft,
        start=start,
        goal=goal,
        path=path,
        trajectory=trajectory,
        mission=mission,
        metrics=dict(v.get("metrics") or {}),
    )


def _mission_from_dict(r: _Reader, m: Any, key: str) -> MissionRecord:
    h = r.get(m, "home", f"{key}.home", Mapping)
    home = Home(
        r.number(h, "lat", f"{key}.home.lat"),
        r.number(h, "lon", f"{key}.home.lon"),
        r.number(h, "alt", f"{key}.home.alt"),
    )
    items = []
    for i, it in enumerate(r.get(m, "items", f"{key}.items", list)):
        ik = f"{key}.items[{i}]"
        params = r.get(it, "params", f"{ik}.params", list)
        if len(params) != 7:
            raise r.fail(f"{ik}.params", f"expected 7 parameters, got {len(params)}")
        values = [math.nan if p is None else float(p) for p in params]
        frame = int(r.get(it, "frame", f"{ik}.frame", int))
        items.append(
            MissionItem.from_param_list(
                int(r.get(it, "seq", f"{ik}.seq", int)),
                frame,
                int(r.get(it, "command", f"{ik}.command", int)),
                values,
                autocontinue=bool(r.get(it, "autocontinue", f"{ik}.autocontinue", (int, bool))),
            )
        )
    sched = None
    if m.get("speed_schedule") is not None:
        sk = f"{key}.speed_schedule"
        d = r.get(m, "speed_schedule", sk, Mapping)
        times, speeds = (r.get(d, name, f"{sk}.{name}", list) for name in ("issue_t_s", "ground_ms"))
        for name, values in (("issue_t_s", times), ("ground_ms", speeds)):
            if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in values):
                raise r.fail(f"{sk}.{name}", "expected a list of numbers")
        try:
            sched = SpeedSchedule(tuple(map(float, times)), tuple(map(float, speeds)))
        except ValueError as exc:
            raise r.fail(sk, str(exc).removeprefix("SpeedSchedule: ")) from None
    return MissionRecord(
        autopilot=str(r.get(m, "autopilot", f"{key}.autopilot", str)), items=tuple(items),
        home=home, speed_schedule=sched,
    )  # fmt: skip
