"""The scalar keys of every file the tool reads: strict validators worded in the user's terms.

A key's validator says what it expects (``degrees in [0, 360)``, ``an integer in [1, 255]``);
:mod:`clotho_mission.scenario.messages` adds ``, got <value>`` and the loader the key path. They
accept what YAML gives (an int where a float is meant) and nothing that only looks right (a
quoted ``"25"``, a bool for a number).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable
from typing import Annotated, Any

from pydantic import PlainValidator

from clotho_mission.scenario.messages import fail

#: vehicle ids name output files (<id>.plan), so they are restricted to file-name-safe characters
VEHICLE_ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
#: what a vehicle id must be, as messages say it
VEHICLE_ID_EXPECT = "an id of letters, digits, '_', '-' or '.' (it names the output files)"


def number(
    expect: str, ok: Callable[[float], bool] | None = None, *, optional: bool = True
) -> PlainValidator:
    """A finite real number (YAML int or float, never a bool or a string) that passes ``ok``."""

    def check(value: Any) -> float | None:
        if value is None and optional:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail(expect)
        x = float(value)
        if not math.isfinite(x) or (ok is not None and not ok(x)):
            raise fail(expect)
        return x

    return PlainValidator(check)


def integer(
    expect: str, minimum: int, maximum: int | None = None, *, optional: bool = True
) -> PlainValidator:
    """An integer (never a bool or a float) in [minimum, maximum]."""

    def check(value: Any) -> int | None:
        if value is None and optional:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise fail(expect)
        if maximum is not None and value > maximum:
            raise fail(expect)
        return value

    return PlainValidator(check)


def boolean(value: Any) -> bool | None:
    if value is None or isinstance(value, bool):
        return value
    raise fail("true or false")


def choice(*options: str) -> PlainValidator:
    listed = ", ".join(options)

    def check(value: Any) -> str | None:
        if value is None:
            return None
        if isinstance(value, str) and value in options:
            return value
        close = difflib.get_close_matches(str(value), options, n=1, cutoff=0.6)
        raise fail(f"one of {listed}", suggest=f'"{close[0]}"' if close else None)

    return PlainValidator(check)


def vehicle_id(value: Any) -> str:
    if isinstance(value, str) and VEHICLE_ID_PATTERN.match(value):
        return value
    raise fail(VEHICLE_ID_EXPECT)


def text(value: Any) -> str | None:
    """A string with something in it (names, ids, paths)."""
    if value is None:
        return None
    if isinstance(value, str) and value.strip():
        return value
    raise fail("a non-empty string")


Lat = Annotated[float | None, number("latitude in degrees in [-90, 90]", lambda x: -90 <= x <= 90)]
Lon = Annotated[
    float | None, number("longitude in degrees in [-180, 180]", lambda x: -180 <= x <= 180)
]
Metres = Annotated[float | None, number("a distance in metres")]
Altitude = Annotated[float | None, number("an altitude in metres")]
Heading = Annotated[float, number("degrees in [0, 360)", lambda x: 0 <= x < 360, optional=False)]
PositiveMetres = Annotated[float | None, number("a distance in metres > 0", lambda x: x > 0)]
NonNegativeMetres = Annotated[float | None, number("a distance in metres >= 0", lambda x: x >= 0)]
PositiveAltitude = Annotated[
    float, number("an altitude above home in metres > 0", lambda x: x > 0, optional=False)
]
Speed = Annotated[float | None, number("a speed in m/s > 0", lambda x: x > 0)]
Deceleration = Annotated[float | None, number("an acceleration in m/s^2 < 0", lambda x: x < 0)]
Acceleration = Annotated[float | None, number("an acceleration in m/s^2 > 0", lambda x: x > 0)]
BankDeg = Annotated[
    float | None, number("a bank angle in degrees in (0, 90)", lambda x: 0 < x < 90)
]
RollRate = Annotated[float | None, number("a roll rate in deg/s > 0", lambda x: x > 0)]
PitchDeg = Annotated[
    float | None, number("a climb pitch in degrees in (0, 45]", lambda x: 0 < x <= 45)
]
Seconds = Annotated[float | None, number("a time in seconds > 0", lambda x: x > 0)]
WindSpeed = Annotated[float, number("a wind speed in m/s >= 0", lambda x: x >= 0, optional=False)]
WindFrom = Annotated[
    float,
    number(
        "compass degrees in [0, 360) (where the wind blows from)",
        lambda x: 0 <= x < 360,
        optional=False,
    ),
]
Celsius = Annotated[
    float | None, number("a temperature in degrees Celsius in [-60, 60]", lambda x: -60 <= x <= 60)
]


def required(check: Callable[[Any], Any], expect: str) -> PlainValidator:
    """``check`` for a key that may be left out but not given as null."""

    def strict(value: Any) -> Any:
        if value is None:
            raise fail(expect)
        return check(value)

    return PlainValidator(strict)


Flag = Annotated[bool | None, PlainValidator(boolean)]
Bool = Annotated[bool, required(boolean, "true or false")]
RequiredText = Annotated[str, required(text, "a non-empty string")]
VehicleId = Annotated[str, PlainValidator(vehicle_id)]
Text = Annotated[str | None, PlainValidator(text)]
ZoneId = Text
