"""The error model of the robustness runs, and its per-run draws (pure, seeded).

Per run (one fleet flight), with ``z`` standard normals from :mod:`.noise`:

- **start-time error** of each vehicle: ``dt0 = start_sigma_s z``, clipped to 4 sigma; the
  vehicle passes its start point A ``dt0`` after the planned instant (positive = late). It is
  flying the run-in line into A on the start heading, in steady tracking of that line.
- **wind**, one air mass for the fleet: mean speed ``max(0, wind_mean_ms + wind_sigma_ms z)``
  blowing *from* ``wind_from_deg`` (compass) plus ``wind_dir_sigma_deg z``, or from a uniform
  direction when ``wind_from_deg`` is None; the scenario's own ``wind:`` is not used.
- **gusts**, per vehicle and axis: a first-order Gauss-Markov process (standard deviation
  ``gust_sigma_ms``, correlation time ``gust_tau_s``), updated every ``update_period_s`` by its
  exact discretisation and held in between.
- **airspeed tracking error**, per vehicle: a constant bias ``tas_sigma_ms z`` between the
  airspeed the autopilot measures and holds and the true one (sensor calibration, pitot
  position error, TECS' steady offset): the aircraft flies ``bias`` m/s faster through the air
  than it believes.
- **navigation error**, per vehicle: the true position is the autopilot's estimate (what it
  flies and what its telemetry reports) plus a Gauss-Markov offset (horizontal
  ``pos_sigma_m`` per axis, vertical ``pos_sigma_up_m``, correlation time ``pos_tau_s``: GNSS
  drift); separation is measured between true positions.

Every value is a function of the run's seed alone (see :mod:`.noise`), so run k of any batch is
run k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.robustness import noise

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# streams (see noise): one per purpose; per-vehicle streams add the vehicle's index
STREAM_START = 1_000
STREAM_TAS = 2_000
STREAM_WIND = 3
STREAM_WIND_DIR = 4
STREAM_GUST = 10_000
STREAM_NAV_H = 20_000
STREAM_NAV_UP = 30_000
CLIP_SIGMAS = 4.0


@dataclass(frozen=True)
class ErrorModel:
    """What a robustness run draws (SI units; see the module docstring for each term)."""

    start_sigma_s: float = 1.0
    wind_mean_ms: float = 0.0
    wind_sigma_ms: float = 1.0
    wind_from_deg: float | None = None  # None: a uniform direction per run
    wind_dir_sigma_deg: float = 20.0
    gust_sigma_ms: float = 1.0
    gust_tau_s: float = 5.0
    tas_sigma_ms: float = 0.3
    pos_sigma_m: float = 1.5
    pos_sigma_up_m: float = 2.0
    pos_tau_s: float = 30.0
    update_period_s: float = 0.5  # gusts and navigation error are updated this often

    def __post_init__(self) -> None:
        sigmas = (
            self.start_sigma_s, self.wind_sigma_ms, self.wind_dir_sigma_deg, self.gust_sigma_ms,
            self.tas_sigma_ms, self.pos_sigma_m, self.pos_sigma_up_m,
        )  # fmt: skip
        if any(not math.isfinite(s) or s < 0 for s in sigmas) or self.wind_mean_ms < 0:
            raise ValueError("error model: standard deviations and the mean wind must be >= 0")
        if self.gust_tau_s <= 0 or self.pos_tau_s <= 0 or self.update_period_s <= 0:
            raise ValueError("error model: correlation times and the update period must be > 0")

    @property
    def start_clip_s(self) -> float:
        return CLIP_SIGMAS * self.start_sigma_s

    def to_dict(self) -> dict[str, float | None]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True, eq=False)
class Draws:
    """The per-run constants of a batch: ``start_s``, ``tas_bias_ms`` (runs, vehicles);
    ``wind_e_ms``, ``wind_n_ms``, ``wind_speed_ms``, ``wind_from_deg`` (runs,)."""

    seeds: IntArray
    start_s: FloatArray
    tas_bias_ms: FloatArray
    wind_speed_ms: FloatArray
    wind_from_deg: FloatArray
    wind_e_ms: FloatArray
    wind_n_ms: FloatArray


def draw(model: ErrorModel, seeds: NDArray[np.integer], vehicles: int) -> Draws:
    """The per-run constants for ``seeds`` (one run each) of a fleet of ``vehicles``."""
    s = np.asarray(seeds, dtype=np.int64)
    col = s[:, None]
    v = np.arange(vehicles)[None, :]
    clip = model.start_clip_s
    start = np.clip(model.start_sigma_s * noise.normal(col, STREAM_START + v), -clip, clip)
    bias = model.tas_sigma_ms * noise.normal(col, STREAM_TAS + v)
    speed = np.maximum(0.0, model.wind_mean_ms + model.wind_sigma_ms * noise.normal(s, STREAM_WIND))
    if model.wind_from_deg is None:
        from_deg = 360.0 * noise.uniform(s, STREAM_WIND_DIR)
    else:
        z = noise.normal(s, STREAM_WIND_DIR)
        from_deg = (model.wind_from_deg + model.wind_dir_sigma_deg * z) % 360.0
    a = np.radians(from_deg)
    # blowing from compass a: the air moves towards a + 180 deg
    return Draws(s, start, bias, speed, from_deg, -speed * np.sin(a), -speed * np.cos(a))


def gauss_markov(
    model_sigma: float, tau_s: float, period_s: float, state: FloatArray, z: FloatArray
) -> FloatArray:
    """One exact step of a first-order Gauss-Markov process of standard deviation
    ``model_sigma`` over ``period_s``, driven by standard normals ``z``."""
    if model_sigma <= 0:
        return state
    phi = math.exp(-period_s / tau_s)
    return state * phi + model_sigma * math.sqrt(1.0 - phi * phi) * z


def initial_gauss_markov(sigma: float, z: FloatArray) -> FloatArray:
    """The stationary start of a Gauss-Markov process: ``sigma z``."""
    return sigma * z
