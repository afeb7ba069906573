"""The simulated vehicle's tick for the robustness flights: :func:`clotho_mission.sim.vehicle.
step` with the wind of :mod:`.flight` (pure, deterministic), bit for bit, at a fraction of the
cost on large batches.

The arithmetic is the shared vehicle's, operation for operation (same operands, same order), so
every element gets the same bits; what changes is what is computed:

- what depends only on an element's current mission item (its command, target, acceptance
  terms, the leg's direction and length, the nav item guidance flies to) is looked up when the
  item changes, not every tick;
- branches that hold for few elements (a pending airspeed command coming due, a DO item, a
  loiter, flying back to a waypoint, the L1 indecision rule) are computed for those elements
  only, not for all and then selected with ``np.where``;
- the state is one mutable set of arrays (:meth:`Fleet.take` keeps the elements of runs still
  flying), so no dataclass is rebuilt per tick.

tests/robust_reference.py flies the shared vehicle itself; tests/test_robustness.py checks that
both give the same numbers for the same seeds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_WAYPOINT,
    SPEED_TYPE_AIRSPEED,
)
from clotho_mission.mission.loiter_radius import arduplane_loiter_radius_m
from clotho_mission.sim.airframe import G_MS2, Airframe, airspeed_step, roll_step
from clotho_mission.sim.executor import (
    END,
    CompiledMissions,
    EasToTas,
    command_at,
    item_at,
    past_finish_line,
)
from clotho_mission.sim.guidance import (
    _L1_OVER,
    INDECISION_NU,
    _bearing_off,
    _unit,
    loiter_accel,
)
from clotho_mission.sim.vehicle import glide_target

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Index = NDArray[np.intp]

_CACHED = (
    # the current item (the executor's tick)
    "tx", "ty", "p2", "turn", "p2_pos", "turn_neg", "item_wp", "instant", "speed_ok",
    "leg_e", "leg_n", "leg2", "leg_ok",
    # the nav item flown to (guidance)
    "nav_wp", "home", "te", "tn", "tz", "ce", "cn", "radius", "direction",
    "un", "ue", "ab_len", "short",
)  # fmt: skip


class Fleet:
    """The state of every element (run x vehicle) of a batch, and the per-item lookups."""

    # the lookups (see _CACHED), per element
    tx: FloatArray
    ty: FloatArray
    p2: FloatArray
    turn: FloatArray
    p2_pos: NDArray[np.bool_]
    turn_neg: NDArray[np.bool_]
    item_wp: NDArray[np.bool_]
    instant: NDArray[np.bool_]
    speed_ok: NDArray[np.bool_]
    leg_e: FloatArray
    leg_n: FloatArray
    leg2: FloatArray
    leg_ok: NDArray[np.bool_]
    nav_wp: NDArray[np.bool_]
    home: NDArray[np.bool_]
    te: FloatArray
    tn: FloatArray
    tz: FloatArray
    ce: FloatArray
    cn: FloatArray
    radius: FloatArray
    direction: FloatArray
    un: FloatArray
    ue: FloatArray
    ab_len: FloatArray
    short: NDArray[np.bool_]

    def __init__(
        self,
        cm: CompiledMissions,
        frame: Airframe,
        eas_to_tas: EasToTas,
        *,
        mission: IntArray,
        east_m: FloatArray,
        north_m: FloatArray,
        up_m: FloatArray,
        psi_rad: FloatArray,
        tas_ms: FloatArray,
        item: IntArray,
        t_s: float,
    ) -> None:
        n = len(east_m)
        if frame.eas2tas_exponent:
            raise ValueError("the fast kernel flies Airframe.airspeed_scale, not eas2tas_exponent")
        self.cm, self.frame, self.eas_to_tas = cm, frame, eas_to_tas
        self.t_s = float(t_s)
        self.mission = np.array(mission, dtype=np.int64)
        self.east = np.array(east_m, dtype=float)
        self.north = np.array(north_m, dtype=float)
        self.up = np.array(up_m, dtype=float)
        self.psi = np.array(psi_rad, dtype=float)
        self.tas = np.array(tas_ms, dtype=float)
        self.roll = np.zeros(n)
        self.demand = self.tas.copy()
        self.ramp = self.tas.copy()
        self.pending = np.full(n, np.nan)
        self.pending_at = np.full(n, np.inf)
        self.item = np.array(item, dtype=np.int64)
        self.prev_e = self.east.copy()
        self.prev_n = self.north.copy()
        self.leg_up = self.up.copy()
        self.last_nu = np.zeros(n)
        self.wind_e = np.zeros(n)
        self.wind_n = np.zeros(n)
        for name in _CACHED:
            setattr(self, name, np.zeros(n, dtype=bool if name in _BOOL else float))
        self._refresh(np.arange(n))

    @property
    def size(self) -> int:
        return int(self.east.shape[0])

    def take(self, keep: Index) -> None:
        """Keep only the elements ``keep`` (in that order)."""
        n = self.size
        for name, value in list(vars(self).items()):
            if isinstance(value, np.ndarray) and value.shape == (n,):
                setattr(self, name, value[keep])
        self._counts()

    def ground_velocity(self) -> tuple[FloatArray, FloatArray]:
        """As :attr:`clotho_mission.sim.vehicle.VehicleState.ground_velocity`."""
        k = self.frame.airspeed_scale
        return (
            k * self.tas * np.cos(self.psi) + self.wind_e,
            k * self.tas * np.sin(self.psi) + self.wind_n,
        )

    def command_airspeed(self, tas_ms: FloatArray) -> None:
        """As :func:`clotho_mission.sim.vehicle.command_airspeed`."""
        send = np.isfinite(tas_ms)
        self.pending = np.where(send, tas_ms, self.pending)
        self.pending_at = np.where(send, self.t_s + self.frame.command_delay_s, self.pending_at)

    # the lookups of the current item, for the elements ``idx`` (after their item changed)
    def _refresh(self, idx: Index) -> None:
        cm, f = self.cm, self.frame
        m, item = self.mission[idx], self.item[idx]
        cmd = command_at(cm, m, item)
        tx, ty = item_at(cm, cm.east_m, m, item), item_at(cm, cm.north_m, m, item)
        p2, turn = item_at(cm, cm.param2, m, item), item_at(cm, cm.turn_factor, m, item)
        p1 = item_at(cm, cm.param1, m, item)
        is_wp = cmd == CMD_NAV_WAYPOINT
        waiting = (cmd == CMD_NAV_LOITER_UNLIM) | (cmd == CMD_NAV_RETURN_TO_LAUNCH) | (cmd == END)
        lo, hi = f.airspeed_min_ms, f.airspeed_max_ms
        speed_ok = (
            (cmd == CMD_DO_CHANGE_SPEED)
            & (np.round(p1) == SPEED_TYPE_AIRSPEED)
            & (p2 >= lo)
            & (p2 <= hi)
            & (p2 > 0)
        )
        pe, pn = self.prev_e[idx], self.prev_n[idx]
        leg_e, leg_n = tx - pe, ty - pn
        leg2 = leg_e * leg_e + leg_n * leg_n
        nav = cm.next_nav[m, np.minimum(np.maximum(item, 0), cm.item_count)]
        nav_cmd = command_at(cm, m, nav)
        te, tn = item_at(cm, cm.east_m, m, nav), item_at(cm, cm.north_m, m, nav)
        tz, p3 = item_at(cm, cm.up_m, m, nav), item_at(cm, cm.param3, m, nav)
        nav_wp = nav_cmd == CMD_NAV_WAYPOINT
        loiter = nav_cmd == CMD_NAV_LOITER_UNLIM
        home = ~nav_wp & ~loiter
        abn, abe = tn - pn, te - pe
        un, ue, ab_len = _unit(abn, abe)
        values = {
            "tx": tx, "ty": ty, "p2": p2, "turn": turn, "p2_pos": p2 > 0, "turn_neg": turn < 0,
            "item_wp": is_wp, "instant": ~is_wp & ~waiting, "speed_ok": speed_ok,
            "leg_e": leg_e, "leg_n": leg_n, "leg2": leg2, "leg_ok": leg2 > 1e-12,
            "nav_wp": nav_wp, "home": home, "te": te, "tn": tn, "tz": tz,
            "ce": np.where(home, cm.home_east_m[m], te),
            "cn": np.where(home, cm.home_north_m[m], tn),
            "radius": np.where(loiter & (np.abs(p3) > 0), np.abs(p3), f.loiter_radius_m),
            "direction": np.where(loiter & (p3 < 0), -1.0, 1.0),
            "un": un, "ue": ue, "ab_len": ab_len, "short": ab_len < 1e-6,
        }  # fmt: skip
        for name, value in values.items():
            getattr(self, name)[idx] = value
        self._counts()

    def _counts(self) -> None:
        self.all_wp = bool(np.all(self.nav_wp))
        self.any_home = bool(np.any(self.home))
        self.any_speed = bool(np.any(self.speed_ok))
        self.any_instant = bool(np.any(self.instant))
        self.any_short = bool(np.any(self.short & self.nav_wp))

    def step(
        self, felt_e: FloatArray, felt_n: FloatArray, cos_psi: FloatArray, sin_psi: FloatArray
    ) -> None:  # noqa: E501
        """One navigation tick in the felt wind; ``cos_psi``, ``sin_psi`` of the present heading."""
        f = self.frame
        dt, t = f.dt_s, self.t_s
        # 1. commands whose latency has passed; out-of-range ones are ignored
        due = np.flatnonzero(self.pending_at <= t + 1e-9)
        if due.size:
            p = self.pending[due]
            fin = np.isfinite(p)
            ok = fin & (p >= f.airspeed_min_ms) & (p <= f.airspeed_max_ms)
            self.demand[due[ok]] = p[ok]
            self.pending[due[fin]] = np.nan
            self.pending_at[due[fin]] = np.inf
        we, wn = felt_e, felt_n
        k_air = f.airspeed_scale
        air = self.tas if k_air == 1.0 else k_air * self.tas
        ge = air * cos_psi + we
        gn = air * sin_psi + wn
        gs = np.hypot(ge, gn)

        # 2. the executor's tick
        l1d = f.l1_damping * f.l1_period_s * np.maximum(gs, 0.1) / math.pi
        auto_r = np.minimum(f.wp_radius_m, l1d)
        accept = np.where(self.p2_pos, self.p2, np.where(self.turn_neg, auto_r, auto_r * self.turn))
        within = _within(self.east - self.tx, self.north - self.ty, accept)
        along_leg = (self.east - self.prev_e) * self.leg_e
        along_leg += (self.north - self.prev_n) * self.leg_n
        reached = self.item_wp & (within | (self.leg_ok & (along_leg >= self.leg2)))
        if self.any_speed:
            s = np.flatnonzero(self.speed_ok)
            self.demand[s] = np.asarray(self.eas_to_tas(self.p2[s], self.up[s]), dtype=float)
        advance = (
            np.flatnonzero(reached | self.instant) if self.any_instant else np.flatnonzero(reached)
        )
        if advance.size:
            self._advance(advance, reached[advance])

        # 3. guidance towards the current nav item
        lat_acc, nu = self._guidance(gs, ge, gn)

        # 4. kinematics
        roll = roll_step(f, self.roll, lat_acc, dt)
        tas, ramp = airspeed_step(f, self.tas, self.ramp, self.demand, dt)
        tas_mid = 0.5 * (tas + self.tas)
        roll_mid = 0.5 * (roll + self.roll)
        psi_dot = -G_MS2 * np.tan(roll_mid) / np.maximum(tas_mid, 1.0)
        psi_mid = self.psi + 0.5 * psi_dot * dt
        air_mid = tas_mid if k_air == 1.0 else k_air * tas_mid
        # the glide slope of legs started at another altitude (sim.vehicle.glide_target), from
        # the position before this step
        target_up = self.tz
        gliding = np.flatnonzero(self.nav_wp & (self.leg_up != self.tz))
        if gliding.size:
            g = gliding
            target_up = self.tz.copy()
            target_up[g] = glide_target(
                self.east[g], self.north[g], self.prev_e[g], self.prev_n[g], self.te[g],
                self.tn[g], self.leg_up[g], self.tz[g], self.nav_wp[g],
            )  # fmt: skip
        self.east = self.east + (air_mid * np.cos(psi_mid) + we) * dt
        self.north = self.north + (air_mid * np.sin(psi_mid) + wn) * dt
        climb_max = f.climb_rate_ms * dt
        target_up = np.where(self.home, self.up, target_up) if self.any_home else target_up
        self.up = self.up + np.minimum(np.maximum(target_up - self.up, -climb_max), climb_max)
        # (psi + psi_dot dt + pi) % 2 pi - pi: the remainder is the value itself in [0, 2 pi)
        y = self.psi + psi_dot * dt + math.pi
        wrap = np.flatnonzero(~((y >= 0.0) & (y < 2 * math.pi)))
        if wrap.size:
            y[wrap] = y[wrap] % (2 * math.pi)
        y -= math.pi
        self.psi = y
        self.tas, self.ramp, self.roll, self.last_nu = tas, ramp, roll, nu
        self.wind_e, self.wind_n = we, wn
        self.t_s = t + dt

    def _advance(self, idx: Index, reached: NDArray[np.bool_]) -> None:
        """The elements ``idx`` go to their next item (``reached``: a waypoint completed)."""
        cm = self.cm
        m = self.mission[idx]
        item = self.item[idx] + 1
        east, north = self.east[idx], self.north[idx]
        pe = np.where(reached, self.tx[idx], self.prev_e[idx])
        pn = np.where(reached, self.ty[idx], self.prev_n[idx])
        started = command_at(cm, m, item) == CMD_NAV_WAYPOINT
        te, tn = item_at(cm, cm.east_m, m, item), item_at(cm, cm.north_m, m, item)
        behind = started & past_finish_line(east, north, pe, pn, te, tn)
        self.item[idx] = item
        self.prev_e[idx] = np.where(behind, east, pe)
        self.prev_n[idx] = np.where(behind, north, pn)
        self.leg_up[idx] = np.where(reached | behind, self.up[idx], self.leg_up[idx])
        self._refresh(idx)

    def _guidance(
        self, gs: FloatArray, ge: FloatArray, gn: FloatArray
    ) -> tuple[FloatArray, FloatArray]:  # noqa: E501
        f = self.frame
        if self.all_wp:
            return self._waypoint(None, gs, ge, gn)
        lat_acc = np.empty(self.size)
        nu = np.empty(self.size)
        wp = np.flatnonzero(self.nav_wp)
        if wp.size:
            lat_acc[wp], nu[wp] = self._waypoint(wp, gs[wp], ge[wp], gn[wp])
        lo = np.flatnonzero(~self.nav_wp)
        yaw = math.pi / 2 - self.psi[lo]
        # ArduPlane's altitude-scaled loiter radius, as sim.vehicle.step
        eas2tas = np.asarray(self.eas_to_tas(np.ones(lo.size), self.up[lo]), dtype=float)
        radius = arduplane_loiter_radius_m(
            self.radius[lo], eas2tas, f.loiter_lim_bank_deg, self.demand[lo] / eas2tas
        )
        lat_acc[lo], nu[lo] = loiter_accel(
            self.north[lo], self.east[lo], gn[lo], ge[lo], yaw, self.cn[lo], self.ce[lo],
            radius, self.direction[lo], self.last_nu[lo], f.l1_period_s, f.l1_damping,
        )  # fmt: skip
        return lat_acc, nu

    def _waypoint(
        self, idx: Index | None, gs: FloatArray, ve: FloatArray, vn: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """:func:`clotho_mission.sim.guidance.waypoint_accel` for the elements ``idx`` (None:
        all), with the leg's direction and length from the item lookups."""

        def sel(a: NDArray[Any]) -> NDArray[Any]:
            return a if idx is None else a[idx]

        f = self.frame
        period, damping = f.l1_period_s, f.l1_damping
        pn, pe, psi = sel(self.north), sel(self.east), sel(self.psi)
        an, ae, bn, be = sel(self.prev_n), sel(self.prev_e), sel(self.tn), sel(self.te)
        last_nu = sel(self.last_nu)
        slow = gs < 0.1
        if np.any(slow):
            yaw = math.pi / 2 - psi
            vn = np.where(slow, 0.1 * np.cos(yaw), vn)
            ve = np.where(slow, 0.1 * np.sin(yaw), ve)
        gs = np.maximum(gs, 0.1)
        l1 = _L1_OVER * damping * period * gs
        un, ue, ab_len = sel(self.un), sel(self.ue), sel(self.ab_len)
        if self.any_short:
            short = np.flatnonzero(sel(self.short))
            if short.size:
                un, ue = un.copy(), ue.copy()
                yaw_s = math.pi / 2 - psi[short]
                abn, abe = bn[short] - pn[short], be[short] - pe[short]
                very = np.hypot(abn, abe) < 1e-6
                abn = np.where(very, np.cos(yaw_s), abn)
                abe = np.where(very, np.sin(yaw_s), abe)
                un[short], ue[short], _ = _unit(abn, abe)

        a_n, a_e = pn - an, pe - ae
        xtrack = a_n * ue - a_e * un
        along = a_n * un + a_e * ue
        # behind A (along / |a| < -0.7071 needs along < 0) and farther than L1: fly to A
        to_a = np.zeros(along.shape, dtype=bool)
        back = np.flatnonzero(along < 0.0)
        if back.size:
            a_dist = np.hypot(a_n[back], a_e[back])
            to_a[back] = (a_dist > l1[back]) & (along[back] / np.maximum(a_dist, 1.0) < -0.7071)
        past_b = ~to_a & (along > ab_len + gs * 3.0)
        nu2 = np.arctan2(vn * ue - ve * un, vn * un + ve * ue)
        nu1 = np.arcsin(np.minimum(np.maximum(xtrack / np.maximum(l1, 0.1), -0.7071), 0.7071))
        nu = nu1 + nu2
        # fly to a point: Nu between the ground velocity and the line of sight
        for mask, tn_, te_ in ((to_a, -a_n, -a_e), (past_b, bn - pn, be - pe)):
            k = np.flatnonzero(mask)
            if k.size:
                t_n, t_e, _ = _unit(tn_[k], te_[k])
                v_n, v_e = vn[k], ve[k]
                nu[k] = np.arctan2(v_n * t_e - v_e * t_n, v_n * t_n + v_e * t_e)
        # indecision: the previous Nu is kept when the target is behind and Nu changes sign
        cand = np.flatnonzero(
            (np.abs(nu) > INDECISION_NU) & (np.abs(last_nu) > INDECISION_NU) & (nu * last_nu < 0.0)
        )
        if cand.size:
            off = _bearing_off(pn[cand], pe[cand], bn[cand], be[cand], math.pi / 2 - psi[cand])
            hold = cand[np.abs(off) > math.radians(120.0)]
            nu[hold] = last_nu[hold]
        k_l1 = 4.0 * damping * damping
        acc = (
            k_l1 * gs * gs / np.maximum(l1, 1e-6)
            * np.sin(np.minimum(np.maximum(nu, -math.pi / 2), math.pi / 2))
        )  # fmt: skip
        return acc, nu


def _within(dx: FloatArray, dy: FloatArray, radius: FloatArray) -> NDArray[np.bool_]:
    """``np.hypot(dx, dy) <= radius``, with hypot only where the squares cannot tell: glibc's
    hypot is within 1 ulp of the exact length, the squared sums within 3, so a relative gap of
    1e-10 between dx^2 + dy^2 and radius^2 decides it the same way."""
    d2 = dx * dx + dy * dy
    r2 = radius * radius
    inside = d2 <= r2 * (1.0 - 1e-10)
    unsure = np.flatnonzero(~inside & ~(d2 >= r2 * (1.0 + 1e-10)) | (d2 < 1e-200))
    if unsure.size:
        inside[unsure] = np.hypot(dx[unsure], dy[unsure]) <= radius[unsure]
    return inside


_BOOL = {
    "p2_pos",
    "turn_neg",
    "item_wp",
    "instant",
    "speed_ok",
    "leg_ok",
    "nav_wp",
    "home",
    "short",
}
