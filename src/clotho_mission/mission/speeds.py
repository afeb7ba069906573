"""Commanded speeds: the planned speed profile as a few DO_CHANGE_SPEED steps (pure).

The autopilot holds one commanded airspeed per stretch of the route. A new stretch starts where
the planned speed v(s) has changed by more than ``speed_step`` within the current stretch
(max - min of v over the stretch), so v stays within ``speed_step`` of the commanded speed, or
where flying the stretch at one speed would put the aircraft more than ``max_lag`` (the mission's
``max_deviation``) ahead of or behind the plan: a slow drift within the speed band would
otherwise add up to metres of along-track error over a long stretch.
Each stretch's commanded speed is its *time-mean* planned speed, (s1 - s0) / (t(s1) - t(s0)), so
an aircraft flying the commanded speeds passes every stretch boundary at the planned time (up to
the short acceleration transients the as-commanded check measures).

Ramps are not micro-legs: a stretch lasts at least ``min_stretch_s`` (:data:`MIN_STRETCH_S` in
missions) even where the planned speed changes faster than ``speed_step`` in that time, so a
speed ramp becomes a few DO_CHANGE_SPEED steps the airframe's own rate limit (TECS) turns back
into a ramp, not one waypoint and one DO item every metre or two (which the autopilot cannot
sequence: :mod:`clotho_mission.mission.sequencing`). Within a ramp at acceleration a, a stretch of
duration tau lags the plan by at most a tau^2 / 8 (0.5 m for tau = 2 s at 1 m/s^2).

Where a change executes: a DO_CHANGE_SPEED between waypoints k and k+1 runs when waypoint k is
reached (ArduPilot and PX4 both execute the DO items that follow a NAV item as soon as that NAV
item completes, then start the next NAV item). So the DO item that sets a stretch's speed follows
a waypoint of its own: for ArduPlane the one the plan passes the airframe's response lead (its
delay plus its ramp's centroid) before the stretch starts, so that the flown speed, not the
command, changes there (:mod:`clotho_mission.mission.speed_lead`); for PX4 the stretch's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.errors import MissionError
from clotho_mission.mission.wind_speeds import WindTrack
from clotho_mission.scenario.model import Aircraft

FloatArray = NDArray[np.float64]

#: resolution of the planned profile when segmenting it (s)
PROFILE_STEP_S = 0.1
#: shortest commanded-speed stretch in a mission (s of flight; see the module docstring)
MIN_STRETCH_S = 2.0
#: a speed-change boundary moves to an existing waypoint this close to it (m) instead of adding one
SNAP_M = 30.0


@dataclass(frozen=True)
class SpeedSchedule:
    """Stretch boundaries ``s_m`` (first 0, last the path end) and one commanded speed per stretch."""

    s_m: FloatArray
    speed_ms: FloatArray


def profile(
    trajectory: Any, step_s: float = PROFILE_STEP_S
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(t, s, v) of a Trajectory-like value at most ``step_s`` apart (exact if it has ``state_at``)."""
    t_k = np.asarray(trajectory.t_s, dtype=float)
    n = max(2, int(np.ceil((t_k[-1] - t_k[0]) / step_s)) + 1)
    t = np.unique(np.concatenate([t_k, np.linspace(t_k[0], t_k[-1], n)]))
    if hasattr(trajectory, "state_at"):
        s, v, _ = trajectory.state_at(t)
        return t, np.asarray(s, float), np.asarray(v, float)
    s = np.interp(t, t_k, np.asarray(trajectory.s_m, dtype=float))
    v = np.interp(t, t_k, np.asarray(trajectory.v_ms, dtype=float))
    return t, s, v


def time_at(trajectory: Any, s_m: FloatArray) -> FloatArray:
    """When the trajectory passes arc lengths ``s_m`` (exact with ``time_at``, else interpolated)."""
    if hasattr(trajectory, "time_at"):
        return np.asarray(trajectory.time_at(s_m), dtype=float)
    return np.interp(s_m, np.asarray(trajectory.s_m, float), np.asarray(trajectory.t_s, float))


def _lag(t: FloatArray, s: FloatArray, i: int, j: int) -> float:
    """Largest along-track distance between the plan and flying [t_i, t_j] at its mean speed."""
    mean = (s[j] - s[i]) / (t[j] - t[i])
    return float(np.max(np.abs(s[i] + mean * (t[i : j + 1] - t[i]) - s[i : j + 1])))


def segment_profile(
    t: FloatArray,
    s: FloatArray,
    v: FloatArray,
    step_ms: float,
    max_lag_m: float = math.inf,
    min_stretch_s: float = 0.0,
) -> FloatArray:
    """Boundary sample indices of stretches within which the planned speed varies by at most
    ``step_ms`` (max - min, so it stays within ``step_ms`` of the stretch's mean) and flying the
    stretch's mean speed stays within ``max_lag_m`` ahead of or behind the plan, each lasting
    at least ``min_stretch_s`` (which wins over both; a short last stretch joins the one before).

    The speed condition only gets harder as a stretch grows, so it is found with one vectorised
    pass; the lag then shortens the stretch by bisection where it is exceeded.
    """
    bounds = [0]
    i = 0
    last = len(v) - 1
    while i < last:
        hi = np.maximum.accumulate(v[i:])
        lo = np.minimum.accumulate(v[i:])
        fails = np.nonzero(hi - lo > step_ms)[0]
        shortest = min(last, max(i + 1, int(np.searchsorted(t, t[i] + min_stretch_s))))
        j = last if len(fails) == 0 else i + max(1, int(fails[0]) - 1)
        j = max(j, shortest)
        if j > shortest and _lag(t, s, i, j) > max_lag_m:
            good, bad = shortest, j
            while bad - good > 1:
                mid = (good + bad) // 2
                if _lag(t, s, i, mid) <= max_lag_m:
                    good = mid
                else:
                    bad = mid
            j = good
        bounds.append(j)
        i = j
    if len(bounds) > 2 and t[bounds[-1]] - t[bounds[-2]] < min_stretch_s:
        del bounds[-2]
    return np.array(bounds, dtype=int)


def schedule(
    trajectory: Any,
    step_ms: float,
    max_lag_m: float = math.inf,
    min_stretch_s: float = 0.0,
    air: WindTrack | None = None,
) -> SpeedSchedule:
    """The commanded-speed stretches of a planned trajectory (see the module docstring).

    With ``air`` (a wind) the stretches are cut on the airspeed the plan needs at each sample
    (:mod:`clotho_mission.mission.wind_speeds`) and the lag is measured on the air distance
    integral of that airspeed; the boundaries stay ground arc lengths and the speeds are the
    time-mean needed airspeeds (:func:`stretch_speeds` solves the exact ones)."""
    t, s, v = profile(trajectory)
    if air is None:
        idx = segment_profile(t, s, v, step_ms, max_lag_m, min_stretch_s)
        s_b = s[idx]
        return SpeedSchedule(s_b, np.diff(s_b) / np.diff(t[idx]))
    va = air.airspeed_at(s, v)
    s_air = np.concatenate([[0.0], np.cumsum(0.5 * (va[1:] + va[:-1]) * np.diff(t))])
    idx = segment_profile(t, s_air, va, step_ms, max_lag_m, min_stretch_s)
    return SpeedSchedule(s[idx], np.diff(s_air[idx]) / np.diff(t[idx]))


def stretch_speeds(
    trajectory: Any,
    boundaries_s: FloatArray,
    air: WindTrack | None = None,
    aircraft: Aircraft | None = None,
    vehicle_id: str = "",
) -> FloatArray:
    """Time-mean planned speed between consecutive arc lengths ``boundaries_s`` (after the
    boundaries have been moved onto waypoints); with ``air``, the airspeed per stretch that
    flies it in its planned time in that wind (WindError outside ``aircraft``'s range)."""
    times = time_at(trajectory, boundaries_s)
    if air is not None:
        if aircraft is None:
            raise ValueError("stretch airspeeds in wind need the aircraft's airspeed range")
        sp = aircraft.speed
        return air.stretch_airspeeds(
            boundaries_s, np.diff(times), sp.min_ms, sp.max_ms, vehicle_id
        )
    return np.diff(boundaries_s) / np.diff(times)


def speed_at(trajectory: Any, s_m: FloatArray) -> FloatArray:
    """The planned speed where the trajectory passes arc lengths ``s_m``."""
    t = time_at(trajectory, np.asarray(s_m, dtype=float))
    if hasattr(trajectory, "v_at"):
        return np.asarray(trajectory.v_at(t), dtype=float)
    return np.interp(t, np.asarray(trajectory.t_s, float), np.asarray(trajectory.v_ms, float))


def snap_boundaries(
    boundaries: FloatArray,
    stations: FloatArray,
    length_m: float,
    trajectory: Any,
    step_ms: float,
    air: WindTrack | None = None,
) -> FloatArray:
    """Move interior speed boundaries onto existing waypoints within :data:`SNAP_M`, but only where
    the planned speed there (with ``air``: the needed airspeed) is within a quarter speed step of
    the one at the boundary: moving a boundary into a fast speed change would average it away."""
    if len(boundaries) == 0:
        return boundaries
    nearest = np.abs(stations[None, :] - boundaries[:, None]).argmin(axis=1)
    candidates = stations[nearest]
    v_b = speed_at(trajectory, boundaries)
    v_c = speed_at(trajectory, candidates)
    if air is not None:
        v_b, v_c = air.airspeed_at(boundaries, v_b), air.airspeed_at(candidates, v_c)
    ok = (np.abs(candidates - boundaries) <= SNAP_M) & (np.abs(v_c - v_b) <= 0.25 * step_ms)
    snapped = np.unique(np.where(ok, candidates, boundaries))
    return snapped[(snapped > 1e-6) & (snapped < length_m - 1e-6)]


def checked_speeds(
    vehicle_id: str, speeds: FloatArray, bounds_s: FloatArray, aircraft: Aircraft, decimals: int
) -> FloatArray:
    """Stretch speeds rounded to ``decimals``, refused (MissionError) outside the aircraft's range."""
    lo, hi = aircraft.speed.min_ms, aircraft.speed.max_ms
    out = np.round(speeds, decimals)
    for k, (raw, v) in enumerate(zip(speeds, out)):
        if not (lo - 1e-6 <= raw <= hi + 1e-6) or not math.isfinite(raw):
            raise MissionError(
                vehicle_id,
                f"the planned speed {raw:.2f} m/s on s = {bounds_s[k]:.0f}..{bounds_s[k + 1]:.0f} m is "
                f"outside the aircraft's airspeed range {lo:g}..{hi:g} m/s; ArduPlane would ignore "
                "such a DO_CHANGE_SPEED and PX4 clamp it, so no mission is written",
            )
        out[k] = min(max(float(v), lo), hi)
    return out


def changes_only(
    bounds_s: FloatArray, speeds: FloatArray, resolution_ms: float
) -> tuple[FloatArray, FloatArray]:
    """Stretches merged where the (rounded) speed does not change by ``resolution_ms``."""
    keep = np.concatenate([[True], np.abs(np.diff(speeds)) >= resolution_ms])
    return np.concatenate([bounds_s[:-1][keep], bounds_s[-1:]]), speeds[keep]
