"""Can the fleet keep its relative timing in a wind? A prediction before the release (pure).

The shared schedule clock (:mod:`.fleet_clock`) keeps every vehicle where the plan puts it
relative to the others only while one clock rate suits them all. In a wind the plan did not
expect, a vehicle's airspeed range gives it a band of ground speeds along its path at each point
(the wind triangle below); where the bands divided by the planned speeds do not overlap no rate
does, the vehicles drift apart along their paths and the planned separation no longer holds:
in the simulated vehicle the 10-aircraft corridor in 10 m/s from 0 deg, not in the scenario,
brought two aircraft 9.8 m apart (R_safe 20 m; ArduPlane SITL: 6.9 m).

This flies the fleet's *progress* along the planned paths in a steady wind, step by step on the
same clock: each vehicle's ground speed along its path is what the keeper asks, ``r v_i(tau) +
k e_i`` (keep up with the reference moving at rate r, close the error e_i), clipped to the band
its airspeed range allows there, and the clock is :func:`.fleet_clock.update` fed as the keepers
feed it. The pairs are then taken *swept*: each vehicle anywhere on its path from where the
clock puts it (``s_i(tau)``) to twice its predicted drift from there (:data:`SWEEP_FACTOR`), and
every pair's closest approach over those stretches between A and the first of the two arrivals
is kept. Why swept: where two paths cross, the distance after a drift depends on the drift's
exact size, and this kinematic drift is smaller than the flown one (the closed-loop simulated
vehicle flew a crossing 13.3 m apart in 5 m/s from 180 and 8.5 m in 7 m/s from 200, where the
drift alone predicted 26.2 and 27.3 m; swept to twice the drift, 8.4 and 10.1 m). With no drift
the stretch is a point and this is the plan's own separation. Conservative by construction: it
refuses some winds the closed loop survives (tests/test_wind_guard.py). No speed response, no
guidance, no gusts: a kinematic bound on what the clock can hold, not a flight.

Wind triangle: with the air moving at ``w`` (m/s, east and north) and the path's unit tangent
``t``, an airspeed ``a`` gives the ground speed along the path ``g(a) = w.t + sqrt(a^2 - c^2)``,
``c = |w x t|`` the crosswind (:mod:`clotho_mission.geometry.wind`; below it no airspeed holds the
track: counted as ``w.t``). The lowest airspeed is the law's (``speed_law.floor_ms``: the range's,
raised to the wind speed plus its margin).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.control import fleet_clock
from clotho_mission.geometry.wind import components, ground_speed_ms

FloatArray = NDArray[np.float64]

#: path samples for the prediction, at most this far apart (m)
SAMPLE_STEP_M = 2.0
#: the pairs are swept over each vehicle's drift from the clock's place up to this many times
#: the predicted one (module docstring), at this many points
SWEEP_FACTOR = 2.0
SWEEP_POINTS = 9


@dataclass(frozen=True)
class KeptPrediction:
    """The predicted closest pair between A and B on the shared clock, and the clock's figures."""

    closest_m: float
    pair: tuple[str, str]
    t_s: float  # when (seconds since the fleet passed A)
    arrival_spread_s: float  # the predicted arrivals' spread (relative timing lost at B)
    rate_min: float
    rate_max: float
    infeasible_s: float  # how long no rate suited every vehicle


def predict(
    ids: Sequence[str],
    paths: Sequence[Any],
    trajectories: Sequence[Any],
    altitudes_m: Sequence[float],
    tas_range_ms: Sequence[tuple[float, float]],
    wind_en_ms: tuple[float, float],
    *,
    floor_margin_ms: float = 1.0,
    catch_up_per_s: float = 0.1,
    clock: fleet_clock.ClockParams | None = None,
    dt_s: float = 0.5,
    extra_s: float = 120.0,
) -> KeptPrediction:
    """Predict the fleet's relative timing in the steady wind ``wind_en_ms`` (the air's east,
    north velocity) on the shared clock: the module docstring. ``paths`` and ``trajectories``
    are the plan's (geometry.path.Path, timing.trajectory.Trajectory: speeds along the ground
    path), ``tas_range_ms`` each vehicle's airspeed range (true airspeed)."""
    params = clock or fleet_clock.ClockParams()
    n = len(ids)
    if n < 2:
        raise ValueError("wind check: a fleet needs at least two vehicles")
    we, wn = float(wind_en_ms[0]), float(wind_en_ms[1])
    wind = math.hypot(we, wn)
    tables = [_table(p) for p in paths]
    lengths = np.array([p.length_m for p in paths])
    arrival = np.array([float(tj.arrival_s) for tj in trajectories])
    lo = np.array([r[0] for r in tas_range_ms], dtype=float)
    hi = np.array([r[1] for r in tas_range_ms], dtype=float)
    floor = np.minimum(np.maximum(lo, wind + floor_margin_ms), hi) if wind > 0 else lo
    up = np.asarray(altitudes_m, dtype=float)
    s = np.zeros(n)
    done = np.full(n, np.nan)
    state = fleet_clock.ClockState.start()
    rates, infeasible = [1.0], 0.0
    best = (math.inf, (ids[0], ids[1]), 0.0)
    iu, ju = np.triu_indices(n, k=1)
    t = 0.0
    horizon = float(np.max(arrival)) + extra_s
    while np.any(np.isnan(done)) and t <= horizon:
        active = np.isnan(done)
        east, north, heading = (x[:, 0] for x in _at(tables, s[:, None]))
        along, _ = components(heading, (we, wn))
        tau = state.tau_s
        s_plan = np.array([float(tj.s_at(min(max(tau, 0.0), tj.arrival_s))) for tj in trajectories])
        v_plan = np.array([float(tj.v_at(min(max(tau, 0.0), tj.arrival_s))) for tj in trajectories])
        error = s_plan - s
        # where the crosswind exceeds the airspeed no track is held: counted as the along-wind
        g_lo, g_hi = (np.where(np.isfinite(g), g, along)
                      for g in (ground_speed_ms(a, heading, (we, wn)) for a in (floor, hi)))  # fmt: skip
        report = fleet_clock.update(
            params, state, t, error, v_plan, g_lo, g_hi, float(np.max(arrival)), active=active
        )
        state = report.state
        rates.append(state.rate)
        infeasible += 0.0 if report.feasible else dt_s
        # the pairs both still on their routes, each vehicle anywhere from where the clock puts
        # it to SWEEP_FACTOR x its predicted drift (SWEEP_POINTS along that stretch of its path)
        both = active[iu] & active[ju]
        if np.any(both):
            frac = np.linspace(0.0, SWEEP_FACTOR, SWEEP_POINTS)
            span = np.clip(s_plan, 0.0, lengths)[:, None] + (s - np.clip(s_plan, 0.0, lengths))[
                :, None
            ] * frac[None, :]
            pe, pn, _ = _at(tables, span)
            de = pe[iu][:, :, None] - pe[ju][:, None, :]
            dn = pn[iu][:, :, None] - pn[ju][:, None, :]
            d = np.min(np.hypot(np.hypot(de, dn), (up[iu] - up[ju])[:, None, None]), axis=(1, 2))
            d = np.where(both, d, np.inf)
            k = int(np.argmin(d))
            if d[k] < best[0]:
                best = (float(d[k]), (ids[iu[k]], ids[ju[k]]), t)
        g = np.clip(state.rate * v_plan + catch_up_per_s * error, g_lo, np.maximum(g_hi, g_lo))
        s_next = np.where(active, s + g * dt_s, s)
        crossed = active & (s_next >= lengths)
        frac = np.where(crossed, (lengths - s) / np.maximum(s_next - s, 1e-9), 0.0)
        done = np.where(crossed, t + frac * dt_s, done)
        s = np.minimum(s_next, lengths)
        t += dt_s
    late = np.where(np.isnan(done), horizon, done) - arrival
    return KeptPrediction(
        closest_m=best[0],
        pair=best[1],
        t_s=best[2],
        arrival_spread_s=float(np.ptp(late)),
        rate_min=float(min(rates)),
        rate_max=float(max(rates)),
        infeasible_s=infeasible,
    )


def _table(path: Any) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(s, east, north, unwrapped heading) of a path at most SAMPLE_STEP_M apart."""
    p = path.sample_spacing(SAMPLE_STEP_M)
    return p.s_m, p.east_m, p.north_m, np.unwrap(p.heading_rad)


def _at(
    tables: Sequence[tuple[FloatArray, FloatArray, FloatArray, FloatArray]], s: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(east, north, heading) of each vehicle at its row of arc lengths ``s`` (vehicles, k)."""
    east, north, heading = (np.empty(s.shape) for _ in range(3))
    for i, (ts, te, tn, th) in enumerate(tables):
        east[i] = np.interp(s[i], ts, te)
        north[i] = np.interp(s[i], ts, tn)
        heading[i] = np.interp(s[i], ts, th)
    return east, north, heading
