"""The airframe of a synthetic fleet: the scenario's Aircraft from a turn radius and a roll rate."""

from __future__ import annotations

import math

from clotho_mission.geometry.limits import bank_from_kappa, turn_limits
from clotho_mission.scenario.model import AccelLimits, Aircraft, SpeedLimits


def synthetic_aircraft(
    min_turn_radius_m: float, bank_rate_max_deg_s: float, speed: SpeedLimits, accel: AccelLimits
) -> Aircraft:
    """Turn limits at speed.max, where they are tightest (paper eqs. 3 and 4, per metre), by the
    geometry stage's own formulas, as the scenario loader derives them."""
    limits = turn_limits(
        speed_ms=speed.max_ms,
        bank_rate_max_deg_s=bank_rate_max_deg_s,
        min_turn_radius_m=min_turn_radius_m,
    )
    return Aircraft(
        kappa_max_per_m=limits.kappa_max,
        sigma_max_per_m2=limits.sigma_max,
        min_turn_radius_m=min_turn_radius_m,
        bank_max_deg=math.degrees(bank_from_kappa(limits.kappa_max, speed.max_ms)),
        bank_rate_max_deg_s=bank_rate_max_deg_s,
        speed=speed,
        accel=accel,
    )
