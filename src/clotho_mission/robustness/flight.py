"""Many runs of a whole fleet flown at once in the simulated vehicle (pure, deterministic).

A batch of R runs of a V-vehicle plan is one vectorised vehicle state of R x V elements
(element ``r V + v`` is vehicle v of run r, flying mission v): every navigation tick is one
step of the simulated vehicle (:mod:`.kernel`: :func:`clotho_mission.sim.vehicle.step`, fused
and cached, the same bits) for all of them, every update (``update_period_s``, 2 Hz as
GLOBAL_POSITION_INT) one progress estimate and, with time-keeping, one
:func:`clotho_mission.control.speed_law.step` for all of them; with the fleet's shared clock
(``KeepTime(shared_clock=True)``) each run's clock is updated first, as
:func:`clotho_mission.sim.fleet_flight.fly` does (:func:`clotho_mission.control.fleet_clock.
update_runs`), and every vehicle tracks its schedule at that run's tau. Nothing loops in Python over
runs or vehicles per time step. A run whose vehicles have all arrived leaves the batch.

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
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.control import fleet_clock, speed_law, wind_feed
from clotho_mission.robustness import model as mdl
from clotho_mission.robustness import noise
from clotho_mission.robustness.fleet import (
    FleetModel,
    feed_forward,
    heading_at,
    project,
    schedule,
)
from clotho_mission.robustness.kernel import Fleet
from clotho_mission.sim.fleet_flight import KeepTime

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

FINISH_GATE_M = 150.0  # B's finish line counts once the estimate is this close to the end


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
        draws = mdl.Draws(
            **{f: join([getattr(x, f) for x in d]) for f in mdl.Draws.__dataclass_fields__}
        )  # noqa: E501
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
    """Fly one run per seed (see the module docstring); ``record`` keeps the tracks.

    A run leaves the batch once all its vehicles have arrived (nothing of it changes after
    that); each run's numbers are those of the run flown alone, bit for bit."""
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
    fl = Fleet(
        fm.missions, af, fm.eas_to_tas, mission=veh, east_m=fm.start_e_m[veh] - back * c,
        north_m=fm.start_n_m[veh] - back * s, up_m=fm.up_m[veh], psi_rad=psi_t + crab,
        tas_ms=v0, item=fm.start_item[veh], t_s=t0,
    )  # fmt: skip
    el = _Elements(fm, em, veh, rseed, w_e, w_n, bias)
    cos_psi, sin_psi = np.cos(fl.psi), np.sin(fl.psi)
    fl.wind_e = el.wg_e + el.bias * cos_psi
    fl.wind_n = el.wg_n + el.bias * sin_psi

    period = max(1, round(em.update_period_s / dt))
    upd = max(1, round((keep.update_period_s if keep is not None else 0.5) / dt))
    law_p = _law_params(fm, keep) if keep is not None else None
    law = speed_law.SpeedLawState.initial(runs * nv)
    shared = keep is not None and keep.shared_clock
    clock = fleet_clock.ClockStates.start(runs, t0)  # the fleet's schedule clock, one per run
    k_items = fm.missions.item_count
    horizon = float(np.max(fm.planned_arrival_s)) + extra_s

    pi, pj = fm.pairs
    npairs = len(pi)
    out = _PairTable(runs, npairs)
    rows = np.arange(runs)  # the runs still flying, in batch order
    open_run = np.ones(runs, dtype=bool)
    near = np.zeros(0, dtype=np.intp)
    log: list[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]] = []

    i_step = 0
    while True:
        t = fl.t_s
        if i_step % upd == 0:
            p = project(fm, fl.mission, fl.east, fl.north, el.s_est)
            el.s_est = p.s_m
            if law_p is not None:
                ge, gn = fl.ground_velocity()
                along = p.tangent_e * ge + p.tangent_n * gn
                wind_speed = np.hypot(el.wg_e, el.wg_n)
                if shared:
                    assert keep is not None
                    assert law_p is not None
                    clock = _clock_update(fm, keep, law_p, clock, law, fl, el, t, along, wind_speed)
                    tau = np.repeat(clock.tau_s, nv)
                    s_ref, v_plan = schedule(fm, fl.mission, tau)
                    rate = np.repeat(clock.rate, nv)
                    v_ref = feed_forward(fm, fl.mission, tau, v_plan) * rate
                    v_plan = v_plan * rate
                else:
                    s_ref, v_plan = schedule(fm, fl.mission, t)
                    v_ref = feed_forward(fm, fl.mission, t, v_plan)
                before = fm.speed_items_before
                passed = (
                    before[fl.mission, np.minimum(fl.item, k_items)]
                    - before[fl.mission, np.minimum(el.last_item, k_items)]
                ) > 0
                law = speed_law.forget_sent(law, passed)
                model_now = model_ahead = gain = None
                if keep is not None and keep.turn_lead_s is not None:  # control.wind_feed
                    s_ahead = np.minimum(s_ref + v_ref * keep.turn_lead_s, fm.length_m[fl.mission])
                    model_now, model_ahead, gain = wind_feed.deficits_at_headings_ms(
                        heading_at(fm, fl.mission, el.s_est), heading_at(fm, fl.mission, s_ahead),
                        fl.tas, v_ref, (el.wg_e, el.wg_n),
                    )  # fmt: skip
                step = speed_law.step(
                    law_p, law,
                    speed_law.Measurement(el.s_est, along, fl.tas, wind_speed, model_now),
                    speed_law.Reference(s_ref, v_ref, v_plan, model_ahead, gain), t,
                )  # fmt: skip
                send = np.where(np.isnan(el.arrival), step.send_ms, np.nan)
                law = step.state
                el.sent += np.isfinite(send)
                fl.command_airspeed(send)
                el.last_item = fl.item.copy()
            near_mask = el.s_est > el.gate
            near = np.flatnonzero(near_mask)
            el.finish_prev = np.where(near_mask, el.finish_prev, -np.inf)

        # true positions and the closest approach of every pair since the last tick
        te, tn, tu = fl.east + el.nav_e, fl.north + el.nav_n, fl.up + el.nav_u
        if record:
            log.append((t, te, tn, tu, fl.tas.copy()))
        out.closest(te.reshape(-1, nv), tn.reshape(-1, nv), tu.reshape(-1, nv), pi, pj,
                    open_run[rows], t, dt)  # fmt: skip

        # B's finish line (on the autopilot's own position, as the mission sequences it)
        if near.size:
            f = (fl.east[near] - el.end_e[near]) * el.end_c[near]
            f += (fl.north[near] - el.end_n[near]) * el.end_s[near]
            fp = el.finish_prev[near]
            arr = el.arrival[near]
            finite = np.isfinite(fp)
            cross = np.isnan(arr) & (f >= 0) & finite
            if np.any(cross):
                before_f = np.where(finite, fp, 0.0)
                frac_f = np.where(cross, -before_f / np.maximum(f - before_f, 1e-9), 0.0)
                el.arrival[near] = np.where(cross, t - dt + np.clip(frac_f, 0, 1) * dt, arr)
                open_run[rows] = np.any(np.isnan(el.arrival).reshape(-1, nv), axis=1)
            el.finish_prev[near] = f
        still = open_run[rows]
        if not np.any(still) or t > horizon:
            break
        if not record and np.count_nonzero(~still) * 8 >= len(rows):
            # runs done leave the batch
            keep_r = np.flatnonzero(still)
            keep_e = (keep_r[:, None] * nv + np.arange(nv)[None, :]).ravel()
            out.store(rows)
            el.store()
            rows = rows[keep_r]
            out.take(keep_r)
            fl.take(keep_e)
            el.take(keep_e)
            kept: dict[str, Any] = {
                x: None if getattr(law, x) is None else getattr(law, x)[keep_e] for x in _LAW_FIELDS
            }
            law = speed_law.SpeedLawState(**kept)
            clock = clock.take(keep_r)
            near = np.flatnonzero(el.s_est > el.gate)

        # the errors' processes, then one tick
        i_step += 1
        if i_step % period == 0:
            el.draw(i_step // period)
        cos_psi, sin_psi = np.cos(fl.psi), np.sin(fl.psi)
        fl.step(el.wg_e + el.bias * cos_psi, el.wg_n + el.bias * sin_psi, cos_psi, sin_psi)

    out.store(rows)
    el.store()
    track = None
    if record:
        ts, es, ns, us, vs = zip(*log, strict=True)
        track = Track(
            np.asarray(ts), np.asarray(es), np.asarray(ns), np.asarray(us), np.asarray(vs)
        )
    return RunResults(
        seeds=seeds_a,
        draws=d,
        pair_min_m=out.all_min,
        pair_t_s=out.all_t,
        pair_e_m=out.all_e,
        pair_n_m=out.all_n,
        arrival_error_s=(el.all_arrival - fm.planned_arrival_s[veh]).reshape(runs, nv),
        commands_sent=el.all_sent.reshape(runs, nv),
        track=track,
    )


_LAW_FIELDS = tuple(speed_law.SpeedLawState.__dataclass_fields__)


def _clock_update(
    fm: FleetModel, keep: KeepTime, law_p: speed_law.SpeedLawParams,
    clock: fleet_clock.ClockStates,
    law: speed_law.SpeedLawState, fl: Fleet, el: _Elements, t: float, along: FloatArray,
    wind_speed: FloatArray,
) -> fleet_clock.ClockStates:  # fmt: skip
    """Each run's fleet clock, as :func:`clotho_mission.sim.fleet_flight.fly` updates it: every
    vehicle's error against the schedule at the clock's tau, its planned speed there and its
    speed law's deficit; vehicles that arrived (or are within 1 m of B) no longer bound it."""
    nv = fm.vehicles
    s_tau, v_tau = schedule(fm, fl.mission, np.repeat(clock.tau_at(t), nv))
    deficit = np.where(np.isfinite(law.deficit_ms), law.deficit_ms, fl.tas - along)
    active = np.isnan(el.arrival) & (el.s_est < fm.length_m[fl.mission] - 1.0)
    # the law's floor (the range's, or the wind floor) and top, over the ground along the path
    g_min, g_max = speed_law.ground_speed_bounds_ms(law_p, fl.tas, deficit, wind_speed)
    return fleet_clock.update_runs(
        keep.clock, clock, t, (s_tau - el.s_est).reshape(-1, nv), v_tau.reshape(-1, nv),
        g_min.reshape(-1, nv), g_max.reshape(-1, nv), active.reshape(-1, nv),
    )  # fmt: skip


class _Elements:
    """The per-element arrays of the flight beside the vehicle state: the drawn errors and
    their processes, the progress estimate, the arrival bookkeeping."""

    def __init__(
        self, fm: FleetModel, em: mdl.ErrorModel, veh: IntArray, rseed: IntArray,
        w_e: FloatArray, w_n: FloatArray, bias: FloatArray,
    ) -> None:  # fmt: skip
        n = len(veh)
        self.em = em
        self.gust_k0, self.gust_k1 = noise.pair_keys(rseed, mdl.STREAM_GUST + veh)
        self.nav_h_k0, self.nav_h_k1 = noise.pair_keys(rseed, mdl.STREAM_NAV_H + veh)
        self.nav_u_k0, self.nav_u_k1 = noise.pair_keys(rseed, mdl.STREAM_NAV_UP + veh)
        gz_e, gz_n = noise.normal_pair_keyed((self.gust_k0, self.gust_k1), 0)
        assert gz_n is not None
        self.w_e, self.w_n, self.bias = w_e, w_n, bias
        self.gust_e = mdl.initial_gauss_markov(em.gust_sigma_ms, gz_e)
        self.gust_n = mdl.initial_gauss_markov(em.gust_sigma_ms, gz_n)
        nz_e, nz_n = noise.normal_pair_keyed((self.nav_h_k0, self.nav_h_k1), 0)
        assert nz_n is not None
        self.nav_e = mdl.initial_gauss_markov(em.pos_sigma_m, nz_e)
        self.nav_n = mdl.initial_gauss_markov(em.pos_sigma_m, nz_n)
        nz_u = noise.normal_pair_keyed((self.nav_u_k0, self.nav_u_k1), 0, second=False)[0]
        self.nav_u = mdl.initial_gauss_markov(em.pos_sigma_up_m, nz_u)
        self.wg_e, self.wg_n = self.w_e + self.gust_e, self.w_n + self.gust_n
        self.s_est = np.zeros(n)
        self.arrival = np.full(n, np.nan)
        self.finish_prev = np.full(n, -np.inf)
        self.sent = np.zeros(n, dtype=np.int64)
        self.last_item = fm.start_item[veh].copy()
        self.gate = fm.length_m[veh] - FINISH_GATE_M
        self.end_e, self.end_n = fm.end_e_m[veh], fm.end_n_m[veh]
        self.end_c, self.end_s = np.cos(fm.end_psi_rad[veh]), np.sin(fm.end_psi_rad[veh])
        self.all_arrival = np.full(n, np.nan)
        self.all_sent = np.zeros(n, dtype=np.int64)
        self.index = np.arange(n)  # each element's place in the batch

    def draw(self, k: int) -> None:
        """The gusts and navigation errors at their k-th update."""
        em = self.em
        gm = mdl.gauss_markov
        if em.gust_sigma_ms > 0:
            gz_e, gz_n = noise.normal_pair_keyed((self.gust_k0, self.gust_k1), k)
            self.gust_e = gm(em.gust_sigma_ms, em.gust_tau_s, em.update_period_s, self.gust_e, gz_e)
            self.gust_n = gm(em.gust_sigma_ms, em.gust_tau_s, em.update_period_s, self.gust_n, gz_n)  # type: ignore[arg-type]  # noqa: E501
            self.wg_e, self.wg_n = self.w_e + self.gust_e, self.w_n + self.gust_n
        if em.pos_sigma_m > 0:
            nz_e, nz_n = noise.normal_pair_keyed((self.nav_h_k0, self.nav_h_k1), k)
            self.nav_e = gm(em.pos_sigma_m, em.pos_tau_s, em.update_period_s, self.nav_e, nz_e)
            self.nav_n = gm(em.pos_sigma_m, em.pos_tau_s, em.update_period_s, self.nav_n, nz_n)  # type: ignore[arg-type]  # noqa: E501
        if em.pos_sigma_up_m > 0:
            nz_u = noise.normal_pair_keyed((self.nav_u_k0, self.nav_u_k1), k, second=False)[0]
            self.nav_u = gm(em.pos_sigma_up_m, em.pos_tau_s, em.update_period_s, self.nav_u, nz_u)

    def take(self, keep: NDArray[np.intp]) -> None:
        n = len(self.index)
        for name, value in list(vars(self).items()):
            if name.startswith("all_"):
                continue
            if isinstance(value, np.ndarray) and value.shape == (n,):
                setattr(self, name, value[keep])

    def store(self) -> None:
        """Write the arrivals and command counts of the elements in the batch to their place."""
        self.all_arrival[self.index] = self.arrival
        self.all_sent[self.index] = self.sent


#: pair values (runs x pairs) per block of the closest-approach update: its temporaries stay
#: in the cache (at 54000 a block costs 6 times more per pair than at 18000)
PAIR_BLOCK = 8192


class _PairTable:
    """Per run and pair: the closest approach so far, when and where; (runs in the batch, P)
    and the whole study's table (runs, P) the batch's rows are written back to."""

    def __init__(self, runs: int, pairs: int) -> None:
        self.pmin = np.full((runs, pairs), np.inf)
        self.pt = np.full((runs, pairs), np.nan)
        self.pe = np.full((runs, pairs), np.nan)
        self.pn = np.full((runs, pairs), np.nan)
        self.all_min, self.all_t = self.pmin.copy(), self.pt.copy()
        self.all_e, self.all_n = self.pe.copy(), self.pn.copy()
        self.prev: list[FloatArray] | None = None  # the relative positions at the last tick

    def closest(
        self, e2: FloatArray, n2: FloatArray, u2: FloatArray, pi: IntArray, pj: IntArray,
        active: NDArray[np.bool_], t: float, dt: float,
    ) -> None:  # fmt: skip
        """True positions (runs, vehicles) now: the closest approach of every pair on the
        segment since the last tick (linear relative motion), for the runs ``active``."""
        runs, pairs = e2.shape[0], len(pi)
        first = self.prev is None
        if self.prev is None:
            self.prev = [np.empty((runs, pairs)) for _ in range(3)]
        step = max(1, PAIR_BLOCK // max(pairs, 1))
        for a in range(0, runs, step):
            b = min(a + step, runs)
            self._block(a, b, e2[a:b], n2[a:b], u2[a:b], pi, pj, active[a:b], t, dt, first)

    def _block(
        self, a: int, b: int, e2: FloatArray, n2: FloatArray, u2: FloatArray, pi: IntArray,
        pj: IntArray, active: NDArray[np.bool_], t: float, dt: float, first: bool,
    ) -> None:  # fmt: skip
        assert self.prev is not None
        rel = [x[:, pi] - x[:, pj] for x in (e2, n2, u2)]
        prev = [p[a:b] for p in self.prev]
        if first:
            frac = np.zeros(rel[0].shape)
            dmin = np.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
        else:
            # the expressions of the first version, in place: d = rel - prev; |d|^2; prev.d;
            # frac = clip(-prev.d / max(|d|^2, 1e-12), 0, 1); |prev + frac d|
            d = [r - p for r, p in zip(rel, prev, strict=True)]
            a2 = d[0] * d[0]
            tmp = d[1] * d[1]
            a2 += tmp
            np.multiply(d[2], d[2], out=tmp)
            a2 += tmp
            dot = prev[0] * d[0]
            np.multiply(prev[1], d[1], out=tmp)
            dot += tmp
            np.multiply(prev[2], d[2], out=tmp)
            dot += tmp
            np.maximum(a2, 1e-12, out=a2)
            np.negative(dot, out=dot)
            dot /= a2
            frac = np.clip(dot, 0.0, 1.0, out=dot)
            for x, p in zip(d, prev, strict=True):
                x *= frac
                x += p
                x *= x
            dmin = d[0]
            dmin += d[1]
            dmin += d[2]
            np.sqrt(dmin, out=dmin)
        for p, x in zip(prev, rel, strict=True):
            p[...] = x
        r, c = np.nonzero(active[:, None] & (dmin < self.pmin[a:b]))
        if r.size:
            rows = r + a
            self.pmin[rows, c] = dmin[r, c]
            self.pt[rows, c] = t if first else (t - dt + frac[r, c] * dt)
            self.pe[rows, c] = 0.5 * (e2[r, pi[c]] + e2[r, pj[c]])
            self.pn[rows, c] = 0.5 * (n2[r, pi[c]] + n2[r, pj[c]])

    def store(self, rows: IntArray) -> None:
        self.all_min[rows], self.all_t[rows] = self.pmin, self.pt
        self.all_e[rows], self.all_n[rows] = self.pe, self.pn

    def take(self, keep: NDArray[np.intp]) -> None:
        self.pmin, self.pt = self.pmin[keep], self.pt[keep]
        self.pe, self.pn = self.pe[keep], self.pn[keep]
        if self.prev is not None:
            self.prev = [p[keep] for p in self.prev]
