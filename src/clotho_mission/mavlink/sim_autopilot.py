"""The flying simulated autopilot: the kinematic vehicles of :mod:`clotho_mission.sim` behind an
ArduPlane-like MAVLink face (no sockets, no clock: :mod:`.sim_flight` brings both).

One :class:`SimAutopilot` flies a fleet (one run of the vectorised vehicle per aircraft) and
answers, per vehicle, what the project's ground side asks of an ArduPlane:

- HEARTBEAT as ArduPilot (MAV_TYPE_FIXED_WING, armed, mode AUTO) and the mission protocol
  (:mod:`.vehicle_mission`, a vehicle-side implementation apart from the ground client);
- PARAM_REQUEST_READ / PARAM_REQUEST_LIST / PARAM_SET with ArduPlane's names and SITL's values
  (:data:`~.sim_truth.DEFAULT_PARAMS`), integers sent as a cast to float, as ArduPilot does; the
  airframe flies these values (AIRSPEED_MIN/MAX, WP_RADIUS, WP_LOITER_RAD, NAVL1_PERIOD/DAMPING,
  ROLL_LIMIT_DEG);
- COMMAND_LONG, acknowledged: MAV_CMD_DO_SET_MISSION_CURRENT (the release),
  MAV_CMD_DO_CHANGE_SPEED (airspeed, EAS like ArduPlane; outside AIRSPEED_MIN..MAX: FAILED and
  ignored), MAV_CMD_REQUEST_MESSAGE and MAV_CMD_GET_HOME_POSITION, MAV_CMD_SET_MESSAGE_INTERVAL
  (accepted; the streams keep their rates); the legacy MISSION_SET_CURRENT message too;
- MISSION_ITEM_REACHED the moment a vehicle moves on from an item, for the last item before
  its new one (the DO item after a waypoint, as ArduPlane's one pending message per channel);
- streams: GLOBAL_POSITION_INT and VFR_HUD (airspeed in EAS) every :data:`FAST_PERIOD_S`,
  HEARTBEAT, SYSTEM_TIME (GPS time = ``epoch_utc_s`` + sim time: at a speed-up it runs that much
  faster than the host clock, as SITL's does), MISSION_CURRENT and WIND (ArduPilot's message:
  direction the wind comes from) every :data:`SLOW_PERIOD_S`, in vehicle seconds.

Takeoff is not flown: when a vehicle's first mission is stored it is placed airborne on the
mission's hold (the first NAV_LOITER_UNLIM), at the hold's altitude, ``hold_phase_deg`` round its
circle (compass bearing from the centre), flying the last airspeed item before it; later uploads
keep the current item, as ArduPlane does. Before any mission it circles its home.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.airspeed import eas_to_tas, eas_to_tas_factor
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    SPEED_TYPE_AIRSPEED,
    Home,
)
from clotho_mission.sim import vehicle
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.executor import CompiledMissions, compile_missions
from clotho_mission.sim.wind import Wind

from .sim_truth import DEFAULT_PARAMS, INTEGER_PARAMS
from .vehicle_mission import VehicleMissionStore, hold_and_release

#: GLOBAL_POSITION_INT and VFR_HUD stream period (vehicle seconds)
FAST_PERIOD_S = 0.25
#: HEARTBEAT, SYSTEM_TIME, MISSION_CURRENT and WIND stream period (vehicle seconds)
SLOW_PERIOD_S = 1.0
#: ArduPlane's custom_mode for AUTO
PLANE_MODE_AUTO = 10
_ARMED_AUTO = (
    mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    | mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
)


@dataclass(frozen=True)
class SimVehicleSpec:
    """One simulated vehicle: its system id, its home (AMSL), where on its hold it starts."""

    sysid: int
    home: Home
    hold_phase_deg: float = 0.0


#: ArduPlane SITL moves through the air EAS2TAS^this faster than the TAS it computes from its EAS
#: demand: measured 2026-12-18 on paper case 3's holds in still air (their ground speed over the
#: commanded EAS x EAS2TAS: 1.0072 / 1.0103 / 1.0079 at EAS2TAS 1.0072 / 1.0102 / 1.0072), and in
#: 10 m/s from 90 their drift round the circle against the hold model: +0.23..+0.33 s per 20 s at
#: EAS x EAS2TAS, -0.04..+0.01 s at EAS x EAS2TAS^2 (cause in SITL's airspeed sensor model not
#: traced). Until then a constant 1.008 fitted on the A->B times of 6 case-3 flights at 150 m AMSL
#: (EAS2TAS 1.0072 there: the same within 0.1 %)
SITL_EAS2TAS_EXPONENT = 1.0


def airframe_from_params(params: Mapping[str, float], base: Airframe | None = None) -> Airframe:
    """The airframe that flies what the parameters say (ArduPlane names, SI units); by default
    with SITL's calibration (:data:`SITL_EAS2TAS_EXPONENT`)."""
    base = base or Airframe(eas2tas_exponent=SITL_EAS2TAS_EXPONENT)
    return replace(
        base,
        airspeed_min_ms=float(params["AIRSPEED_MIN"]),
        airspeed_max_ms=float(params["AIRSPEED_MAX"]),
        wp_radius_m=float(params["WP_RADIUS"]),
        loiter_radius_m=float(params["WP_LOITER_RAD"]),
        l1_period_s=float(params["NAVL1_PERIOD"]),
        l1_damping=float(params["NAVL1_DAMPING"]),
        roll_limit_deg=float(params["ROLL_LIMIT_DEG"]),
        loiter_lim_bank_deg=float(params.get("NAVL1_LIM_BANK", 0.0)),
    )


@dataclass
class _Face:
    """Per vehicle: its spec, its stored mission, when its streams are next due."""

    spec: SimVehicleSpec
    store: VehicleMissionStore
    placed: bool = False
    next_fast_s: float = 0.0
    next_slow_s: float = 0.0
    replies: list[Any] = field(default_factory=list)


class SimAutopilot:
    """A fleet of simulated ArduPlanes; :meth:`handle` messages, :meth:`step` time, :meth:`due`
    streams. Vehicle time starts at 0; ``epoch_utc_s`` is the GPS time at t = 0."""

    def __init__(
        self,
        specs: Sequence[SimVehicleSpec],
        frame: EnuFrame,
        wind: Wind | None = None,
        *,
        params: Mapping[str, float] | None = None,
        airframe: Airframe | None = None,
        epoch_utc_s: float | None = 0.0,
        seed: int = 0,
        compid: int = 1,
    ) -> None:
        if not specs:
            raise ValueError("no simulated vehicles asked for")
        self.specs = tuple(specs)
        self.frame = frame
        self.wind = wind or Wind()
        self.params: dict[str, float] = {**DEFAULT_PARAMS, **(params or {})}
        self.airframe = airframe_from_params(self.params, airframe)
        #: GPS time at vehicle time 0 (None: set by the adapter when its clock starts)
        self.epoch_utc_s = None if epoch_utc_s is None else float(epoch_utc_s)
        self.compid = compid
        self.rng = np.random.default_rng(seed)
        self._home_alt = np.array([s.home.alt_m for s in self.specs])
        self._factors: dict[float, float] = {}
        self._geodetic: tuple[float, Any] | None = None
        self.faces = [_Face(s, VehicleMissionStore(s.sysid, compid)) for s in self.specs]
        self.index = {s.sysid: i for i, s in enumerate(self.specs)}
        self._mav = {s.sysid: apm.MAVLink(None, srcSystem=s.sysid, srcComponent=compid)
                     for s in self.specs}  # fmt: skip
        self._cm = self._compile()
        homes = [frame.point_to_plane(s.home.lat_deg, s.home.lon_deg) for s in self.specs]
        n = len(self.specs)
        radius = self.airframe.loiter_radius_m
        cruise = float(self.params.get("AIRSPEED_CRUISE", 22.0))
        self.state = vehicle.initial_state(
            n,
            east_m=[h[0] + radius for h in homes],
            north_m=[h[1] for h in homes],
            up_m=100.0,
            psi_rad=-math.pi / 2,
            tas_ms=cruise,
            item=0,
            mission=np.arange(n),
        )

    # ---- time -----------------------------------------------------------------------------------

    @property
    def t_s(self) -> float:
        return float(self.state.t_s)

    @property
    def dt_s(self) -> float:
        return self.airframe.dt_s

    def step(self) -> None:
        """Every vehicle one navigation tick later; silent transfers are asked again; a vehicle
        that moved on from an item reports it at once (MISSION_ITEM_REACHED, as ArduPlane's
        verify_command_callback does), not at the next MISSION_CURRENT."""
        before = self.state.item.copy()
        self.state = vehicle.step(
            self.state, self._cm, self.airframe, self.wind, self.rng, self._eas_to_tas
        )
        moved = np.flatnonzero(self.state.item > before)
        for i in moved:
            # ArduPlane completes the waypoint, then the DO items after it, in one update, and
            # holds one pending MISSION_ITEM_REACHED per channel: the last item before the new
            # nav item (here reported once the DO items ran: the new item is a nav item)
            now = int(self.state.item[i])
            if (
                now < self._cm.command.shape[1]
                and int(self._cm.command[i, now]) == CMD_DO_CHANGE_SPEED
            ):
                continue
            if self.faces[i].store.items and before[i] > 0:
                self.faces[i].replies.append(mavlink.MAVLink_mission_item_reached_message(
                    int(self.state.item[i]) - 1))  # fmt: skip
        for face in self.faces:
            face.replies += face.store.tick(self.t_s)

    def _eas_to_tas(self, eas_ms: Any, up_m: Any) -> Any:
        """ArduPlane's EAS to TAS at each vehicle's altitude (ISA, to 0.5 m of altitude)."""
        alt = self._home_alt[self.state.mission] + np.asarray(up_m)
        factor = np.array([self._factor(round(float(a) * 2.0) / 2.0) for a in np.ravel(alt)])
        return np.asarray(eas_ms, dtype=float) * factor.reshape(np.shape(alt))

    def _factor(self, alt_amsl_m: float) -> float:
        factor = self._factors.get(alt_amsl_m)
        if factor is None:
            factor = self._factors[alt_amsl_m] = eas_to_tas_factor(alt_amsl_m)
        return factor

    # ---- messages in ----------------------------------------------------------------------------

    def handle(self, sysid: int, msg: Any) -> list[Any]:
        """The replies of vehicle ``sysid`` to ``msg`` (already known to be addressed to it)."""
        i = self.index[sysid]
        face = self.faces[i]
        name = msg.get_type()
        if name.startswith("MISSION_") and name not in ("MISSION_SET_CURRENT", "MISSION_CURRENT"):
            replies, stored = face.store.handle(msg, self.t_s)
            if stored:
                self._mission_stored(i)
            return replies
        if name == "MISSION_SET_CURRENT":
            self._set_current(i, int(msg.seq))
            return [self._mission_current(i)]
        if name == "COMMAND_LONG":
            return self._command(i, msg)
        if name == "PARAM_REQUEST_READ":
            return self._param_read(i, msg)
        if name == "PARAM_REQUEST_LIST":
            names = sorted(self.params)
            return [self._param_value(i, n, k) for k, n in enumerate(names)]
        if name == "PARAM_SET":
            pid = _param_name(msg.param_id)
            if pid in self.params:
                self.params[pid] = float(msg.param_value)
                return [self._param_value(i, pid, sorted(self.params).index(pid))]
        return []

    def _command(self, i: int, msg: Any) -> list[Any]:
        command = int(msg.command)
        result = mavlink.MAV_RESULT_UNSUPPORTED
        extra: list[Any] = []
        if command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = self._set_current(i, int(msg.param1))
            result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
            extra = [self._mission_current(i)] if ok else []
        elif command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            result = self._change_speed(i, float(msg.param1), float(msg.param2))
        elif command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            reply = self._message(i, int(msg.param1))
            result = mavlink.MAV_RESULT_ACCEPTED if reply is not None else mavlink.MAV_RESULT_DENIED
            extra = [] if reply is None else [reply]
        elif command == mavlink.MAV_CMD_GET_HOME_POSITION:
            extra, result = [self._home(i)], mavlink.MAV_RESULT_ACCEPTED
        elif command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = mavlink.MAV_RESULT_ACCEPTED
        ack = mavlink.MAVLink_command_ack_message(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        # ArduPilot sends the requested message before the ACK
        return [*extra, ack]

    def _set_current(self, i: int, seq: int) -> bool:
        items = self.faces[i].store.items
        if not 0 <= seq < len(items):
            return False
        target = np.full(self.state.runs, -1, dtype=np.int64)
        target[i] = seq
        self.state = vehicle.set_current(self.state, self._cm, target)
        return True

    def _change_speed(self, i: int, speed_type: float, eas_ms: float) -> int:
        if round(speed_type) != SPEED_TYPE_AIRSPEED:
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        lo, hi = self.airframe.airspeed_min_ms, self.airframe.airspeed_max_ms
        if not lo <= eas_ms <= hi:
            return int(mavlink.MAV_RESULT_FAILED)  # ArduPlane: outside the range, ignored
        cmd = np.full(self.state.runs, np.nan)
        tas = float(self._eas_to_tas(np.full(self.state.runs, eas_ms), self.state.up_m)[i])
        # checked in EAS above, as ArduPlane does; the simulated vehicle's own check is on TAS
        cmd[i] = min(tas, hi)
        self.state = vehicle.command_airspeed(self.state, self.airframe, cmd)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _param_read(self, i: int, msg: Any) -> list[Any]:
        names = sorted(self.params)
        index = int(msg.param_index)
        name = (
            _param_name(msg.param_id) if index < 0 else (names[index] if index < len(names) else "")
        )
        if name not in self.params:
            return []  # ArduPilot does not answer a name it does not have
        return [self._param_value(i, name, names.index(name))]

    def _param_value(self, i: int, name: str, index: int) -> Any:
        kind = (
            mavlink.MAV_PARAM_TYPE_INT16
            if name in INTEGER_PARAMS
            else mavlink.MAV_PARAM_TYPE_REAL32
        )
        return mavlink.MAVLink_param_value_message(
            name.encode(), float(self.params[name]), kind, len(self.params), index
        )

    # ---- missions -------------------------------------------------------------------------------

    def _compile(self) -> CompiledMissions:
        missions = [list(f.store.items) for f in self.faces]
        return compile_missions(
            missions, self.frame, home_alt_m=[f.spec.home.alt_m for f in self.faces]
        )

    def _mission_stored(self, i: int) -> None:
        self._cm = self._compile()
        self.state = replace(self.state, item=np.minimum(self.state.item, self._cm.item_count))
        face = self.faces[i]
        if not face.placed:
            face.placed = self._place_on_hold(i)

    def _place_on_hold(self, i: int) -> bool:
        """Put vehicle ``i`` airborne on its mission's hold circle (see the module doc)."""
        items = self.faces[i].store.items
        found = hold_and_release(items)
        if found is None:
            return False
        hold = found[0]
        cm = self._cm
        ce, cn, up = cm.east_m[i, hold], cm.north_m[i, hold], cm.up_m[i, hold]
        p3 = float(cm.param3[i, hold])
        radius = abs(p3) if p3 != 0 else self.airframe.loiter_radius_m
        clockwise = p3 >= 0
        bearing = math.radians(self.faces[i].spec.hold_phase_deg)
        e, n = ce + radius * math.sin(bearing), cn + radius * math.cos(bearing)
        radial = math.atan2(n - cn, e - ce)  # ENU angle of the radius
        psi = radial - math.pi / 2 if clockwise else radial + math.pi / 2
        tas = float(self.params.get("AIRSPEED_CRUISE", 22.0))
        for it in items[:hold]:
            if it.command == CMD_DO_CHANGE_SPEED and round(it.param1) == SPEED_TYPE_AIRSPEED:
                if it.param2 > 0:
                    tas = float(eas_to_tas(it.param2, self.specs[i].home.alt_m + up))
        values = {
            "east_m": e, "north_m": n, "up_m": up, "psi_rad": psi, "tas_ms": tas,
            "demand_ms": tas, "ramp_ms": tas,
            "roll_rad": 0.0, "item": hold,
            "prev_e_m": e, "prev_n_m": n, "leg_up_m": up, "last_nu": 0.0,
        }  # fmt: skip
        self.state = _set_run(self.state, i, values)
        return True

    # ---- messages out ---------------------------------------------------------------------------

    def due(self) -> dict[int, list[Any]]:
        """Per system id, the messages to send now: replies to silent transfers, due streams."""
        out: dict[int, list[Any]] = {}
        t = self.t_s
        for i, face in enumerate(self.faces):
            msgs, face.replies = face.replies, []
            if t + 1e-9 >= face.next_fast_s:
                face.next_fast_s = t + FAST_PERIOD_S
                msgs += [self._global_position(i), self._vfr_hud(i)]
            if t + 1e-9 >= face.next_slow_s:
                face.next_slow_s = t + SLOW_PERIOD_S
                msgs += [self.heartbeat(), self._system_time(),
                         self._mission_current(i), self._wind(i)]  # fmt: skip
            if msgs:
                out[face.spec.sysid] = msgs
        return out

    def pack(self, sysid: int, msg: Any) -> bytes:
        """``msg`` as bytes from vehicle ``sysid`` (its own sequence numbers)."""
        data: bytes = msg.pack(self._mav[sysid])
        return data

    def _message(self, i: int, message_id: int) -> Any | None:
        makers = {
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._home,
            mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: lambda _i: self._system_time(),
            mavlink.MAVLINK_MSG_ID_VFR_HUD: self._vfr_hud,
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: lambda _i: self.heartbeat(),
            apm.MAVLINK_MSG_ID_WIND: self._wind,  # ArduPilot answers it (GCS_Common.cpp)
        }
        make = makers.get(message_id)
        return None if make is None else make(i)

    def heartbeat(self) -> Any:
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, _ARMED_AUTO,
            PLANE_MODE_AUTO, mavlink.MAV_STATE_ACTIVE, 3,
        )  # fmt: skip

    def _system_time(self) -> Any:
        t = self.t_s
        return mavlink.MAVLink_system_time_message(
            int(round(((self.epoch_utc_s or 0.0) + t) * 1e6)), int(t * 1000) & 0xFFFFFFFF
        )

    def _mission_current(self, i: int) -> Any:
        items = self.faces[i].store.items
        seq = int(self.state.item[i]) if items else 0
        return mavlink.MAVLink_mission_current_message(min(seq, max(len(items) - 1, 0)))

    def position(self, i: int) -> tuple[float, float, float]:
        """(lat, lon, altitude above home) of vehicle ``i`` (one conversion per tick)."""
        s = self.state
        if self._geodetic is None or self._geodetic[0] != s.t_s:
            lat, lon, _ = self.frame.to_geodetic(s.east_m, s.north_m, 0.0)
            self._geodetic = (s.t_s, (lat, lon))
        lat, lon = self._geodetic[1]
        return float(lat[i]), float(lon[i]), float(s.up_m[i])

    def _global_position(self, i: int) -> Any:
        lat, lon, up = self.position(i)
        ge, gn = self.state.ground_velocity
        hdg = (90.0 - math.degrees(float(self.state.psi_rad[i]))) % 360.0
        return mavlink.MAVLink_global_position_int_message(
            int(self.t_s * 1000) & 0xFFFFFFFF, int(round(lat * 1e7)), int(round(lon * 1e7)),
            int(round((self.specs[i].home.alt_m + up) * 1000)), int(round(up * 1000)),
            int(round(float(gn[i]) * 100)), int(round(float(ge[i]) * 100)), 0,
            int(round(hdg * 100)) % 36000,
        )  # fmt: skip

    def _vfr_hud(self, i: int) -> Any:
        s = self.state
        ge, gn = s.ground_velocity
        alt = self.specs[i].home.alt_m + float(s.up_m[i])
        eas = float(s.tas_ms[i]) / self._factor(round(alt * 2.0) / 2.0)
        track = (90.0 - math.degrees(math.atan2(float(gn[i]), float(ge[i])))) % 360.0
        return mavlink.MAVLink_vfr_hud_message(
            eas, float(math.hypot(ge[i], gn[i])), int(track), 50, alt, 0.0
        )

    def _wind(self, i: int) -> Any:
        we, wn = float(self.state.wind_e_ms[i]), float(self.state.wind_n_ms[i])
        # ArduPilot's WIND.direction: where the wind comes from, compass degrees
        from_deg = (math.degrees(math.atan2(-we, -wn))) % 360.0 if (we or wn) else 0.0
        return apm.MAVLink_wind_message(from_deg, math.hypot(we, wn), 0.0)

    def _home(self, i: int) -> Any:
        h = self.specs[i].home
        return mavlink.MAVLink_home_position_message(
            int(round(h.lat_deg * 1e7)), int(round(h.lon_deg * 1e7)), int(round(h.alt_m * 1000)),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        )  # fmt: skip


def _param_name(raw: Any) -> str:
    text = raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)
    return text.rstrip("\x00")


def _set_run(state: vehicle.VehicleState, i: int, values: Mapping[str, float]) -> Any:
    """``state`` with run ``i``'s fields set to ``values`` (the other runs untouched)."""
    changes: dict[str, Any] = {}
    for name, value in values.items():
        array = np.array(getattr(state, name), copy=True)
        array[i] = value
        changes[name] = array
    return replace(state, **changes)
