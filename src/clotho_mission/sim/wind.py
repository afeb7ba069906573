"""Wind for the simulation: constant per altitude band, plus optional seeded gusts.

The bands are the scenario's (:class:`clotho_mission.scenario.model.WindBand`): ``speed_ms``
*from* compass ``from_deg`` (as METAR and SIM_WIND_DIR say) below ``below_m`` (altitude above
home; an altitude at ``below_m`` belongs to the band above; above every band, the last one).
Gusts are a first-order Gauss-Markov process per run and axis (standard deviation
``gust_sigma_ms``, correlation time ``gust_tau_s``), drawn from a numpy Generator the caller
seeds, so a run replays bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.scenario.model import Wind as ScenarioWind
from clotho_mission.scenario.model import WindBand

__all__ = ["Wind", "WindBand"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Wind:
    """Bands sorted by ``below_m`` (the last may be unbounded); no band = still air."""

    bands: tuple[WindBand, ...] = ()
    gust_sigma_ms: float = 0.0
    gust_tau_s: float = 5.0

    @staticmethod
    def constant(speed_ms: float, from_deg: float) -> Wind:
        return Wind((WindBand(speed_ms, from_deg),))

    @staticmethod
    def from_scenario(
        wind: ScenarioWind, gust_sigma_ms: float = 0.0, gust_tau_s: float = 5.0
    ) -> Wind:
        """The scenario's ``wind:`` (its bands, the same convention), plus gusts."""
        return Wind(tuple(wind.bands), gust_sigma_ms, gust_tau_s)

    def mean_at(self, up_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(east, north) of the banded wind at altitudes ``up_m`` (m above home)."""
        up = np.asarray(up_m, dtype=float)
        east = np.zeros_like(up)
        north = np.zeros_like(up)
        done = np.zeros(up.shape, dtype=bool)
        for k, band in enumerate(self.bands):
            last = k == len(self.bands) - 1  # above every bounded band: the last one holds
            here = ~done if (band.below_m is None or last) else (~done & (up < band.below_m))
            we, wn = band.vector_ms
            east = np.where(here, we, east)
            north = np.where(here, wn, north)
            done |= here
        return east, north

    def gust_step(self, gust: FloatArray, dt_s: float, rng: np.random.Generator) -> FloatArray:
        """The gust state (runs, 2) after ``dt_s`` (exact discretisation of the process)."""
        if self.gust_sigma_ms <= 0:
            return gust
        phi = math.exp(-dt_s / self.gust_tau_s)
        noise = rng.standard_normal(gust.shape)
        return gust * phi + self.gust_sigma_ms * math.sqrt(1.0 - phi * phi) * noise
