"""Aircraft turn limits: maximum curvature and clothoid sharpness (paper eqs. 3 and 4).

Eq. (3): kappa_max = g tan(phi_max) / v^2, a curvature in 1/m.
Eq. (4) as printed, g phi_dot_max sec^2(phi_max) / v^2, is a curvature rate per *second*. A clothoid's
sharpness is per metre of arc: dkappa/ds = (dkappa/dt) / v, so
sigma_max = g * phi_dot_max * sec^2(phi_max) / v^3 (1/m^2). We use the per-metre form throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: standard gravity (m/s^2)
G0 = 9.80665


@dataclass(frozen=True)
class TurnLimits:
    """The two geometric bounds a flyable path must respect."""

    kappa_max: float  # 1/m
    sigma_max: float  # 1/m^2

    def __post_init__(self) -> None:
        if not (self.kappa_max > 0 and math.isfinite(self.kappa_max)):
            raise ValueError(f"kappa_max must be positive and finite, got {self.kappa_max}")
        if not (self.sigma_max > 0 and math.isfinite(self.sigma_max)):
            raise ValueError(f"sigma_max must be positive and finite, got {self.sigma_max}")

    @property
    def min_turn_radius_m(self) -> float:
        return 1.0 / self.kappa_max

    @property
    def clothoid_length_m(self) -> float:
        """Arc length of a clothoid from zero to maximum curvature (half of Delta s_max)."""
        return self.kappa_max / self.sigma_max


def kappa_from_bank(bank_max_rad: float, speed_ms: float) -> float:
    """Eq. (3): maximum curvature of a coordinated turn at ``speed_ms`` and bank ``bank_max_rad``."""
    return G0 * math.tan(bank_max_rad) / speed_ms**2


def bank_from_kappa(kappa_max: float, speed_ms: float) -> float:
    """Inverse of eq. (3): the bank angle that flies curvature ``kappa_max`` at ``speed_ms``."""
    return math.atan(kappa_max * speed_ms**2 / G0)


def sigma_from_roll_rate(bank_max_rad: float, bank_rate_max_rad_s: float, speed_ms: float) -> float:
    """Eq. (4) in its per-metre form: sigma_max = g phi_dot sec^2(phi) / v^3."""
    return G0 * bank_rate_max_rad_s / (math.cos(bank_max_rad) ** 2 * speed_ms**3)


def turn_limits(
    *,
    speed_ms: float,
    bank_rate_max_deg_s: float,
    min_turn_radius_m: float | None = None,
    bank_max_deg: float | None = None,
) -> TurnLimits:
    """Turn limits from either a minimum turn radius or a maximum bank angle, at ``speed_ms``.

    Exactly one of ``min_turn_radius_m`` and ``bank_max_deg`` must be given. The bounds are
    evaluated at the fastest speed the aircraft may fly (the scenario's speed.max), where they are
    tightest.
    """
    if (min_turn_radius_m is None) == (bank_max_deg is None):
        raise ValueError("give exactly one of min_turn_radius_m and bank_max_deg")
    if min_turn_radius_m is not None:
        kappa = 1.0 / min_turn_radius_m
        bank = bank_from_kappa(kappa, speed_ms)
    else:
        assert bank_max_deg is not None
        bank = math.radians(bank_max_deg)
        kappa = kappa_from_bank(bank, speed_ms)
    sigma = sigma_from_roll_rate(bank, math.radians(bank_rate_max_deg_s), speed_ms)
    return TurnLimits(kappa_max=kappa, sigma_max=sigma)
