"""Many runs of a whole fleet flown at once in the simulated vehicle (pure, deterministic).

A batch of R runs of a V-vehicle plan is one vectorised vehicle state of R x V elements
(element ``r V + v`` is vehicle v of run r, flying mission v): every navigation tick is one
:func:`clotho_mission.sim.vehicle.step` for all of them, every update (``update_period_s``,
2 Hz as GLOBAL_POSITION_INT) one progress estimate and, with time-keeping, one
:func:`clotho_mission.control.speed_law.step` for all of them. Nothing loops in Python over
runs or vehicles per time step.

The flight starts at ``t0 = -(4 start_sigma_s + 1 s)`` (schedule time: t = 0 is the planned
instant at A), each vehicle on the straight run-in line into its A on the start heading, far
enough back to pass A at its drawn start error, crabbed into the wind and at its planned
start speed: the state after a release from the hold, shifted in time. It ends when every
vehicle of every run has crossed B's finish line, or ``extra_s`` after the last planned arrival.

The errors of :mod:`.model` enter as follows. The wind felt each tick is the run's mean wind
plus the vehicle's gust; the airspeed bias enters as air moving with the aircraft (the same
ground velocity as flying ``bias`` m/s faster, which the autopilot's airspeed reading does not
see); the navigation offset is added to the simulated positions (the autopilot's estimate) to
give the true positions, between which separation is measured. Closest approaches are taken on
the segment between consecutive ticks (linear relative motion), from ``t0`` until the run's
last vehicle arrives, in 3-D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.control import speed_law
from clotho_mission.robustness import model as mdl
from clotho_mission.robustness import noise
from clotho_mission.robustness.fleet import FleetModel, project, schedule
from clotho_mission.sim import vehicle
from clotho_mission.sim.fleet_flight import KeepTime
from clotho_mission.sim.wind import Wind

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

FINISH_GATE_M = 150.0  # B's finish line counts once the estimate is this close to the end


@dataclass(frozen=True, eq=False)
class FeltWind(Wind):
    """The wind each element feels during one tick (no bands, no gust process of its own)."""

    east_ms: FloatArray = field(default_factory=lambda: np.zeros(0))
    north_ms: FloatArray = field(default_factory=lambda: np.zeros(0))

    def mean_at(self, up_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self.east_ms, self.north_ms


@dataclass(frozen=True, eq=False)
class Track:
    """A recorded flight (for a replay): times (T,), true positions and TAS (T, runs x vehicles)."""

    t_s: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    up_m: FloatArray
    tas_ms: FloatArray


@dataclass(frozen=True, eq=False)
class RunResults:
    """Per run (rows in the order of ``seeds``): pairs in :attr:`FleetModel.pairs` order."""

    seeds: IntArray
    draws: mdl.Draws
    pair_min_m: FloatArray  # (R, P) closest 3-D approach of true positions
    pair_t_s: FloatArray  # (R, P) when
    pair_e_m: FloatArray  # (R, P) where (the pair's midpoint, ENU)
    pair_n_m: FloatArray
    arrival_error_s: FloatArray  # (R, V) flown minus planned arrival at B; NaN: did not arrive
    commands_sent: IntArray  # (R, V) airspeed commands of the time-keeping
    track: Track | None = None

    @property
    def runs(self) -> int:
        return len(self.seeds)

    @property
    def min_m(self) -> FloatArray:
        """(R,) the closest approach of any pair."""
        return np.asarray(np.min(self.pair_min_m, axis=1))

    @staticmethod
    def concatenate(parts: list[RunResults]) -> RunResults:
        """Batches joined in the given order (tracks are dropped)."""

        def join(values: list[NDArray[Any]]) -> NDArray[Any]:
            return np.concatenate(values)

        d = [p.draws for p in parts]
        draws = mdl.Draws(**{f: join([getattr(x, f) for x in d]) for f in mdl.Draws.__dataclass_fields__})  # noqa: E501
        return RunResults(
            seeds=join([p.seeds for p in parts]),
            draws=draws,
            pair_min_m=join([p.pair_min_m for p in parts]),
            pair_t_s=join([p.pair_t_s for p in parts]),
            pair_e_m=join([p.pair_e_m for p in parts]),
            pair_n_m=join([p.pair_n_m for p in parts]),
            arrival_error_s=join([p.arrival_error_s for p in parts]),
            commands_sent=join([p.commands_sent for p in parts]),
        )


def _law_params(fm: FleetModel, keep: KeepTime) -> speed_law.SpeedLawParams:
    lo, hi = fm.tas_range_ms
    return speed_law.SpeedLawParams(
        lo, hi, keep.kp_per_s, keep.ki_per_s2, keep.accel_up_ms2, keep.accel_down_ms2,
        min_change_ms=keep.min_change_ms, refresh_s=keep.refresh_s,
    )  # fmt: skip


def simulate(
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
    nav_u = mdl.initial_gauss_markov(em.pos_sigma_up_m, noise.normal(rseed, mdl.STREAM_NAV_UP + veh, 0))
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
            p = project(fm, veh, state.east_m, state.north_m, s_est)
            s_est = p.s_m
            if law_p is not None:
                ge, gn = state.ground_velocity
                along = p.tangent_e * ge + p.tangent_n * gn
                wind_speed = np.hypot(w_e + gust_e, w_n + gust_n)
                s_ref, v_ref = schedule(fm, veh, t)
                before = fm.speed_items_before
                passed = (
                    before[veh, np.minimum(state.item, k_items)]
                    - before[veh, np.minimum(last_item, k_items)]
                ) > 0
                law = speed_law.forget_sent(law, passed)
                out = speed_law.step(
                    law_p, law, speed_law.Measurement(s_est, along, state.tas_ms, wind_speed),
                    speed_law.Reference(s_ref, v_ref), t,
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
            gust_e = mdl.gauss_markov(em.gust_sigma_ms, em.gust_tau_s, em.update_period_s, gust_e, gz_e)  # noqa: E501
            gust_n = mdl.gauss_markov(em.gust_sigma_ms, em.gust_tau_s, em.update_period_s, gust_n, gz_n)  # noqa: E501
            nz_e, nz_n = noise.normal_pair(rseed, mdl.STREAM_NAV_H + veh, k)
            nz_u = noise.normal(rseed, mdl.STREAM_NAV_UP + veh, k)
            nav_e = mdl.gauss_markov(em.pos_sigma_m, em.pos_tau_s, em.update_period_s, nav_e, nz_e)
            nav_n = mdl.gauss_markov(em.pos_sigma_m, em.pos_tau_s, em.update_period_s, nav_n, nz_n)
            nav_u = mdl.gauss_markov(em.pos_sigma_up_m, em.pos_tau_s, em.update_period_s, nav_u, nz_u)  # noqa: E501
        felt = FeltWind(
            east_ms=w_e + gust_e + bias * np.cos(state.psi_rad),
            north_ms=w_n + gust_n + bias * np.sin(state.psi_rad),
        )
        state = vehicle.step(state, fm.missions, af, felt, None, fm.eas_to_tas)

    track = None
    if record:
        ts, es, ns, us, vs = zip(*log, strict=True)
        track = Track(np.asarray(ts), np.asarray(es), np.asarray(ns), np.asarray(us), np.asarray(vs))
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
