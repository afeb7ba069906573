"""What a simulated vehicle says about itself: parameters and HOME_POSITION (child side of sim.py).

Parameters are served by MAVSDK's own ParamServer plugin (``provide_param_float`` /
``provide_param_int``), an implementation independent of ours: it answers PARAM_REQUEST_READ by
name, encodes integers bytewise (as PX4 does) and ignores names it does not have. HOME_POSITION is
answered here instead (pymavlink-encoded, with a COMMAND_ACK), because MAVSDK 4.1.0's
TelemetryServer sends it with altitude 0 whatever was published; a vehicle given no home
answers MAV_RESULT_FAILED and no HOME_POSITION, like ArduPilot before its home is set.

Defaults are ArduPlane SITL's (Tools/autotest/models/plane.parm and the firmware defaults it
leaves alone): AIRSPEED_MIN 10, AIRSPEED_MAX 30, AIRSPEED_CRUISE 22 m/s, WP_RADIUS 50 m,
WP_LOITER_RAD 80 m, NAVL1_PERIOD 15 s, NAVL1_DAMPING 0.75, ROLL_LIMIT_DEG 65, RTL_ALTITUDE 100 m,
ARSPD_TYPE 100 (SITL), ARSPD_USE 1. Integer-typed in ArduPilot: WP_RADIUS, WP_LOITER_RAD,
ARSPD_TYPE, ARSPD_USE.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

DEFAULT_PARAMS: dict[str, float] = {
    "AIRSPEED_MIN": 10.0,
    "AIRSPEED_MAX": 30.0,
    "AIRSPEED_CRUISE": 22.0,
    "WP_RADIUS": 50,
    "WP_LOITER_RAD": 80,
    "NAVL1_PERIOD": 15.0,
    "NAVL1_DAMPING": 0.75,
    "NAVL1_LIM_BANK": 0.0,
    "ROLL_LIMIT_DEG": 65.0,
    "RTL_ALTITUDE": 100.0,
    "ARSPD_TYPE": 100,
    "ARSPD_USE": 1,
}
#: ArduPilot's integer parameters among the defaults (served with MAVSDK's int type)
INTEGER_PARAMS = frozenset({"WP_RADIUS", "WP_LOITER_RAD", "ARSPD_TYPE", "ARSPD_USE"})
_COMMAND_LONG_ID = mavlink.MAVLINK_MSG_ID_COMMAND_LONG


class TruthResponder:  # pragma: no cover - runs in the simulated vehicle's child process
    """One vehicle's parameters (in MAVSDK's ParamServer) and home (answered here)."""

    def __init__(self, server_component: Any, sysid: int, compid: int) -> None:
        from mavsdk.plugins.param_server.param_server import ParamServer

        self.sysid, self.compid = sysid, compid
        self.params = ParamServer(server_component)
        self.home: tuple[float, float, float] | None = None
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True

    def update(self, params: Mapping[str, float] | None = None, home: Any = "keep") -> None:
        """Provide (or change) parameters; set the home ([lat, lon, alt AMSL] or None)."""
        for name, value in (params or {}).items():
            if name in INTEGER_PARAMS or isinstance(value, int):
                self.params.provide_param_int(name, int(value))
            else:
                self.params.provide_param_float(name, float(value))
        if home != "keep":
            self.home = None if home is None else (float(home[0]), float(home[1]), float(home[2]))

    def intercept(self, data: bytes) -> list[bytes] | None:
        """The replies (datagrams) to a home request in ``data`` (MAVSDK must not see it), or
        None when ``data`` is something else."""
        if (
            len(data) < 10
            or data[0] != 0xFD
            or int.from_bytes(data[7:10], "little") != _COMMAND_LONG_ID
        ):
            return None
        for msg in self._parser.parse_buffer(data) or []:
            if msg.get_type() != "COMMAND_LONG" or msg.target_system not in (0, self.sysid):
                continue
            asked = msg.command == mavlink.MAV_CMD_GET_HOME_POSITION or (
                msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE
                and int(msg.param1) == mavlink.MAVLINK_MSG_ID_HOME_POSITION
            )
            if not asked:
                continue
            out: list[bytes] = []
            result = mavlink.MAV_RESULT_FAILED
            if self.home is not None:
                lat, lon, alt = self.home
                home = mavlink.MAVLink_home_position_message(
                    int(round(lat * 1e7)),
                    int(round(lon * 1e7)),
                    int(round(alt * 1000)),
                    0.0,
                    0.0,
                    0.0,
                    [1.0, 0.0, 0.0, 0.0],
                    0.0,
                    0.0,
                    0.0,
                )
                out.append(home.pack(self._mav))
                result = mavlink.MAV_RESULT_ACCEPTED
            ack = mavlink.MAVLink_command_ack_message(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
            return [*out, ack.pack(self._mav)]
        return None
