"""Airspeed conventions: plans fly true airspeed, autopilots are commanded in their own (pure).

Plans, trajectories and the deconfliction speak *true* airspeed (TAS): in still air it is the
ground speed along the path. A DO_CHANGE_SPEED airspeed means something else to each autopilot:

* **ArduPlane: equivalent airspeed (EAS).** ``Plane::do_change_speed`` (ArduPlane/
  commands_logic.cpp) stores the mission's param2 as ``new_airspeed_cm``; that demand reaches TECS
  as ``EAS_dem_cm`` (``AP_TECS::update_pitch_throttle`` sets ``_EAS_dem``), and
  ``AP_TECS::_update_speed`` (libraries/AP_TECS/AP_TECS.cpp) converts it with
  ``_TAS_dem = _EAS_dem * EAS2TAS`` where ``EAS2TAS = _ahrs.get_EAS2TAS()`` (AP_Airspeed / AHRS:
  sqrt(rho0 / rho) of the air the aircraft is in). AIRSPEED_MIN/MAX and AIRSPEED_CRUISE are EAS
  too (``_TASmax = aparm.airspeed_max * EAS2TAS``).
* **PX4: calibrated airspeed (CAS).** The navigator passes param2 on as the cruising speed
  (src/modules/navigator/navigator_main.cpp ``set_cruising_speed``; mission_block.cpp issues the
  DO item as a vehicle_command); the fixed-wing position controller (src/modules/fw_pos_control/
  FixedwingPositionControl.cpp ``adapt_airspeed_setpoint``) treats it as a calibrated airspeed
  setpoint within FW_AIRSPD_MIN..MAX and TECS converts CAS to TAS with the air density. At our
  speeds (Mach < 0.1) CAS and EAS differ by less than 0.1 % (the compressibility correction
  grows with M^2), so both are commanded as EAS here.

EAS = TAS * sqrt(rho / rho0). The air is the ISA troposphere (ICAO Doc 7488): T = T0 - L h,
p = p0 (T_isa / T0)^(g0 / (R L)); a site temperature shifts T by a constant offset (ISA + dT,
the usual engineering form: the pressure keeps its standard profile, so rho = p / (R (T_isa + dT))).
Altitudes are taken as geopotential (the geometric difference is 0.05 % at 3000 m). At 1500 m AMSL
in ISA, rho / rho0 = 0.8638, so a 20 m/s TAS is commanded to ArduPlane as 18.59 m/s; sent as TAS it
would fly 7.6 % fast.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import G0 as G0_MS2  # standard gravity, one definition

FloatArray = NDArray[np.float64]

#: ISA tropospheric lapse rate (K/m), gravity (m/s^2), specific gas constant of air (J/(kg K))
LAPSE_K_PER_M = 0.0065
R_AIR = 287.05287
#: ISA sea-level temperature (K), pressure (Pa), density (kg/m^3: p0 / (R T0) = 1.2250)
T0_K = 288.15
P0_PA = 101325.0
RHO0_KGM3 = P0_PA / (R_AIR * T0_K)
#: the ISA troposphere's top (m); the model refuses altitudes outside -500 .. this
TROPOPAUSE_M = 11000.0
#: autopilots whose DO_CHANGE_SPEED airspeed is EAS (ArduPlane) or CAS ~ EAS (PX4)
AUTOPILOTS = ("ardupilot", "px4")


def _check_alt(alt_m: Any) -> FloatArray:
    alt = np.asarray(alt_m, dtype=float)
    if np.any(~np.isfinite(alt)) or np.any(alt < -500.0) or np.any(alt > TROPOPAUSE_M):
        raise ValueError(f"altitude {alt_m} m AMSL is outside the ISA troposphere (-500..11000 m)")
    return alt


def isa_temperature_k(alt_amsl_m: Any) -> Any:
    """ISA temperature (K) at ``alt_amsl_m``."""
    return T0_K - LAPSE_K_PER_M * _check_alt(alt_amsl_m)


def isa_pressure_pa(alt_amsl_m: Any) -> Any:
    """ISA static pressure (Pa) at ``alt_amsl_m``."""
    ratio = isa_temperature_k(alt_amsl_m) / T0_K
    return P0_PA * ratio ** (G0_MS2 / (R_AIR * LAPSE_K_PER_M))


def temperature_offset_k(temperature_c: float | None, at_alt_amsl_m: float) -> float:
    """dT of ISA + dT from a temperature measured at ``at_alt_amsl_m`` (0 when none is given)."""
    if temperature_c is None:
        return 0.0
    if not -90.0 <= temperature_c <= 60.0:
        raise ValueError(f"site temperature {temperature_c} degC is outside -90..60 degC")
    return float(temperature_c + 273.15 - isa_temperature_k(at_alt_amsl_m))


def density_kgm3(alt_amsl_m: Any, offset_k: float = 0.0) -> Any:
    """Air density (kg/m^3) at ``alt_amsl_m`` in ISA + ``offset_k``."""
    return isa_pressure_pa(alt_amsl_m) / (R_AIR * (isa_temperature_k(alt_amsl_m) + offset_k))


def density_ratio(alt_amsl_m: Any, offset_k: float = 0.0) -> Any:
    """sigma = rho / rho0 (rho0 = 1.2250 kg/m^3, ISA sea level)."""
    return density_kgm3(alt_amsl_m, offset_k) / RHO0_KGM3


def tas_to_eas(tas_ms: Any, alt_amsl_m: Any, offset_k: float = 0.0) -> Any:
    """Equivalent airspeed of a true airspeed: EAS = TAS sqrt(sigma)."""
    return np.asarray(tas_ms, dtype=float) * np.sqrt(density_ratio(alt_amsl_m, offset_k))


def eas_to_tas(eas_ms: Any, alt_amsl_m: Any, offset_k: float = 0.0) -> Any:
    """True airspeed of an equivalent airspeed: TAS = EAS / sqrt(sigma)."""
    return np.asarray(eas_ms, dtype=float) / np.sqrt(density_ratio(alt_amsl_m, offset_k))


def eas_to_tas_factor(alt_amsl_m: float, offset_k: float = 0.0) -> float:
    """TAS / EAS at ``alt_amsl_m`` (ArduPilot's EAS2TAS): 1 / sqrt(sigma)."""
    return float(1.0 / np.sqrt(density_ratio(alt_amsl_m, offset_k)))


def _offset(
    temperature_c: float | None, temperature_alt_amsl_m: float | None, alt: FloatArray
) -> float:
    at = float(np.min(alt)) if temperature_alt_amsl_m is None else temperature_alt_amsl_m
    return temperature_offset_k(temperature_c, at)


def _check_autopilot(autopilot: str) -> None:
    if autopilot not in AUTOPILOTS:
        raise ValueError(f"unknown autopilot {autopilot!r} (ardupilot or px4)")


def commanded_airspeed_ms(
    tas_ms: Any,
    autopilot: str,
    alt_amsl_m: Any,
    temperature_c: float | None = None,
    *,
    temperature_alt_amsl_m: float | None = None,
) -> Any:
    """The DO_CHANGE_SPEED airspeed that makes ``autopilot`` fly ``tas_ms`` true airspeed at
    ``alt_amsl_m`` (EAS for ArduPlane, CAS ~ EAS for PX4: see the module docstring).

    ``temperature_c`` is the air temperature measured at ``temperature_alt_amsl_m`` (default: the
    lowest of ``alt_amsl_m``, e.g. the site's elevation); None means ISA.
    """
    _check_autopilot(autopilot)
    alt = _check_alt(alt_amsl_m)
    out = tas_to_eas(tas_ms, alt, _offset(temperature_c, temperature_alt_amsl_m, alt))
    return float(out) if np.ndim(out) == 0 else out


def true_airspeed_ms(
    commanded_ms: Any,
    autopilot: str,
    alt_amsl_m: Any,
    temperature_c: float | None = None,
    *,
    temperature_alt_amsl_m: float | None = None,
) -> Any:
    """The true airspeed ``autopilot`` flies for a DO_CHANGE_SPEED airspeed ``commanded_ms`` at
    ``alt_amsl_m`` (the inverse of :func:`commanded_airspeed_ms`)."""
    _check_autopilot(autopilot)
    alt = _check_alt(alt_amsl_m)
    out = eas_to_tas(commanded_ms, alt, _offset(temperature_c, temperature_alt_amsl_m, alt))
    return float(out) if np.ndim(out) == 0 else out
