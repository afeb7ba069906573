"""Read a vehicle's named parameters and its home position over a :class:`~.link.Link`.

Parameters: one PARAM_REQUEST_READ per name (``param_index`` -1, the name in ``param_id``), all
in flight at once; the answer is the PARAM_VALUE from that vehicle (the Link filters by source
system and component) whose ``param_id`` is the name. Names still unanswered are asked again
after each ``timeout_s``, at most ``retries`` times. A vehicle does not answer a name it does not
have (ArduPilot: ``GCS_MAVLINK::param_io_timer`` returns without a reply; MAVSDK's ParamServer
likewise), so a missing name costs the full wait unless ``enough`` ends it: callers ask for every
alternative name of a parameter in one batch.

Decoding: PARAM_VALUE.param_value is a float. ArduPilot sends integer parameters converted to
float (PARAM_ENCODE_C_CAST: ``vp->cast_to_float`` in GCS_Param.cpp); PX4 and MAVSDK put the
int32 bits in the float's bytes (PARAM_ENCODE_BYTEWISE; MAVSDK 4.1 answers an int 1 as 1.4e-45).
So integer types are decoded by the vehicle's convention (``bytewise``).

Home: MAV_CMD_REQUEST_MESSAGE for HOME_POSITION (the current way), then the deprecated
MAV_CMD_GET_HOME_POSITION for older autopilots, alternately until a HOME_POSITION comes. A vehicle
without a home (no GPS fix yet) sends none (ArduPilot: GCS_MAVLINK::send_home_position).
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from .link import Link, mavlink

Clock = Callable[[], float]

#: MAV_PARAM_TYPE values that carry integers (everything but REAL32 / REAL64)
_INTEGER_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}


@dataclass(frozen=True)
class HomePosition:
    """A vehicle's home as it reports it: WGS84 degrees, altitude AMSL (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float


def decode_param_value(value: float, param_type: int, *, bytewise: bool) -> float:
    """The parameter's value from PARAM_VALUE.param_value and param_type.

    ``bytewise``: integer types carry their bits in the float (PX4, MAVSDK); otherwise they were
    converted to float (ArduPilot), and the value is taken as it is.
    """
    fmt = _INTEGER_TYPES.get(param_type)
    if fmt is None or not bytewise:
        return float(value)
    raw = struct.pack("<f", value)
    size = struct.calcsize(fmt)
    return float(struct.unpack(fmt, raw[:size])[0])


def _param_name(msg: object) -> str:
    name = getattr(msg, "param_id", "")
    if isinstance(name, bytes):
        name = name.decode("ascii", errors="replace")
    return str(name).rstrip("\x00")


def read_params(
    link: Link,
    target_system: int,
    target_component: int,
    names: Iterable[str],
    *,
    timeout_s: float = 1.5,
    retries: int = 5,
    bytewise: bool = False,
    enough: Callable[[dict[str, float]], bool] | None = None,
    clock: Clock = time.monotonic,
) -> dict[str, float]:
    """The values of those of ``names`` the vehicle answered for (missing names are absent).

    Stops early once every name is answered, or once ``enough(values)`` says so (checked after
    each answer and each round). Raises LinkError when the link fails.
    """
    wanted = list(dict.fromkeys(n for n in names if n))
    for name in wanted:
        if len(name) > 16:
            raise ValueError(f"parameter name {name!r} is longer than MAVLink's 16 characters")
    values: dict[str, float] = {}
    rounds = 0
    while True:
        missing = [n for n in wanted if n not in values]
        if not missing or (enough is not None and enough(values)) or rounds > retries:
            return values
        for name in missing:
            link.send_param_request_read(target_system, target_component, name)
        rounds += 1
        deadline = clock() + timeout_s
        while (left := deadline - clock()) > 0 and any(n not in values for n in wanted):
            msg = link.recv(
                ("PARAM_VALUE",),
                source_system=target_system,
                source_component=target_component,
                timeout_s=left,
                condition=lambda m: _param_name(m) in wanted,
            )
            if msg is None:
                break
            values[_param_name(msg)] = decode_param_value(
                float(msg.param_value), int(msg.param_type), bytewise=bytewise
            )
            if enough is not None and enough(values):
                return values


def read_home(
    link: Link,
    target_system: int,
    target_component: int,
    *,
    timeout_s: float = 1.5,
    retries: int = 5,
) -> HomePosition | None:
    """The vehicle's HOME_POSITION, or None when it sent none after ``retries`` + 1 requests."""
    link.drain(
        source_system=target_system, source_component=target_component, types=("HOME_POSITION",)
    )
    for attempt in range(retries + 1):
        if attempt % 2 == 0:
            params: tuple[float, ...] = (float(mavlink.MAVLINK_MSG_ID_HOME_POSITION),)
            command = mavlink.MAV_CMD_REQUEST_MESSAGE
        else:
            params, command = (), mavlink.MAV_CMD_GET_HOME_POSITION
        link.send_command_long(target_system, target_component, command, params)
        msg = link.recv(
            ("HOME_POSITION",),
            source_system=target_system,
            source_component=target_component,
            timeout_s=timeout_s,
        )
        if msg is not None:
            return HomePosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
    return None
