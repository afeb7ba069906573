"""The release's wind guard: refuse a fleet whose relative timing the measured wind would break.

Before the timed release, every vehicle reports its own wind estimate (ArduPlane's WIND, asked
for with its position). If the plan cannot keep its separation in that wind on the shared
schedule clock (:func:`clotho_mission.control.wind_check.predict`: some pair below R_safe between
A and B), releasing would bet the aircraft on a plan that no longer holds: the guard says so, by
pair, time and distance, and what to do instead (plan with the wind in the scenario). The
prediction flies the plan's paths with the plan's airspeed ranges; the vehicles' own ranges,
read only after the release, are not known yet.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from clotho_mission.control.wind_check import predict


def mean_wind(winds: Mapping[str, tuple[float, float]]) -> tuple[float, float] | None:
    """The vehicles' winds averaged as vectors (None: no vehicle reported one)."""
    if not winds:
        return None
    we = sum(w[0] for w in winds.values()) / len(winds)
    wn = sum(w[1] for w in winds.values()) / len(winds)
    return we, wn


def wind_guard(plan: Any) -> Callable[[Mapping[str, tuple[float, float]]], str | None]:
    """A check for ``release_fleet(check_winds=...)``: the vehicles' measured winds (east, north,
    m/s) in, a refusal (str) or None out, for the fleet plan ``plan`` (formats.FleetPlan)."""
    vehicles = [v for v in plan.vehicles if v.trajectory is not None]
    safety = float(plan.deconfliction.safety_distance_m)

    def check(winds: Mapping[str, tuple[float, float]]) -> str | None:
        wind = mean_wind(winds)
        if wind is None or len(vehicles) < 2:
            return None
        p = predict(
            [v.id for v in vehicles], [v.path for v in vehicles],
            [v.trajectory for v in vehicles], [v.altitude_m for v in vehicles],
            [(v.aircraft.speed.min_ms, v.aircraft.speed.max_ms) for v in vehicles], wind,
        )  # fmt: skip
        if p.closest_m >= safety:
            return None
        speed = math.hypot(*wind)
        from_deg = math.degrees(math.atan2(-wind[0], -wind[1])) % 360.0
        return (
            f"the wind the vehicles measure ({speed:.1f} m/s from {from_deg:.0f} deg) breaks the "
            f"plan's relative timing: on the shared clock {p.pair[0]} and {p.pair[1]} are "
            f"predicted {p.closest_m:.1f} m apart at t = {p.t_s:.0f} s (R_safe {safety:g} m; no "
            f"clock rate suits every vehicle for {p.infeasible_s:.0f} s); plan with "
            f"`wind: {{speed: {speed:.1f}, from_deg: {from_deg:.0f}}}` in the scenario, or "
            "release anyway with --accept-wind"
        )

    return check
