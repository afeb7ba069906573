"""The simulated aircraft's parameters and its airspeed response (pure, vectorised).

Airspeed: one model of an airframe's speed response serves the simulation and the as-commanded
check (:mod:`clotho_mission.mission.as_flown`): ``speed_response``, by default
:data:`clotho_mission.mission.autopilot_speed.ARDUPLANE`, ArduPlane's TECS demand-rate law from
the source (up at ``0.5 TECS_CLMB_MAX g / TAS``, down at TECS_SINK_MIN / TECS_SINK_MAX's rates)
flown with a lag per direction (0.5 s speeding up, 2.7 s slowing down: the delays that keep
the along-track distance of the closed TECS loop, :mod:`clotho_mission.mission.tecs_loop`, which
reaches SITL's measured speeds within 0.8 s; figures in /work/shared/reference/autopilot-sitl.md
and the modules named). A change of the autopilot's demand (a DO_CHANGE_SPEED item, or a
commanded airspeed once its link latency ``command_delay_s`` has passed) moves TECS's demand ramp
at once, towards the new demand at the rate limits of the present airspeed; the airspeed follows
the ramp as a first-order lag whose time constant is the delay of the direction it moves in.
Behind a ramp a first-order lag is that ramp delayed by its time constant, so a single change
loses the same distance as under the delay model (:mod:`clotho_mission.mission.as_flown`'s
queue, which the as-commanded check keeps for a mission's items, changes far apart). Where
changes alternate faster than the delays, as when a time keeper re-sends its command after each
of a mission's items, the two differ, and the lag is right: 0.5 s blips up every 2 s over a
commanded 12 m/s slow-down from 18, the TECS loop slows to 13.1 m/s in 18 s and this model to
13.3, where the delay model (each blip up, with its shorter delay, superseding the slow-down
still pending) sped up to 21.5 m/s (tests/test_sim_vehicle.py). Until 2026-12 the simulation
had constant rates (+1.2, -0.5 m/s^2), a 1.5 s lag and no delay: the two models passed B 1.1-1.5
s apart in 6-10 m/s winds.

Lateral: the L1 law (see :mod:`.guidance`) gives a lateral acceleration; the bank demand is
``atan(a / g)`` limited to ``roll_limit_deg``, the bank follows it as a first-order lag of
``roll_tau_s`` and the heading turns at ``g tan(phi) / TAS`` (a coordinated turn).

Defaults are ArduPlane's firmware defaults where they exist (NAVL1_PERIOD 17 s, NAVL1_DAMPING
0.75, ROLL_LIMIT_DEG 45, WP_RADIUS 90 m, WP_LOITER_RAD 60 m); SITL's plane.parm uses
NAVL1_PERIOD 15, ROLL_LIMIT_DEG 65, WP_RADIUS 50, WP_LOITER_RAD 80 (pass them for SITL). A loiter
is circled at ArduPlane's altitude-scaled radius (:mod:`clotho_mission.mission.loiter_radius`,
NAVL1_LIM_BANK 0: the commanded one times EAS2TAS^2) wherever the missions' speeds are EAS
(``eas_to_tas`` given to the step); with the identity conversion it is the commanded one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import G0 as G_MS2  # standard gravity, one definition
from clotho_mission.mission.autopilot_speed import ARDUPLANE, AutopilotSpeedModel
from clotho_mission.mission.speed_response import TecsSpeedLimits

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Airframe:
    """What the simulation needs of the aircraft and its autopilot's tuning (SI units)."""

    airspeed_min_ms: float = 10.0  # ARSPD_FBW_MIN / AIRSPEED_MIN: commands below are ignored
    airspeed_max_ms: float = 30.0  # ARSPD_FBW_MAX / AIRSPEED_MAX: commands above are ignored
    #: the airspeed response (rate limits at a TAS, delay per direction): the module docstring
    speed_response: AutopilotSpeedModel = ARDUPLANE
    command_delay_s: float = 0.3  # link latency: a commanded airspeed reaches the autopilot later
    l1_period_s: float = 17.0  # NAVL1_PERIOD
    l1_damping: float = 0.75  # NAVL1_DAMPING
    roll_limit_deg: float = 45.0  # ROLL_LIMIT_DEG
    roll_tau_s: float = 1.0  # bank lag behind the demand
    wp_radius_m: float = 90.0  # WP_RADIUS (acceptance when an item's param2 is 0)
    loiter_radius_m: float = 60.0  # WP_LOITER_RAD (loiters with radius 0, and RTL)
    #: NAVL1_LIM_BANK: how a loiter's radius grows with altitude (mission.loiter_radius)
    loiter_lim_bank_deg: float = 0.0
    climb_rate_ms: float = 5.0  # altitude changes at most this fast
    nav_rate_hz: float = 10.0  # the mission executor's rate: at most one item per tick
    #: the speed the aircraft moves through the air over the TAS its autopilot believes it flies
    #: (1: exact) is ``airspeed_scale * EAS2TAS ** eas2tas_exponent`` (EAS2TAS at its altitude,
    #: where the missions' speeds are EAS). ArduPlane SITL: exponent 1, measured (its holds in
    #: still air flew EAS x EAS2TAS^2 within 0.1 %, 2026-12-18): see
    #: clotho_mission.mavlink.sim_autopilot.SITL_EAS2TAS_EXPONENT
    airspeed_scale: float = 1.0
    eas2tas_exponent: float = 0.0

    def __post_init__(self) -> None:
        if not 0 < self.airspeed_min_ms <= self.airspeed_max_ms:
            raise ValueError("airframe: need 0 < airspeed_min_ms <= airspeed_max_ms")
        if self.speed_response.delay_up_s < 0 or self.speed_response.delay_down_s < 0:
            raise ValueError("airframe: the speed response's delays must not be negative")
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
    """(new TAS, new demand ramp) one step of ``dt_s`` later (module docstring): the ramp moves
    towards the autopilot's ``demand`` at TECS's rate limits at the present airspeed, and the
    airspeed follows the ramp with the lag of the direction it moves in."""
    response = frame.speed_response
    v = np.maximum(tas, 1.0)
    rate_up, rate_down = tecs_rates_ms2(response.limits, v)
    ramp = ramp + np.minimum(np.maximum(demand - ramp, -rate_down * dt_s), rate_up * dt_s)
    tau = np.where(ramp > tas, response.delay_up_s, response.delay_down_s)
    alpha = np.where(tau > 0, 1.0 - np.exp(-dt_s / np.maximum(tau, 1e-9)), 1.0)
    return tas + (ramp - tas) * alpha, ramp


def tecs_rates_ms2(limits: TecsSpeedLimits, tas: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(up, down) rate limits at each TAS: :meth:`TecsSpeedLimits.accel_up_ms2` and
    :meth:`~TecsSpeedLimits.accel_down_ms2` over an array (the same arithmetic)."""
    up = 0.5 * limits.clmb_max_ms * G_MS2 / tas
    cruise, top = limits.airspeed_cruise_ms, limits.airspeed_max_ms
    at_cruise = 0.9 * limits.sink_min_ms * G_MS2 / cruise
    at_top = 0.9 * limits.sink_max_ms * G_MS2 / top
    x = np.minimum(np.maximum((tas - cruise) / (top - cruise), 0.0), 1.0)
    return up, at_cruise + x * (at_top - at_cruise)


def roll_step(frame: Airframe, roll: FloatArray, lat_acc: FloatArray, dt_s: float) -> FloatArray:
    """The bank angle (rad, + = right) after ``dt_s``: demand ``atan(a/g)`` within the limit."""
    limit = math.radians(frame.roll_limit_deg)
    demand = np.minimum(np.maximum(np.arctan(lat_acc / G_MS2), -limit), limit)
    alpha = 1.0 - math.exp(-dt_s / frame.roll_tau_s) if frame.roll_tau_s > 0 else 1.0
    return roll + (demand - roll) * alpha
