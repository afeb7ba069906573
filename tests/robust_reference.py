"""The robustness flight as first written (issue 12, session 3): every tick one
:func:`clotho_mission.sim.vehicle.step` of the shared simulated vehicle for all runs x vehicles,
no caching, no compaction of finished runs. The fast flight of
:func:`clotho_mission.robustness.flight.simulate` must give these numbers bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.control import speed_law, wind_feed
from clotho_mission.robustness import model as mdl
from clotho_mission.robustness import noise
from clotho_mission.robustness.fleet import FleetModel, Projection, feed_forward, schedule
from clotho_mission.robustness.flight import FINISH_GATE_M, RunResults, Track, _law_params
from clotho_mission.sim import vehicle
from clotho_mission.sim.fleet_flight import KeepTime
from clotho_mission.sim.wind import Wind

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class FeltWind(Wind):
    """The wind each element feels during one tick (no bands, no gust process of its own)."""

    east_ms: FloatArray = field(default_factory=lambda: np.zeros(0))
    north_ms: FloatArray = field(default_factory=lambda: np.zeros(0))

    def mean_at(self, up_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self.east_ms, self.north_ms


def _heading(fm: FleetModel, vehicle: IntArray, s_m: FloatArray) -> FloatArray:
    """The path's heading at ``s_m``: the polyline piece it falls on."""
    lo, hi = fm.track_lo[vehicle], fm.track_hi[vehicle]
    k = np.clip(np.searchsorted(fm.track_s, s_m + fm.track_offset[vehicle], side="right") - 1, lo, hi)
    return np.arctan2(fm.track_n[k + 1] - fm.track_n[k], fm.track_e[k + 1] - fm.track_e[k])


def _project(
    fm: FleetModel, vehicle: IntArray, east: FloatArray, north: FloatArray, s_prev: FloatArray
) -> Projection:
    """:func:`clotho_mission.control.progress.estimate` for elements of several vehicles at
    once: each position is projected onto its own vehicle's path near ``s_prev``."""
    off = fm.track_offset[vehicle]
    lo, hi = fm.track_lo[vehicle], fm.track_hi[vehicle]
    first = np.searchsorted(fm.track_s, s_prev + off - fm.back_m, side="right") - 1
    first = np.clip(first, lo, hi)
    last = np.clip(np.searchsorted(fm.track_s, s_prev + off + fm.ahead_m, side="left"), lo, hi)
    width = int(np.max(last - first)) + 1
    k = first[:, None] + np.arange(width)[None, :]
    inside = k <= last[:, None]
    k = np.minimum(k, hi[:, None])
    ax, ay = fm.track_e[k], fm.track_n[k]
    dx, dy = fm.track_e[k + 1] - ax, fm.track_n[k + 1] - ay
    length2 = np.maximum(dx * dx + dy * dy, 1e-12)
    ex, ny = east[:, None] - ax, north[:, None] - ay
    u = np.clip((ex * dx + ny * dy) / length2, 0.0, 1.0)
    rx, ry = ex - u * dx, ny - u * dy
    dist2 = np.where(inside, rx * rx + ry * ry, np.inf)
    best = np.argmin(dist2, axis=1)
    rows = np.arange(len(east))
    kb = k[rows, best]
    ub = u[rows, best]
    s = fm.track_s[kb] + ub * (fm.track_s[kb + 1] - fm.track_s[kb]) - off
    length = np.sqrt(length2[rows, best])
    return Projection(
        s_m=s,
        offset_m=np.sqrt(dist2[rows, best]),
        tangent_e=dx[rows, best] / length,
        tangent_n=dy[rows, best] / length,
    )


def simulate_reference(
    fm: FleetModel,
    em: mdl.ErrorModel,
    seeds: ArrayLike,
    keep: KeepTime | None = None,
    *,
    extra_s: float = 120.0,
    record: bool = False,
) -> RunResults:
    """Fly one run per seed (see the module docstring); ``record`` keeps the tracks."""
    if keep is not None and keep.shared_clock:
        raise ValueError("robustness: the fleet's shared clock is not simulated here")
    seeds_a = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
    runs, nv = len(seeds_a), fm.vehicles
    veh = np.tile(np.arange(nv, dtype=np.int64), runs)
    rseed = np.repeat(seeds_a, nv)
    d = mdl.draw(em, seeds_a, nv)
    af = fm.airframe
    dt = af.dt_s
    t0 = -math.ceil((em.start_clip_s + 1.0) / dt - 1e-9) * dt
    w_e, w_n = np.repeat(d.wind_e_ms, nv), np.repeat(d.wind_n_ms, nv)
    bias = d.tas_bias_ms.ravel()

    # steady tracking of the run-in line into A, crabbed into the wind
    psi_t = fm.start_psi_rad[veh]
    c, s = np.cos(psi_t), np.sin(psi_t)
    v0 = fm.start_tas_ms[veh]
    va = np.maximum(v0 + bias, 1.0)
    w_along, w_cross = w_e * c + w_n * s, -w_e * s + w_n * c
    crab = np.arcsin(np.clip(-w_cross / va, -0.99, 0.99))
    ground = np.maximum(va * np.cos(crab) + w_along, 1.0)
    back = ground * (d.start_s.ravel() - t0)
    e0 = fm.start_e_m[veh] - back * c
    n0 = fm.start_n_m[veh] - back * s
    state = vehicle.initial_state(
        runs * nv, east_m=e0, north_m=n0, up_m=fm.up_m[veh], psi_rad=psi_t + crab, tas_ms=v0,
        item=fm.start_item[veh], mission=veh, t_s=t0,
    )  # fmt: skip

    period = max(1, round(em.update_period_s / dt))
    upd = max(1, round((keep.update_period_s if keep is not None else 0.5) / dt))
    gz_e, gz_n = noise.normal_pair(rseed, mdl.STREAM_GUST + veh, 0)
    gust_e = mdl.initial_gauss_markov(em.gust_sigma_ms, gz_e)
    gust_n = mdl.initial_gauss_markov(em.gust_sigma_ms, gz_n)
    nz_e, nz_n = noise.normal_pair(rseed, mdl.STREAM_NAV_H + veh, 0)
    nav_e = mdl.initial_gauss_markov(em.pos_sigma_m, nz_e)
    nav_n = mdl.initial_gauss_markov(em.pos_sigma_m, nz_n)
    nav_u = mdl.initial_gauss_markov(
        em.pos_sigma_up_m, noise.normal(rseed, mdl.STREAM_NAV_UP + veh, 0)
    )
    state = replace(state, wind_e_ms=w_e + gust_e + bias * np.cos(state.psi_rad),
                    wind_n_ms=w_n + gust_n + bias * np.sin(state.psi_rad))  # fmt: skip

    law_p = _law_params(fm, keep) if keep is not None else None
    law = speed_law.SpeedLawState.initial(runs * nv)
    s_est = np.zeros(runs * nv)
    arrival = np.full(runs * nv, np.nan)
    finish_prev = np.full(runs * nv, -np.inf)
    sent = np.zeros(runs * nv, dtype=np.int64)
    last_item = state.item.copy()
    k_items = fm.missions.item_count
    length = fm.length_m[veh]
    end_e, end_n = fm.end_e_m[veh], fm.end_n_m[veh]
    end_c, end_s = np.cos(fm.end_psi_rad[veh]), np.sin(fm.end_psi_rad[veh])
    horizon = float(np.max(fm.planned_arrival_s)) + extra_s

    pi, pj = fm.pairs
    npairs = len(pi)
    pmin = np.full((runs, npairs), np.inf)
    pt = np.full((runs, npairs), np.nan)
    pe = np.full((runs, npairs), np.nan)
    pn = np.full((runs, npairs), np.nan)
    prev_rel: tuple[FloatArray, FloatArray, FloatArray] | None = None
    log: list[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]] = []

    i_step = 0
    while True:
        t = state.t_s
        if i_step % upd == 0:
            p = _project(fm, veh, state.east_m, state.north_m, s_est)
            s_est = p.s_m
            if law_p is not None:
                ge, gn = state.ground_velocity
                along = p.tangent_e * ge + p.tangent_n * gn
                wind_speed = np.hypot(w_e + gust_e, w_n + gust_n)
                s_ref, v_plan = schedule(fm, veh, t)
                v_ref = feed_forward(fm, veh, t, v_plan)
                before = fm.speed_items_before
                passed = (
                    before[veh, np.minimum(state.item, k_items)]
                    - before[veh, np.minimum(last_item, k_items)]
                ) > 0
                law = speed_law.forget_sent(law, passed)
                model_now = model_ahead = gain = None
                if keep is not None and keep.turn_lead_s is not None:
                    s_ahead = np.minimum(s_ref + v_ref * keep.turn_lead_s, fm.length_m[veh])
                    model_now, model_ahead, gain = wind_feed.deficits_at_headings_ms(
                        _heading(fm, veh, s_est), _heading(fm, veh, s_ahead), state.tas_ms,
                        v_ref, (w_e + gust_e, w_n + gust_n),
                    )  # fmt: skip
                out = speed_law.step(
                    law_p, law,
                    speed_law.Measurement(s_est, along, state.tas_ms, wind_speed, model_now),
                    speed_law.Reference(s_ref, v_ref, v_plan, model_ahead, gain), t,
                )  # fmt: skip
                send = np.where(np.isnan(arrival), out.send_ms, np.nan)
                law = out.state
                sent += np.isfinite(send)
                state = vehicle.command_airspeed(state, af, send)
                last_item = state.item.copy()

        # true positions and the closest approach of every pair since the last tick
        te, tn, tu = state.east_m + nav_e, state.north_m + nav_n, state.up_m + nav_u
        if record:
            log.append((t, te, tn, tu, state.tas_ms.copy()))
        e2, n2, u2 = te.reshape(runs, nv), tn.reshape(runs, nv), tu.reshape(runs, nv)
        rel = (e2[:, pi] - e2[:, pj], n2[:, pi] - n2[:, pj], u2[:, pi] - u2[:, pj])
        active = np.any(np.isnan(arrival).reshape(runs, nv), axis=1)[:, None]
        if prev_rel is None:
            frac = np.zeros((runs, npairs))
            dmin = np.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
        else:
            dd = [a - b for a, b in zip(rel, prev_rel, strict=True)]
            a2 = dd[0] ** 2 + dd[1] ** 2 + dd[2] ** 2
            dot = prev_rel[0] * dd[0] + prev_rel[1] * dd[1] + prev_rel[2] * dd[2]
            frac = np.clip(-dot / np.maximum(a2, 1e-12), 0.0, 1.0)
            dmin = np.sqrt(sum((b + frac * x) ** 2 for b, x in zip(prev_rel, dd, strict=True)))
        closer = active & (dmin < pmin)
        if np.any(closer):
            pmin = np.where(closer, dmin, pmin)
            t_at = (t - dt + frac * dt) if prev_rel is not None else np.full_like(frac, t)
            pt = np.where(closer, t_at, pt)
            pe = np.where(closer, 0.5 * (e2[:, pi] + e2[:, pj]), pe)
            pn = np.where(closer, 0.5 * (n2[:, pi] + n2[:, pj]), pn)
        prev_rel = rel

        # B's finish line (on the autopilot's own position, as the mission sequences it)
        f = (state.east_m - end_e) * end_c + (state.north_m - end_n) * end_s
        near_end = s_est > length - FINISH_GATE_M
        cross = np.isnan(arrival) & near_end & (f >= 0) & np.isfinite(finish_prev)
        before_f = np.where(np.isfinite(finish_prev), finish_prev, 0.0)
        frac_f = np.where(cross, -before_f / np.maximum(f - before_f, 1e-9), 0.0)
        arrival = np.where(cross, t - dt + np.clip(frac_f, 0, 1) * dt, arrival)
        finish_prev = np.where(near_end, f, -np.inf)
        if (not np.any(np.isnan(arrival))) or t > horizon:
            break

        # the errors' processes, then one tick
        i_step += 1
        if i_step % period == 0:
            k = i_step // period
            gz_e, gz_n = noise.normal_pair(rseed, mdl.STREAM_GUST + veh, k)
            gust_e = mdl.gauss_markov(
                em.gust_sigma_ms, em.gust_tau_s, em.update_period_s, gust_e, gz_e
            )  # noqa: E501
            gust_n = mdl.gauss_markov(
                em.gust_sigma_ms, em.gust_tau_s, em.update_period_s, gust_n, gz_n
            )  # noqa: E501
            nz_e, nz_n = noise.normal_pair(rseed, mdl.STREAM_NAV_H + veh, k)
            nz_u = noise.normal(rseed, mdl.STREAM_NAV_UP + veh, k)
            nav_e = mdl.gauss_markov(em.pos_sigma_m, em.pos_tau_s, em.update_period_s, nav_e, nz_e)
            nav_n = mdl.gauss_markov(em.pos_sigma_m, em.pos_tau_s, em.update_period_s, nav_n, nz_n)
            nav_u = mdl.gauss_markov(
                em.pos_sigma_up_m, em.pos_tau_s, em.update_period_s, nav_u, nz_u
            )  # noqa: E501
        felt = FeltWind(
            east_ms=w_e + gust_e + bias * np.cos(state.psi_rad),
            north_ms=w_n + gust_n + bias * np.sin(state.psi_rad),
        )
        state = vehicle.step(state, fm.missions, af, felt, None, fm.eas_to_tas)

    track = None
    if record:
        ts, es, ns, us, vs = zip(*log, strict=True)
        track = Track(
            np.asarray(ts), np.asarray(es), np.asarray(ns), np.asarray(us), np.asarray(vs)
        )
    return RunResults(
        seeds=seeds_a,
        draws=d,
        pair_min_m=pmin,
        pair_t_s=pt,
        pair_e_m=pe,
        pair_n_m=pn,
        arrival_error_s=(arrival - fm.planned_arrival_s[veh]).reshape(runs, nv),
        commands_sent=sent.reshape(runs, nv),
        track=track,
    )
