"""The ring a loiter is occupied in: its band round the radius the autopilot circles (pure).

ArduPlane does not circle the radius a mission commands: ``AP_L1_Control::loiter_radius``
scales it with the air's density (:mod:`clotho_mission.mission.loiter_radius`): with
NAVL1_LIM_BANK 0, its default, to ``radius x EAS2TAS^2``; with a bank limit set, to a radius
between the commanded one and that. A 320 m hold is circled at 324.6 m at 150 m AMSL (ISA),
352.6 m at 1000 m and 389.5 m at 2000 m, so a ring of ``radius +- band`` stops covering it at high
sites. The ring here runs from ``radius - band`` (a bank limit may keep the commanded radius) to
``radius x EAS2TAS^2 + band`` (the default), at the highest altitude the loiter is flown at, so it
holds whichever NAVL1_LIM_BANK the vehicle has. PX4's loiters are taken as commanded (its scaling,
if any, is not modelled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from clotho_mission.mission.airspeed import eas_to_tas_factor, temperature_offset_k
from clotho_mission.mission.loiter_radius import arduplane_loiter_radius_m
from clotho_mission.safety.footprint import Ring


@dataclass(frozen=True)
class LoiterScaling:
    """ArduPlane's density scaling of loiter radii at one site: home's altitude (m AMSL) and the
    air's offset from ISA (K), as the missions' airspeeds were converted."""

    home_amsl_m: float
    offset_k: float = 0.0

    @staticmethod
    def for_site(
        autopilot: str, home_amsl_m: float, temperature_c: float | None = None
    ) -> LoiterScaling | None:
        """The scaling an ``autopilot``'s loiters are flown with (None: as commanded, PX4)."""
        if autopilot != "ardupilot":
            return None
        return LoiterScaling(home_amsl_m, temperature_offset_k(temperature_c, home_amsl_m))

    def flown_radius_m(self, radius_m: float, up_m: float) -> float:
        """The radius (m) ArduPlane circles at ``up_m`` above home with NAVL1_LIM_BANK 0 (the
        largest it may circle: :mod:`clotho_mission.mission.loiter_radius`)."""
        k = eas_to_tas_factor(self.home_amsl_m + up_m, self.offset_k)
        return float(arduplane_loiter_radius_m(radius_m, k))


def flown_radius_m(radius_m: float, up_m: float, scaling: LoiterScaling | None) -> float:
    """The largest radius (m) a loiter commanded at ``radius_m`` is circled at ``up_m``."""
    r = abs(float(radius_m))
    return r if scaling is None else scaling.flown_radius_m(r, up_m)


def loiter_ring(
    east_m: float,
    north_m: float,
    radius_m: float,
    band_m: float,
    up_m: float,
    scaling: LoiterScaling | None = None,
) -> Ring:
    """The ring a loiter commanded at ``radius_m`` round a centre (ENU m) is flown in at up to
    ``up_m`` above home: ``band_m`` inside the commanded radius to ``band_m`` outside the
    scaled one (module docstring); a disc when the band reaches the centre."""
    r = abs(float(radius_m))
    outer = flown_radius_m(r, up_m, scaling) + band_m
    return Ring(float(east_m), float(north_m), max(r - band_m, 0.0), outer)


def flown_hold(
    hold: tuple[float, float, float, float], scaling: LoiterScaling | None
) -> tuple[float, float, float, float]:
    """A hold (east, north, up above home, signed radius) with the radius it is circled at, where
    its releases start (the run-in of :mod:`.occupancy`)."""
    e, n, up, r = hold
    return e, n, up, math.copysign(flown_radius_m(r, up, scaling), r)
