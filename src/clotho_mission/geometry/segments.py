"""Path primitives: straight lines, circular arcs and clothoids (paper eqs. 1-2), in closed form.

Every primitive is the curve with heading psi(s) = psi0 + kappa0 s + sigma s^2 / 2 for s in
[0, length]; a line has kappa0 = sigma = 0, an arc sigma = 0. Clothoid positions use the Fresnel
integrals (scipy.special.fresnel), so sampling is exact to machine precision and vectorised over s.
Angles are ENU math angles in radians (0 = east, counter-clockwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import fresnel

SegmentKind = Literal["line", "arc", "clothoid"]

#: below this |sigma| (1/m^2) or |kappa| (1/m) a clothoid or arc is evaluated as its limit
_TINY = 1e-15


@dataclass(frozen=True)
class Segment:
    """One primitive placed in the plane: start point, start heading, curvature law and length."""

    kind: SegmentKind
    east0: float
    north0: float
    heading0: float  # rad, ENU
    kappa0: float  # 1/m, curvature at s = 0 (positive turns left)
    sigma: float  # 1/m^2, dkappa/ds
    length_m: float

    @staticmethod
    def line(east0: float, north0: float, heading0: float, length_m: float) -> Segment:
        return Segment("line", east0, north0, heading0, 0.0, 0.0, length_m)

    @staticmethod
    def arc(east0: float, north0: float, heading0: float, kappa: float, length_m: float) -> Segment:
        return Segment("arc", east0, north0, heading0, kappa, 0.0, length_m)

    @staticmethod
    def clothoid(
        east0: float, north0: float, heading0: float, kappa0: float, sigma: float, length_m: float
    ) -> Segment:
        return Segment("clothoid", east0, north0, heading0, kappa0, sigma, length_m)

    # -- evaluation ---------------------------------------------------------------------------
    def heading_at(self, s: ArrayLike) -> NDArray[np.float64]:
        s = np.asarray(s, dtype=float)
        return self.heading0 + self.kappa0 * s + 0.5 * self.sigma * s * s

    def curvature_at(self, s: ArrayLike) -> NDArray[np.float64]:
        s = np.asarray(s, dtype=float)
        return self.kappa0 + self.sigma * s

    def position_at(self, s: ArrayLike) -> NDArray[np.float64]:
        """Positions (N, 2) east/north at local arc lengths ``s`` (clipped to [0, length])."""
        local = np.clip(np.asarray(s, dtype=float), 0.0, self.length_m)
        dx, dy = _displacement(self.heading0, self.kappa0, self.sigma, local)
        return np.stack([self.east0 + dx, self.north0 + dy], axis=-1)

    @property
    def end(self) -> tuple[float, float, float, float]:
        """(east, north, heading, curvature) at the end of the segment."""
        ((e, n),) = self.position_at(np.array([self.length_m]))
        return (
            float(e),
            float(n),
            float(self.heading_at(self.length_m)),
            float(self.curvature_at(self.length_m)),
        )

    @property
    def kappa1(self) -> float:
        return self.kappa0 + self.sigma * self.length_m

    def translated(self, d_east: float, d_north: float) -> Segment:
        return Segment(
            self.kind,
            self.east0 + d_east,
            self.north0 + d_north,
            self.heading0,
            self.kappa0,
            self.sigma,
            self.length_m,
        )

    def to_dict(self) -> dict[str, object]:
        """The segment as fleet_plan.json stores it (headings there in ENU radians and compass deg)."""
        return {
            "kind": self.kind,
            "length_m": self.length_m,
            "start_east_m": self.east0,
            "start_north_m": self.north0,
            "start_heading_rad": self.heading0,
            "kappa0_per_m": self.kappa0,
            "sigma_per_m2": self.sigma,
        }

    @staticmethod
    def from_dict(data: dict[str, object]) -> Segment:
        return Segment(
            str(data["kind"]),  # type: ignore[arg-type]
            float(data["start_east_m"]),  # type: ignore[arg-type]
            float(data["start_north_m"]),  # type: ignore[arg-type]
            float(data["start_heading_rad"]),  # type: ignore[arg-type]
            float(data["kappa0_per_m"]),  # type: ignore[arg-type]
            float(data["sigma_per_m2"]),  # type: ignore[arg-type]
            float(data["length_m"]),  # type: ignore[arg-type]
        )


def _displacement(
    heading0: float, kappa0: float, sigma: float, s: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closed-form integral of (cos psi, sin psi) ds from 0 to s (eqs. 1-2)."""
    if abs(sigma) < _TINY:
        if abs(kappa0) < _TINY:
            return s * math.cos(heading0), s * math.sin(heading0)
        h = heading0 + kappa0 * s
        return (np.sin(h) - math.sin(heading0)) / kappa0, (math.cos(heading0) - np.cos(h)) / kappa0
    # Complete the square: psi(s) = phi_c + (sigma/2) (s + kappa0/sigma)^2, then u = a (s + k0/sigma)
    # with a = sqrt(|sigma|/pi) turns the integrand into the Fresnel kernel exp(i pi u^2 / 2).
    sign = 1.0 if sigma > 0 else -1.0
    a = math.sqrt(abs(sigma) / math.pi)
    shift = kappa0 / sigma
    phi_c = heading0 - 0.5 * kappa0 * shift
    s_f0, c_f0 = fresnel(a * shift)
    s_f1, c_f1 = fresnel(a * (s + shift))
    dc = c_f1 - c_f0
    ds = sign * (s_f1 - s_f0)
    cos_c, sin_c = math.cos(phi_c), math.sin(phi_c)
    return (cos_c * dc - sin_c * ds) / a, (sin_c * dc + cos_c * ds) / a
