"""One telemetry sample of a vehicle, as the time keeper takes it (a value; shared by the daemon and
``start --keep-time``, which fill it from MAVLink)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Telemetry:
    """One sample of what the vehicle reports, as received (None where it sent nothing).

    ``t_utc_s``: host UTC seconds at reception. Positions WGS84 degrees, altitude above home (m);
    velocities north/east m/s (GLOBAL_POSITION_INT); airspeed and ground speed m/s (VFR_HUD);
    wind speed m/s and the compass direction it blows FROM (WIND, where the autopilot sends it);
    ``mission_seq`` the current mission item (MISSION_CURRENT).
    """

    t_utc_s: float
    mission_seq: int | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_rel_m: float | None = None
    vn_ms: float | None = None
    ve_ms: float | None = None
    airspeed_ms: float | None = None
    groundspeed_ms: float | None = None
    wind_speed_ms: float | None = None
    wind_from_deg: float | None = None
