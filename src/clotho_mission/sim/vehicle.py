"""The simulated vehicle's state and its step, vectorised over runs (pure, deterministic).

State is arrays of shape (runs,): position (east, north, up m above home), heading ``psi_rad``
(ENU: 0 = east, counter-clockwise; the direction of the air velocity), true airspeed, bank, the
autopilot's speed demand and ramp, a pending airspeed command (link latency), the current
mission item and the start of the leg being flown. :func:`step` advances every run by one
navigation tick (``Airframe.dt_s``): pending commands take effect, the executor ticks
(:mod:`.executor`), L1 guidance gives the bank (:mod:`.guidance`), then the kinematics
integrate (airspeed response, coordinated turn, wind). Randomness (gusts) comes only from the
Generator passed in, so a seed replays bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.mission.items import CMD_NAV_LOITER_UNLIM, CMD_NAV_WAYPOINT
from clotho_mission.mission.loiter_radius import arduplane_loiter_radius_m
from clotho_mission.sim.airframe import G_MS2, Airframe, airspeed_step, roll_step
from clotho_mission.sim.executor import (
    CompiledMissions,
    EasToTas,
    command_at,
    identity_eas_to_tas,
    item_at,
    start_leg,
    tick,
)
from clotho_mission.sim.guidance import loiter_accel, waypoint_accel
from clotho_mission.sim.wind import Wind

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class VehicleState:
    """Every run's state at time ``t_s`` (arrays of shape (runs,), ``gust_ms`` (runs, 2))."""

    t_s: float
    east_m: FloatArray
    north_m: FloatArray
    up_m: FloatArray
    psi_rad: FloatArray
    tas_ms: FloatArray
    roll_rad: FloatArray
    demand_ms: FloatArray  # the autopilot's airspeed demand (TAS), as last set
    ramp_ms: FloatArray  # TECS's demand ramp: what the airspeed follows (airframe.airspeed_step)
    pending_ms: FloatArray  # a commanded airspeed not yet in effect (NaN: none)
    pending_at_s: FloatArray
    item: IntArray  # current mission item (seq)
    prev_e_m: FloatArray  # start of the leg being flown
    prev_n_m: FloatArray
    leg_up_m: FloatArray  # the altitude the leg started at (its glide slope's start: glide_target)
    last_nu: FloatArray
    gust_ms: FloatArray
    mission: IntArray  # which compiled mission each run flies
    wind_e_ms: FloatArray  # the wind each run felt during the last step (for telemetry)
    wind_n_ms: FloatArray
    #: true air-relative speed over the TAS the autopilot believes (Airframe.airspeed_scale and
    #: eas2tas_exponent): a float, or one per run
    air_scale: float | FloatArray = 1.0

    @property
    def runs(self) -> int:
        return int(self.east_m.shape[0])

    @property
    def ground_velocity(self) -> tuple[FloatArray, FloatArray]:
        """(east, north) ground velocity, m/s: air velocity plus the wind."""
        return (
            self.air_scale * self.tas_ms * np.cos(self.psi_rad) + self.wind_e_ms,
            self.air_scale * self.tas_ms * np.sin(self.psi_rad) + self.wind_n_ms,
        )


def _arr(value: ArrayLike, runs: int, dtype: Any = float) -> NDArray[Any]:
    return np.array(np.broadcast_to(np.asarray(value, dtype=dtype), (runs,)), dtype=dtype)


def initial_state(
    runs: int,
    *,
    east_m: ArrayLike,
    north_m: ArrayLike,
    up_m: ArrayLike,
    psi_rad: ArrayLike,
    tas_ms: ArrayLike,
    item: ArrayLike,
    prev_e_m: ArrayLike | None = None,
    prev_n_m: ArrayLike | None = None,
    mission: ArrayLike = 0,
    t_s: float = 0.0,
) -> VehicleState:
    """A state in level, unbanked flight at ``tas_ms`` (also the demand), flying ``item``.

    The leg starts at ``prev`` (default: the present position)."""
    e = _arr(east_m, runs)
    n = _arr(north_m, runs)
    tas = _arr(tas_ms, runs)
    zeros = np.zeros(runs)
    return VehicleState(
        t_s=float(t_s),
        east_m=e,
        north_m=n,
        up_m=_arr(up_m, runs),
        psi_rad=_arr(psi_rad, runs),
        tas_ms=tas,
        roll_rad=zeros.copy(),
        demand_ms=tas.copy(),
        ramp_ms=tas.copy(),
        pending_ms=np.full(runs, np.nan),
        pending_at_s=np.full(runs, np.inf),
        item=_arr(item, runs, np.int64),
        prev_e_m=e.copy() if prev_e_m is None else _arr(prev_e_m, runs),
        prev_n_m=n.copy() if prev_n_m is None else _arr(prev_n_m, runs),
        leg_up_m=_arr(up_m, runs),
        last_nu=zeros.copy(),
        gust_ms=np.zeros((runs, 2)),
        mission=_arr(mission, runs, np.int64),
        wind_e_ms=zeros.copy(),
        wind_n_ms=zeros.copy(),
    )


def command_airspeed(state: VehicleState, frame: Airframe, tas_ms: ArrayLike) -> VehicleState:
    """DO_CHANGE_SPEED (airspeed, TAS) sent now to every run where ``tas_ms`` is not NaN; it
    reaches the autopilot ``command_delay_s`` later (link latency), is ignored there if outside
    the airspeed range, and then takes effect as the airframe's speed response says."""
    cmd = _arr(tas_ms, state.runs)
    send = np.isfinite(cmd)
    return replace(
        state,
        pending_ms=np.where(send, cmd, state.pending_ms),
        pending_at_s=np.where(send, state.t_s + frame.command_delay_s, state.pending_at_s),
    )


def set_current(state: VehicleState, cm: CompiledMissions, seq: ArrayLike) -> VehicleState:
    """DO_SET_MISSION_CURRENT to ``seq`` where ``seq >= 0`` (the release from a hold). The new
    leg starts at the current nav item's position (the loiter centre), as in ArduPlane."""
    target = _arr(seq, state.runs, np.int64)
    go = target >= 0
    nav = cm.next_nav[state.mission, np.minimum(np.maximum(state.item, 0), cm.item_count)]
    ce = item_at(cm, cm.east_m, state.mission, nav)
    cn = item_at(cm, cm.north_m, state.mission, nav)
    valid_nav = nav < cm.item_count
    item = np.where(go, target, state.item)
    prev_e = np.where(go & valid_nav, ce, state.prev_e_m)
    prev_n = np.where(go & valid_nav, cn, state.prev_n_m)
    started = go & (command_at(cm, state.mission, item) == CMD_NAV_WAYPOINT)
    prev_e, prev_n = start_leg(
        cm, state.mission, item, started, state.east_m, state.north_m, prev_e, prev_n
    )
    leg_up = np.where(go, state.up_m, state.leg_up_m)
    return replace(state, item=item, prev_e_m=prev_e, prev_n_m=prev_n, leg_up_m=leg_up)


def glide_target(
    east: FloatArray, north: FloatArray, prev_e: FloatArray, prev_n: FloatArray,
    te: FloatArray, tn: FloatArray, leg_up: FloatArray, tz: FloatArray, is_wp: NDArray[np.bool_],
) -> FloatArray:  # fmt: skip
    """The altitude target on a waypoint leg: ArduPlane's glide slope (``setup_alt_slope`` ->
    ``set_offset_altitude_location``, in AUTO above 20 m) moves it from the leg's start altitude
    to the waypoint's in proportion to the progress along the leg (``line_path_proportion``),
    so an aircraft released from a hold at another altitude reaches the route's only at A
    (as the whole-flight check's run-in assumes); elsewhere (loiters) the item's altitude.
    Until 2026-12-18 the simulation climbed to the waypoint's altitude at once: released from
    stacked holds, two run-ins met at one altitude that ArduPlane keeps apart."""
    le, ln = te - prev_e, tn - prev_n
    l2 = le * le + ln * ln
    prop = ((east - prev_e) * le + (north - prev_n) * ln) / np.where(l2 > 1e-12, l2, 1.0)
    prop = np.where(l2 > 1e-12, np.minimum(np.maximum(prop, 0.0), 1.0), 1.0)
    return np.where(is_wp, leg_up + (tz - leg_up) * prop, tz)


def l1_distance_m(frame: Airframe, groundspeed_ms: FloatArray) -> FloatArray:
    return frame.l1_damping * frame.l1_period_s * groundspeed_ms / math.pi


def step(
    state: VehicleState,
    cm: CompiledMissions,
    frame: Airframe,
    wind: Wind,
    rng: np.random.Generator | None = None,
    eas_to_tas: EasToTas = identity_eas_to_tas,
) -> VehicleState:
    """Every run one navigation tick later (see the module docstring for the order)."""
    dt = frame.dt_s
    t = state.t_s
    # 1. commands whose latency has passed; out-of-range ones are ignored, as ArduPlane does
    due = np.isfinite(state.pending_ms) & (state.pending_at_s <= t + 1e-9)
    ok = (
        due
        & (state.pending_ms >= frame.airspeed_min_ms)
        & (state.pending_ms <= frame.airspeed_max_ms)
    )
    demand = np.where(ok, state.pending_ms, state.demand_ms)
    pending = np.where(due, np.nan, state.pending_ms)
    pending_at = np.where(due, np.inf, state.pending_at_s)

    # wind felt now (mean of the band plus gusts)
    gust = state.gust_ms
    if rng is not None and wind.gust_sigma_ms > 0:
        gust = wind.gust_step(gust, dt, rng)
    we, wn = wind.mean_at(state.up_m)
    we = we + gust[:, 0]
    wn = wn + gust[:, 1]
    eas2tas = np.asarray(eas_to_tas(np.ones_like(state.up_m), state.up_m), dtype=float)
    k_air = frame.airspeed_scale * (
        eas2tas**frame.eas2tas_exponent if frame.eas2tas_exponent else 1.0
    )
    ge = k_air * state.tas_ms * np.cos(state.psi_rad) + we
    gn = k_air * state.tas_ms * np.sin(state.psi_rad) + wn
    gs = np.hypot(ge, gn)

    # 2. the executor
    done = tick(
        cm,
        state.mission,
        state.item,
        state.east_m,
        state.north_m,
        state.up_m,
        state.prev_e_m,
        state.prev_n_m,
        demand,
        l1_distance_m(frame, np.maximum(gs, 0.1)),
        frame.wp_radius_m,
        (frame.airspeed_min_ms, frame.airspeed_max_ms),
        eas_to_tas,
    )

    # 3. guidance towards the current nav item
    mission = state.mission
    nav = cm.next_nav[mission, np.minimum(np.maximum(done.item, 0), cm.item_count)]
    nav_cmd = command_at(cm, mission, nav)
    te = item_at(cm, cm.east_m, mission, nav)
    tn = item_at(cm, cm.north_m, mission, nav)
    tz = item_at(cm, cm.up_m, mission, nav)
    p3 = item_at(cm, cm.param3, mission, nav)
    is_wp = nav_cmd == CMD_NAV_WAYPOINT
    is_loiter = nav_cmd == CMD_NAV_LOITER_UNLIM
    home = ~is_wp & ~is_loiter  # RTL or the end of the mission: circle home
    ce = np.where(home, cm.home_east_m[mission], te)
    cn = np.where(home, cm.home_north_m[mission], tn)
    radius = np.where(is_loiter & (np.abs(p3) > 0), np.abs(p3), frame.loiter_radius_m)
    # ArduPlane circles the commanded radius scaled with the air's density (mission.loiter_radius)
    radius = arduplane_loiter_radius_m(
        radius, eas2tas, frame.loiter_lim_bank_deg, done.demand_tas / eas2tas
    )
    direction = np.where(is_loiter & (p3 < 0), -1.0, 1.0)
    # a new leg (its start moved: a waypoint reached, or started behind the aircraft) glides
    # from the altitude it started at
    new_leg = (done.prev_e != state.prev_e_m) | (done.prev_n != state.prev_n_m)
    leg_up = np.where(new_leg, state.up_m, state.leg_up_m)
    target_up = glide_target(
        state.east_m, state.north_m, done.prev_e, done.prev_n, te, tn, leg_up, tz, is_wp
    )
    target_up = np.where(home, state.up_m, target_up)

    yaw = math.pi / 2 - state.psi_rad  # compass yaw for the north-east guidance frame
    acc_wp, nu_wp = waypoint_accel(
        state.north_m, state.east_m, gn, ge, yaw, done.prev_n, done.prev_e, tn, te,
        state.last_nu, frame.l1_period_s, frame.l1_damping,
    )  # fmt: skip
    acc_lo, nu_lo = loiter_accel(
        state.north_m, state.east_m, gn, ge, yaw, cn, ce, radius, direction,
        state.last_nu, frame.l1_period_s, frame.l1_damping,
    )  # fmt: skip
    lat_acc = np.where(is_wp, acc_wp, acc_lo)
    last_nu = np.where(is_wp, nu_wp, nu_lo)

    # 4. kinematics
    roll = roll_step(frame, state.roll_rad, lat_acc, dt)
    tas, ramp = airspeed_step(frame, state.tas_ms, state.ramp_ms, done.demand_tas, dt)
    tas_mid = 0.5 * (tas + state.tas_ms)
    roll_mid = 0.5 * (roll + state.roll_rad)
    psi_dot = -G_MS2 * np.tan(roll_mid) / np.maximum(tas_mid, 1.0)  # right bank: clockwise
    psi_mid = state.psi_rad + 0.5 * psi_dot * dt
    east = state.east_m + (k_air * tas_mid * np.cos(psi_mid) + we) * dt
    north = state.north_m + (k_air * tas_mid * np.sin(psi_mid) + wn) * dt
    climb_max = frame.climb_rate_ms * dt
    climb = np.minimum(np.maximum(target_up - state.up_m, -climb_max), climb_max)
    psi = (state.psi_rad + psi_dot * dt + math.pi) % (2 * math.pi) - math.pi
    return VehicleState(
        t_s=t + dt,
        east_m=east,
        north_m=north,
        up_m=state.up_m + climb,
        psi_rad=psi,
        tas_ms=tas,
        roll_rad=roll,
        demand_ms=done.demand_tas,
        ramp_ms=ramp,
        pending_ms=pending,
        pending_at_s=pending_at,
        item=done.item,
        prev_e_m=done.prev_e,
        prev_n_m=done.prev_n,
        leg_up_m=leg_up,
        last_nu=last_nu,
        gust_ms=gust,
        mission=mission,
        wind_e_ms=we,
        wind_n_ms=wn,
        air_scale=k_air,
    )
