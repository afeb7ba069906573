"""The airspeed a hold is flown at in wind, and the speed change a release makes (pure).

A hold (NAV_LOITER_UNLIM) is flown at the airspeed commanded before it. ArduPlane's loiter holds
the *ground* circle, so on its upwind side the aircraft moves over the ground at the airspeed
less the wind: a hold flown at the first stretch's airspeed in a strong tailwind barely moves
there. Measured in ArduPlane SITL (the 10-aircraft corridor in 10 m/s from 270, 2026-12-18): two
holds commanded at 11.4 and 12.1 m/s EAS never settled on their 320 m circles within the release's
wait (a turn took 2.5-4 still-air turns), and `start` refused them; 12.7 m/s circled.

The rule: a hold flies the first stretch's airspeed unless that leaves the upwind ground speed
below :data:`HOLD_GROUND_FRACTION` of the airspeed, i.e. unless ``V < W / (1 - f)``; then it
flies ``W / (1 - f)`` (1.5 W: 15 m/s in 10 m/s of wind, a turn 1.6 still-air turns long), the
airspeed range's top at most. Still air, and light winds, keep the first stretch's speed, so
their missions are unchanged. A hold flown faster than the route starts is followed, between the
hold and A, by a DO_CHANGE_SPEED to the first stretch: the release sets the current item to
*it* (:func:`release_target`), and the autopilot runs it and starts the leg to A in the same
call (ArduPilot AP_Mission::set_current_cmd -> advance_current_nav_cmd starts the first DO item
it passes), so the run-in slows down from the hold's speed as the airframe responds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.errors import WindError

#: the upwind ground speed a hold keeps, as a fraction of its airspeed (module docstring)
HOLD_GROUND_FRACTION = 1.0 / 3.0


def wind_safe_airspeed_ms(wind_speed_ms: float) -> float:
    """The least true airspeed whose hold keeps :data:`HOLD_GROUND_FRACTION` upwind."""
    return max(wind_speed_ms, 0.0) / (1.0 - HOLD_GROUND_FRACTION)


def hold_airspeed_ms(first_tas_ms: float, wind_speed_ms: float, max_tas_ms: float) -> float:
    """The hold's true airspeed: the first stretch's, raised to the wind-safe one when slower
    (at most ``max_tas_ms``, the airspeed range's top; the caller refuses a hold that the top
    cannot keep: :func:`hold_is_safe`)."""
    return max(first_tas_ms, min(wind_safe_airspeed_ms(wind_speed_ms), max_tas_ms))


def hold_is_safe(hold_tas_ms: float, wind_speed_ms: float) -> bool:
    """Whether a hold at ``hold_tas_ms`` keeps its upwind ground speed (a 1 cm/s tolerance)."""
    return hold_tas_ms >= wind_safe_airspeed_ms(wind_speed_ms) - 0.01


def release_target(items: Sequence[Any], a_index: int) -> int:
    """The index a release makes current: the DO_CHANGE_SPEED right before A when the mission
    has one after its hold (the run-in's speed change), else A itself. ``items`` are positional
    (index = seq), with ``command`` attributes."""
    before = a_index - 1
    if before >= 0 and int(items[before].command) == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        hold = max(
            (i for i in range(before) if int(items[i].command) == mavlink.MAV_CMD_NAV_LOITER_UNLIM),
            default=None,
        )
        if hold is not None:
            return before
    return a_index


def hold_speed_change(
    vehicle_id: str, first_tas_ms: float, wind_speed_ms: float, max_tas_ms: float
) -> float | None:
    """The hold's true airspeed where it must be faster than the first stretch's (None: the
    hold flies the first stretch's speed). Raises WindError when even ``max_tas_ms`` cannot keep
    the hold's upwind ground speed."""
    hold = hold_airspeed_ms(first_tas_ms, wind_speed_ms, max_tas_ms)
    if not hold_is_safe(hold, wind_speed_ms):
        raise WindError(
            vehicle_id,
            f"its hold cannot be flown in a wind of {wind_speed_ms:.1f} m/s: keeping "
            f"{HOLD_GROUND_FRACTION:.2f} of the airspeed over the ground upwind needs "
            f"{wind_safe_airspeed_ms(wind_speed_ms):.1f} m/s true airspeed, above the top of its "
            f"range ({max_tas_ms:.1f} m/s, aircraft.speed.max); use mission.start: immediate, or "
            "plan for a lighter wind",
        )
    return hold if hold > first_tas_ms + 0.005 else None
