"""Wind for the simulation: constant per altitude band, plus optional seeded gusts.

A band blows ``speed_ms`` *from* compass ``from_deg`` (as METAR, SIM_WIND_DIR and the scenario's
``wind:`` say) below ``below_m`` (altitude above home; None = everything above the lower bands).
Gusts are a first-order Gauss-Markov process per run and axis (standard deviation
``gust_sigma_ms``, correlation time ``gust_tau_s``), drawn from a numpy Generator the caller
seeds, so a run replays bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class WindBand:
    speed_ms: float
    from_deg: float
    below_m: float | None = None

    @property
    def east_north_ms(self) -> tuple[float, float]:
        """The air's velocity (it blows towards from_deg + 180)."""
        a = math.radians(self.from_deg)
        return (-self.speed_ms * math.sin(a), -self.speed_ms * math.cos(a))


@dataclass(frozen=True)
class Wind:
    """Bands sorted by ``below_m`` (the last may be unbounded); no band = still air."""

    bands: tuple[WindBand, ...] = ()
    gust_sigma_ms: float = 0.0
    gust_tau_s: float = 5.0

    @staticmethod
    def constant(speed_ms: float, from_deg: float) -> Wind:
        return Wind((WindBand(speed_ms, from_deg),))

    def mean_at(self, up_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(east, north) of the banded wind at altitudes ``up_m`` (m above home)."""
        up = np.asarray(up_m, dtype=float)
        east = np.zeros_like(up)
        north = np.zeros_like(up)
        done = np.zeros(up.shape, dtype=bool)
        for band in self.bands:
            here = ~done if band.below_m is None else (~done & (up < band.below_m))
            we, wn = band.east_north_ms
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
