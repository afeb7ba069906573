"""The simulated aircraft's parameters and its airspeed response (pure, vectorised).

Airspeed: a commanded true airspeed takes effect after ``command_delay_s`` (link and autopilot
latency); the autopilot's internal demand then ramps towards it no faster than
``accel_up_ms2`` / ``accel_down_ms2`` (ArduPlane's TECS limits the rate of its speed demand to
0.5 g TECS_CLMB_MAX / TAS up and 0.5 g TECS_SINK_MIN / TAS down: with the defaults, 5 and 2 m/s,
about +1.2 and -0.5 m/s^2 near 20 m/s; here they are constants, the values at the cruise speed;
:mod:`clotho_mission.mission.autopilot_speed` has the 1/TAS law from the source),
and the airspeed follows the ramped demand as a first-order lag of ``speed_tau_s``.

Lateral: the L1 law (see :mod:`.guidance`) gives a lateral acceleration; the bank demand is
``atan(a / g)`` limited to ``roll_limit_deg``, the bank follows it as a first-order lag of
``roll_tau_s`` and the heading turns at ``g tan(phi) / TAS`` (a coordinated turn).

Defaults are ArduPlane's firmware defaults where they exist (NAVL1_PERIOD 17 s, NAVL1_DAMPING
0.75, ROLL_LIMIT_DEG 45, WP_RADIUS 90 m, WP_LOITER_RAD 60 m); SITL's plane.parm uses
NAVL1_PERIOD 15, ROLL_LIMIT_DEG 65, WP_RADIUS 50, WP_LOITER_RAD 80 (pass them for SITL).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import G0 as G_MS2  # standard gravity, one definition

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Airframe:
    """What the simulation needs of the aircraft and its autopilot's tuning (SI units)."""

    airspeed_min_ms: float = 10.0  # ARSPD_FBW_MIN / AIRSPEED_MIN: commands below are ignored
    airspeed_max_ms: float = 30.0  # ARSPD_FBW_MAX / AIRSPEED_MAX: commands above are ignored
    accel_up_ms2: float = 1.2  # TECS demand ramp, speeding up
    accel_down_ms2: float = 0.5  # TECS demand ramp, slowing down (a magnitude)
    speed_tau_s: float = 1.5  # airspeed lag behind the ramped demand
    command_delay_s: float = 0.3  # a commanded airspeed takes effect this much later
    l1_period_s: float = 17.0  # NAVL1_PERIOD
    l1_damping: float = 0.75  # NAVL1_DAMPING
    roll_limit_deg: float = 45.0  # ROLL_LIMIT_DEG
    roll_tau_s: float = 1.0  # bank lag behind the demand
    wp_radius_m: float = 90.0  # WP_RADIUS (acceptance when an item's param2 is 0)
    loiter_radius_m: float = 60.0  # WP_LOITER_RAD (loiters with radius 0, and RTL)
    climb_rate_ms: float = 5.0  # altitude changes at most this fast
    nav_rate_hz: float = 10.0  # the mission executor's rate: at most one item per tick
    #: the speed the aircraft moves through the air over the TAS its autopilot believes it flies
    #: (1: exact). ArduPlane SITL flies ~0.7 % fast for its own airspeed (cause not found): see
    #: clotho_mission.mavlink.sim_autopilot.SITL_AIRSPEED_SCALE
    airspeed_scale: float = 1.0

    def __post_init__(self) -> None:
        if not 0 < self.airspeed_min_ms <= self.airspeed_max_ms:
            raise ValueError("airframe: need 0 < airspeed_min_ms <= airspeed_max_ms")
        if self.accel_up_ms2 <= 0 or self.accel_down_ms2 <= 0:
            raise ValueError("airframe: the airspeed ramp rates must be positive")
        if not 0 < self.roll_limit_deg < 90:
            raise ValueError("airframe: roll_limit_deg must be in (0, 90)")

    @property
    def dt_s(self) -> float:
        """The step of the simulation: one navigation tick."""
        return 1.0 / self.nav_rate_hz

    def steady_turn_radius_m(self, tas_ms: float, bank_deg: float | None = None) -> float:
        """Radius of a coordinated turn in still air, ``v^2 / (g tan(phi))``."""
        phi = math.radians(self.roll_limit_deg if bank_deg is None else bank_deg)
        return tas_ms * tas_ms / (G_MS2 * math.tan(phi))


def airspeed_step(
    frame: Airframe, tas: FloatArray, ramp: FloatArray, demand: FloatArray, dt_s: float
) -> tuple[FloatArray, FloatArray]:
    """(new TAS, new ramped demand) after ``dt_s``: the ramp moves towards ``demand`` within the
    rate limits, the TAS follows the ramp as an exact first-order lag over the step."""
    step = np.minimum(
        np.maximum(demand - ramp, -frame.accel_down_ms2 * dt_s), frame.accel_up_ms2 * dt_s
    )
    ramp = ramp + step
    alpha = 1.0 - math.exp(-dt_s / frame.speed_tau_s) if frame.speed_tau_s > 0 else 1.0
    return tas + (ramp - tas) * alpha, ramp


def roll_step(frame: Airframe, roll: FloatArray, lat_acc: FloatArray, dt_s: float) -> FloatArray:
    """The bank angle (rad, + = right) after ``dt_s``: demand ``atan(a/g)`` within the limit."""
    limit = math.radians(frame.roll_limit_deg)
    demand = np.minimum(np.maximum(np.arctan(lat_acc / G_MS2), -limit), limit)
    alpha = 1.0 - math.exp(-dt_s / frame.roll_tau_s) if frame.roll_tau_s > 0 else 1.0
    return roll + (demand - roll) * alpha
