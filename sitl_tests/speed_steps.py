"""Figures of one measured airspeed step: delay, rise, acceleration, overshoot, settling (pure).

A step is a speed signal ``v(t)`` (t in seconds since the command) that starts at ``v_from`` and
is commanded to ``v_to``. Definitions (all times since the command):

* ``first_response_s``: the first sample that has moved ``noise_ms`` from ``v_from`` towards
  ``v_to`` (the first response visible above the sensor's noise);
* ``t10_s`` / ``t90_s``: first crossing of 10 % / 90 % of the step; ``rise_s`` = t90 - t10;
* ``dead_time_s``: where the straight line through the 10 % and 90 % crossings leaves
  ``v_from`` (the delay of an equivalent ramp, comparable to a model's dead time);
* ``peak_accel_ms2``: the largest rate of change towards ``v_to``, from a least-squares slope over
  ``slope_window_s`` (signed: positive up, negative down);
* ``overshoot_ms``: the largest excursion beyond ``v_to`` after the 90 % crossing (0 if none);
* ``reach_s``: first time within ``band_ms`` of ``v_to``; ``settle_s``: from when on the signal
  stays within ``band_ms`` of ``v_to`` up to the end of the window.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepFigures:
    v_from_ms: float
    v_to_ms: float
    first_response_s: float
    t10_s: float
    t90_s: float
    rise_s: float
    dead_time_s: float
    peak_accel_ms2: float
    overshoot_ms: float
    reach_s: float
    settle_s: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _first(mask: np.ndarray, t: FloatArray) -> float:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else math.nan


def _crossing(t: FloatArray, progress: FloatArray, level: float) -> float:
    """First time ``progress`` (0 at v_from, 1 at v_to) reaches ``level``, interpolated."""
    idx = np.flatnonzero(progress >= level)
    if not idx.size:
        return math.nan
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    p0, p1 = progress[i - 1], progress[i]
    return float(t[i - 1] + (level - p0) / (p1 - p0) * (t[i] - t[i - 1]))


def slopes(t: FloatArray, v: FloatArray, window_s: float) -> FloatArray:
    """Least-squares slope of ``v`` over a centred window of ``window_s`` at every sample."""
    out = np.full(t.shape, np.nan)
    half = 0.5 * window_s + 1e-9  # a sample on the window's edge counts on both sides
    lo = np.searchsorted(t, t - half, side="left")
    hi = np.searchsorted(t, t + half, side="right")
    for k in range(len(t)):
        tt, vv = t[lo[k] : hi[k]], v[lo[k] : hi[k]]
        if tt.size >= 3 and tt[-1] - tt[0] >= 0.8 * window_s:
            dt = tt - tt.mean()
            out[k] = float(np.dot(dt, vv - vv.mean()) / np.dot(dt, dt))
    return out


def step_figures(
    t_s: ArrayLike,
    v_ms: ArrayLike,
    v_from_ms: float,
    v_to_ms: float,
    *,
    band_ms: float = 0.5,
    noise_ms: float = 0.3,
    slope_window_s: float = 1.0,
) -> StepFigures:
    """The figures of one step from samples ``t_s`` (sorted, since the command) and ``v_ms``."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(v_ms, dtype=float)
    after = t >= 0.0
    t, v = t[after], v[after]
    step = v_to_ms - v_from_ms
    if step == 0.0 or t.size < 2:
        raise ValueError("a step needs two different speeds and samples after the command")
    sign = 1.0 if step > 0 else -1.0
    progress = (v - v_from_ms) / step
    first = _first(sign * (v - v_from_ms) >= noise_ms, t)
    t10, t90 = _crossing(t, progress, 0.1), _crossing(t, progress, 0.9)
    dead = t10 - 0.1 * (t90 - t10) / 0.8 if not math.isnan(t90) else math.nan
    rate = slopes(t, v, slope_window_s)
    peak = float(sign * np.nanmax(sign * rate)) if np.any(np.isfinite(rate)) else math.nan
    beyond = t >= t90 if not math.isnan(t90) else np.zeros_like(t, dtype=bool)
    overshoot = float(max(0.0, np.max(sign * (v[beyond] - v_to_ms)))) if beyond.any() else 0.0
    inside = np.abs(v - v_to_ms) <= band_ms
    reach = _first(inside, t)
    outside = np.flatnonzero(~inside)
    if not inside[-1]:
        settle = math.nan
    elif outside.size == 0:
        settle = float(t[0])
    else:
        settle = float(t[outside[-1] + 1])
    return StepFigures(
        v_from_ms=v_from_ms,
        v_to_ms=v_to_ms,
        first_response_s=first,
        t10_s=t10,
        t90_s=t90,
        rise_s=t90 - t10,
        dead_time_s=dead,
        peak_accel_ms2=peak,
        overshoot_ms=overshoot,
        reach_s=reach,
        settle_s=settle,
    )
