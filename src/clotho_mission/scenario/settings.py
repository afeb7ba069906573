"""Validated sections to model values: defaults filled, per-vehicle overrides merged, SI units.

``aircraft:`` and ``mission:`` are defaults that each vehicle may override key by key; a vehicle
that gives ``min_turn_radius`` or ``bank_max_deg`` replaces the default's turn spec. The merged
aircraft is checked as a whole against :class:`~clotho_mission.scenario.schema.AircraftSpec`:
a mistake in the defaults is reported once, at ``aircraft``; a key the defaults leave out only
for a vehicle that does not give it either.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import ValidationError

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.limits import bank_from_kappa, turn_limits
from clotho_mission.scenario import checks, schema
from clotho_mission.scenario.messages import Loc, describe, show
from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    DeconflictionSettings,
    LandSettings,
    MissionSettings,
    PlannerSettings,
    Site,
    SpeedLimits,
    TakeoffSettings,
    Wind,
    WindBand,
    compass_deg_to_enu_rad,
)
from clotho_mission.scenario.positions import to_enu
from clotho_mission.scenario.problems import Problems

#: a vehicle's aircraft and the merged dict it came from (for the echo)
AircraftEntry = tuple[Aircraft, dict[str, Any]]


def _or(value: Any, default: Any) -> Any:
    return default if value is None else value


def planner(given: schema.PlannerIn | None) -> PlannerSettings:
    d = PlannerSettings()
    if given is None:
        return d
    return PlannerSettings(
        grid_points=_or(given.grid_points, d.grid_points),
        directions=_or(given.directions, d.directions),
        margin_m=_or(given.margin, d.margin_m),
        corner_routes=_or(given.corner_routes, d.corner_routes),
        tangent_routes=_or(given.tangent_routes, d.tangent_routes),
        refine=_or(given.refine, d.refine),
    )


def deconfliction(
    given: schema.DeconflictionIn | None, known: list[str] | None
) -> DeconflictionSettings:
    """The settings; ``priority`` completed with the vehicles it leaves out, in file order."""
    d = DeconflictionSettings()
    ids = list(dict.fromkeys(known or []))
    if given is None:
        return DeconflictionSettings(priority=tuple(ids))
    priority = list(given.priority or [])
    priority += [vid for vid in ids if vid not in priority]
    return DeconflictionSettings(
        safety_distance_m=_or(given.safety_distance, d.safety_distance_m),
        priority=tuple(priority),
        arrival=_or(given.arrival, d.arrival),
        altitude_layers_m=tuple(given.altitude_layers or []),
        time_limit_s=_or(given.time_limit_s, d.time_limit_s),
        start_tolerance_s=_or(given.start_tolerance_s, d.start_tolerance_s),
        speed_headroom_ms=_or(given.speed_headroom_ms, d.speed_headroom_ms),
    )


def site(given: schema.SiteIn | None) -> Site:
    return Site() if given is None else Site(temperature_c=given.temperature_c)


def wind(problems: Problems, data: Any) -> Wind | None:
    """``wind:`` as one ``{speed, from_deg}`` or a list of bands; None after a problem."""
    if data is None:
        return Wind()
    bands: list[schema.WindBandIn]
    if isinstance(data, dict):
        single = problems.validate(schema.WindIn, data, ("wind",))
        if single is None:
            return None
        bands = [single]
    elif isinstance(data, list):
        listed = problems.validate(schema.WindBandsIn, data, ("wind",))
        if listed is None:
            return None
        bands = listed.root
    else:
        problems.at(
            ("wind",),
            "expected a wind {speed: .., from_deg: ..} or a list of altitude bands, "
            f"got {show(data)}",
        )
        return None
    return Wind(tuple(WindBand(b.speed, b.from_deg, b.below_m) for b in bands))


# --------------------------------------------------------------------------------------------
# aircraft


def aircraft(
    problems: Problems, defaults: schema.AircraftIn | None, failed: bool, vehicles_in: list[Any]
) -> list[AircraftEntry | None]:
    """Per vehicle: its merged aircraft and the merged dict (for the echo), or None."""
    out: list[AircraftEntry | None] = [None] * len(vehicles_in)
    if failed:
        return out  # the defaults' own problems are reported; merging would only add noise
    base = defaults.model_dump(exclude_none=True) if defaults is not None else {}
    _, base_problems = _spec(base)
    # wrong values in the defaults are wrong whoever uses them; a key the defaults leave out
    # is a problem only for a vehicle that does not give it either
    inherited: dict[tuple[Loc, str], None] = {
        p: None for p in base_problems if not p[1].startswith("required key is missing")
    }
    for i, v in enumerate(vehicles_in):
        if v is None:
            continue
        merged = _merge(base, v.aircraft.model_dump(exclude_none=True) if v.aircraft else {})
        spec, found = _spec(merged)
        for sub, message in found:
            if (sub, message) in base_problems:
                inherited[(sub, message)] = None
            else:
                problems.at(("vehicles", i, "aircraft") + sub, message)
        if spec is not None:
            out[i] = (_build_aircraft(spec), merged)
    for sub, message in inherited:
        problems.at(("aircraft",) + sub, message)
    return out


def _spec(merged: dict[str, Any]) -> tuple[schema.AircraftSpec | None, list[tuple[Loc, str]]]:
    """The merged aircraft as a whole, or the problems that keep it from being one."""
    try:
        return schema.AircraftSpec.model_validate(merged), []
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        return None, [describe(schema.AircraftSpec, err) for err in errors]


def _merge(base: dict[str, Any], own: dict[str, Any]) -> dict[str, Any]:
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


def _build_aircraft(a: schema.AircraftSpec) -> Aircraft:
    assert a.speed.min is not None and a.speed.max is not None and a.speed.cruise is not None
    assert a.accel.min is not None and a.accel.max is not None
    assert a.bank_rate_max_deg_s is not None
    speed = SpeedLimits(a.speed.min, a.speed.max, a.speed.cruise)
    limits = turn_limits(
        speed_ms=speed.max_ms,
        bank_rate_max_deg_s=a.bank_rate_max_deg_s,
        min_turn_radius_m=a.min_turn_radius,
        bank_max_deg=a.bank_max_deg,
    )
    return Aircraft(
        kappa_max_per_m=limits.kappa_max,
        sigma_max_per_m2=limits.sigma_max,
        min_turn_radius_m=limits.min_turn_radius_m,
        bank_max_deg=math.degrees(bank_from_kappa(limits.kappa_max, speed.max_ms)),
        bank_rate_max_deg_s=a.bank_rate_max_deg_s,
        speed=speed,
        accel=AccelLimits(a.accel.min, a.accel.max),
    )


# --------------------------------------------------------------------------------------------
# mission


def mission(
    problems: Problems,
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
    for part in (given, own):
        if part is not None:
            values.update(
                {k: getattr(part, k) for k in part.model_fields_set if getattr(part, k) is not None}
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
        elif radius_key:
            checks.loiter_radius(problems, loc, values["loiter_radius"], turn_radius_m)
        if "hold_distance" not in values:
            values["hold_distance"] = max(d.hold_distance_m, 3.0 * values["loiter_radius"])
    end = values.get("end", d.end)
    land_in: schema.LandIn | None = values.get("land")
    if end == "land" and land_in is None:
        # report where the `end: land` is that lacks a landing
        where = loc if own is not None and own.end == "land" else ("mission",)
        if own is None or own.end == "land":
            problems.at(
                where + ("land",),
                "required key is missing: `end: land` needs `land: {point: .., heading: ..}`",
            )
        return None
    land = None
    if land_in is not None:
        if frame is None:
            return None
        e, n = to_enu(land_in.point, frame)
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
