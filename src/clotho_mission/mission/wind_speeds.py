"""Airspeed commands for a ground-time schedule in a known wind (pure).

In wind the planned trajectory is in ground time: v(s) is the ground speed along the path. The
aircraft is commanded an airspeed, and what it makes good depends on the track heading chi(s)
(:mod:`clotho_mission.geometry.wind`). :class:`WindTrack` turns the plan into airspeeds:

* the airspeed the plan needs at every sample, V_a(s) = |v(s) t(chi(s)) - w| (the wind triangle
  with its crab angle): the commanded-speed stretches (:mod:`clotho_mission.mission.speeds`) are
  cut where *this* varies by more than the speed step, so across a turn through the wind the
  command steps with the heading;
* each stretch's command is the one airspeed that flies the stretch in its planned duration,
  sum ds / V_g(V_a, chi(s)) = t(s1) - t(s0) (bisection, all stretches at once), so an aircraft
  flying the commands passes every stretch boundary on schedule, as the time-mean speed does in
  still air. No airspeed in range can do it on a stretch: :class:`~clotho_mission.errors.WindError`
  naming the vehicle, the stretch, the wind and the airspeed needed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.errors import WindError
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.wind import WindEN, airspeed_for_ms, ground_speed_ms
from clotho_mission.timing.ground_speed import describe_wind

FloatArray = NDArray[np.float64]

#: stretches are integrated on samples at most this far apart (m)
STEP_M = 2.0
#: bisection steps for the stretch airspeeds (the bracket shrinks 2^-50)
BISECTIONS = 50


@dataclass(frozen=True, eq=False)
class WindTrack:
    """A path in a steady wind (east, north m/s): what airspeed gives what ground speed."""

    path: Path
    wind_en_ms: WindEN

    def heading_at(self, s_m: Any) -> FloatArray:
        return self.path.sample(np.asarray(s_m, dtype=float)).heading_rad

    def airspeed_at(self, s_m: Any, ground_speed_ms: Any) -> FloatArray:
        """The true airspeed that flies ``ground_speed_ms`` where the path is at ``s_m``."""
        return airspeed_for_ms(ground_speed_ms, self.heading_at(s_m), self.wind_en_ms)

    def stretch_airspeeds(
        self, bounds_s: FloatArray, planned_s: FloatArray, tas_min_ms: float, tas_max_ms: float,
        vehicle_id: str = "",
    ) -> FloatArray:  # fmt: skip
        """The constant airspeed per stretch [bounds_s[k], bounds_s[k+1]] that flies it in its
        planned duration ``planned_s[k]`` (module docstring); WindError where none in
        [tas_min, tas_max] does."""
        bounds = np.asarray(bounds_s, dtype=float)
        cuts = [bounds[-1:]]
        for a, b in zip(bounds[:-1], bounds[1:]):
            n = max(1, int(np.ceil((b - a) / STEP_M)))
            cuts.insert(-1, np.linspace(a, b, n + 1)[:-1])
        s = np.concatenate(cuts)
        mid = 0.5 * (s[1:] + s[:-1])
        chi_mid = self.heading_at(mid)
        ds = np.diff(s)
        which = np.clip(np.searchsorted(bounds, mid, side="right") - 1, 0, len(bounds) - 2)
        planned = np.asarray(planned_s, dtype=float)

        def duration(va: FloatArray) -> FloatArray:
            vg = ground_speed_ms(va[which], chi_mid, self.wind_en_ms)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = np.where(np.isfinite(vg) & (vg > 0), 1.0 / vg, np.inf)
            return np.asarray(np.bincount(which, ds * inv, len(planned)), dtype=float)

        # the duration falls as the airspeed rises: bracket [slowest holdable, 3 x the top]
        lo = np.full(len(planned), 0.0)
        hi = np.full(len(planned), 3.0 * tas_max_ms)
        for _ in range(BISECTIONS):
            va = 0.5 * (lo + hi)
            too_slow = duration(va) > planned
            lo = np.where(too_slow, va, lo)
            hi = np.where(too_slow, hi, va)
        va = 0.5 * (lo + hi)
        bad = np.nonzero((va < tas_min_ms - 1e-6) | (va > tas_max_ms + 1e-6))[0]
        if len(bad):
            k = int(bad[0])
            raise WindError(
                vehicle_id,
                f"on its path at s = {bounds[k]:.0f}..{bounds[k + 1]:.0f} m the planned ground "
                f"speed {(bounds[k + 1] - bounds[k]) / planned[k]:.2f} m/s in the wind "
                f"{describe_wind(self.wind_en_ms)} needs {va[k]:.2f} m/s airspeed, outside its "
                f"airspeed range {tas_min_ms:g}..{tas_max_ms:g} m/s; no mission is written",
            )
        return np.asarray(va, dtype=float)

