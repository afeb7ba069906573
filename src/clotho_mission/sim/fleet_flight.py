"""Fly a fleet's missions in the simulation, with or without time-keeping (pure, deterministic).

Each vehicle is one run of the vectorised vehicle (:mod:`.vehicle`), flying its own mission from
its start point A at t = 0 (the instant its trajectory's t = 0 is), on the start heading at the
planned speed, with the leg into A starting at its hold centre as after a release. Time-keeping,
when on, runs every ``update_period_s``: progress along the planned path
(:mod:`clotho_mission.control.progress`, from the simulated position and ground velocity, as
GLOBAL_POSITION_INT gives them), the speed law (:mod:`clotho_mission.control.speed_law`) and,
with ``shared_clock``, the fleet clock (:mod:`clotho_mission.control.fleet_clock`); commands go to
the vehicle as DO_CHANGE_SPEED (true airspeed) with the airframe's latency. When a vehicle passes
a DO_CHANGE_SPEED item of its own mission, its controller re-sends at the next update.

Figures: each vehicle's arrival (the first crossing of B's finish line, interpolated within the
tick) against the plan, the closest 3-D distance of every pair from A to the last arrival, the
cross-track RMS, the commands sent and the clock's rate over time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clotho_mission.control import fleet_clock, progress, speed_law, wind_feed
from clotho_mission.geometry.path import Path
from clotho_mission.mission.items import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_WAYPOINT,
    MissionItem,
)
from clotho_mission.mission.values import SpeedSchedule
from clotho_mission.sim import vehicle
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.executor import EasToTas, ToEnu, compile_missions, identity_eas_to_tas
from clotho_mission.sim.wind import Wind
from clotho_mission.timing.trajectory import Trajectory

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class FlightSpec:
    """One vehicle's part: its mission, its planned path and trajectory, its airspeed range."""

    id: str
    items: tuple[MissionItem, ...]
    path: Path
    trajectory: Trajectory
    altitude_m: float
    tas_min_ms: float
    tas_max_ms: float
    #: the true airspeed at A (default: the trajectory's speed at t = 0, which is the airspeed
    #: only in still air; a plan in wind is in ground speed and commands another airspeed)
    tas_at_a_ms: float | None = None
    #: the mission's speed stretches as issued, the time-keeping's feed-forward (None: the
    #: trajectory's speed; control.keeper.ScheduleKeeper.feed_forward_ms)
    speed_schedule: SpeedSchedule | None = None

    @staticmethod
    def of(vehicle_plan: Any, tas_at_a_ms: float | None = None) -> FlightSpec:
        """The spec of a fleet plan's vehicle (formats.fleet_plan.VehiclePlan: its mission, path,
        trajectory, altitude and the aircraft's airspeed range)."""
        v = vehicle_plan
        return FlightSpec(
            v.id, v.mission.items, v.path, v.trajectory, v.altitude_m, v.aircraft.speed.min_ms,
            v.aircraft.speed.max_ms, tas_at_a_ms=tas_at_a_ms,
            speed_schedule=getattr(v.mission, "speed_schedule", None),
        )  # fmt: skip

    def feed_forward_ms(self, tau_s: float) -> float:
        """The speed along the path the time-keeping feeds forward at schedule time ``tau_s``."""
        if self.speed_schedule is None:
            return float(self.trajectory.v_at(tau_s))
        return float(self.speed_schedule.speed_at(tau_s))


@dataclass(frozen=True)
class KeepTime:
    """Time-keeping settings: the speed law's gains/limits beyond the airspeed range, the clock."""

    shared_clock: bool = False
    update_period_s: float = 0.5
    kp_per_s: float = 0.18
    ki_per_s2: float = 0.01
    accel_up_ms2: float = 1.2
    accel_down_ms2: float = 0.5
    min_change_ms: float = 0.25
    refresh_s: float = 5.0
    #: the feed-forward's wind triangle, as the keeper's: how far ahead (s) of the reference the
    #: wind's part of the deficit is taken (control.wind_feed; None: the measured deficit alone)
    turn_lead_s: float | None = wind_feed.TURN_LEAD_S
    clock: fleet_clock.ClockParams = field(default_factory=fleet_clock.ClockParams)


@dataclass(frozen=True, eq=False)
class Flown:
    ids: tuple[str, ...]
    t_s: FloatArray  # (T,)
    east_m: FloatArray  # (T, V)
    north_m: FloatArray
    up_m: FloatArray
    tas_ms: FloatArray
    rate: FloatArray  # (T,) the clock's rate (1 without a shared clock)
    arrival_s: FloatArray  # (V,) NaN: did not arrive
    planned_arrival_s: FloatArray
    commands_sent: NDArray[np.int64]  # (V,)
    crosstrack_rms_m: FloatArray  # (V,)
    pair_min_m: FloatArray  # (V, V) closest 3-D distance, A to the last arrival
    lag_s: float  # t - tau at the end (0 without a shared clock)

    @property
    def arrival_error_s(self) -> FloatArray:
        return self.arrival_s - self.planned_arrival_s

    @property
    def closest_pair(self) -> tuple[str, str, float]:
        v = len(self.ids)
        best = (self.ids[0], self.ids[0], math.inf)
        for i in range(v):
            for j in range(i + 1, v):
                if self.pair_min_m[i, j] < best[2]:
                    best = (self.ids[i], self.ids[j], float(self.pair_min_m[i, j]))
        return best


def start_item(items: Sequence[MissionItem]) -> tuple[int, int | None]:
    """(seq of the route's first waypoint, seq of the hold loiter before it or None)."""
    hold = None
    for item in items:
        if item.command == CMD_NAV_LOITER_UNLIM and hold is None:
            hold = item.seq
        elif item.command == CMD_NAV_WAYPOINT and item.seq > 0 and (hold is not None):
            return item.seq, hold
    for item in items:  # no hold: the first waypoint after home
        if item.command == CMD_NAV_WAYPOINT and item.seq > 0:
            return item.seq, None
    raise ValueError("the mission has no route waypoint")


def start_tas_ms(spec: FlightSpec, eas_to_tas: EasToTas = identity_eas_to_tas) -> float:
    """The true airspeed a vehicle flies at A: ``spec.tas_at_a_ms`` if given, else the mission's
    DO_CHANGE_SPEED in force there (the last one before A, in the autopilot's convention,
    converted at the route altitude), else the trajectory's speed at A (the airspeed only in
    still air: a plan in wind is in ground speed). Starting a plan made in a tailwind at its
    ground speed flew paper case 3's uav1 6 m/s too fast until its next speed item, 13 s early."""
    if spec.tas_at_a_ms is not None:
        return float(spec.tas_at_a_ms)
    a_seq, _ = start_item(spec.items)
    before = [i for i in spec.items if i.command == CMD_DO_CHANGE_SPEED and i.seq < a_seq]
    if before and before[-1].param2 > 0:
        return float(np.asarray(eas_to_tas(before[-1].param2, spec.altitude_m)))
    return float(spec.trajectory.v_at(0.0))


def fly(
    specs: Sequence[FlightSpec],
    frame: ToEnu,
    airframe: Airframe,
    wind: Wind,
    keep: KeepTime | None = None,
    *,
    seed: int = 0,
    extra_s: float = 120.0,
    eas_to_tas: EasToTas = identity_eas_to_tas,
) -> Flown:
    """Fly every vehicle from A at t = 0 until all have passed B (or the plan's last arrival +
    ``extra_s``). ``eas_to_tas`` converts the missions' DO_CHANGE_SPEED values (ArduPlane's are
    EAS) at an altitude above home; the controller's commands are true airspeed."""
    n = len(specs)
    cm = compile_missions([s.items for s in specs], frame)
    starts = [start_item(s.items) for s in specs]
    pos0 = [s.path.start_pose for s in specs]
    prev = [
        (cm.east_m[i, h], cm.north_m[i, h]) if h is not None else (pos0[i][0], pos0[i][1])
        for i, (_, h) in enumerate(starts)
    ]
    state = vehicle.initial_state(
        n,
        east_m=[p[0] for p in pos0],
        north_m=[p[1] for p in pos0],
        up_m=[s.altitude_m for s in specs],
        psi_rad=[p[2] for p in pos0],
        tas_ms=[start_tas_ms(s, eas_to_tas) for s in specs],
        item=[a for a, _ in starts],
        prev_e_m=[p[0] for p in prev],
        prev_n_m=[p[1] for p in prev],
        mission=np.arange(n),
    )
    we0, wn0 = wind.mean_at(state.up_m)  # telemetry at t = 0 already knows the wind
    state = replace(state, wind_e_ms=we0, wind_n_ms=wn0)
    rng = np.random.default_rng(seed)
    tracks = [progress.PathTrack.from_path(s.path) for s in specs]
    lengths = np.array([s.path.length_m for s in specs])
    planned = np.array([s.trajectory.arrival_s for s in specs])
    end_e = np.array([s.path.end_pose[0] for s in specs])
    end_n = np.array([s.path.end_pose[1] for s in specs])
    end_h = np.array([s.path.end_pose[2] for s in specs])
    s_est = np.zeros(n)

    law_p = None
    law = speed_law.SpeedLawState.initial(n)
    clock = fleet_clock.ClockState.start()
    if keep is not None:
        lo, hi = specs[0].tas_min_ms, specs[0].tas_max_ms
        if any((s.tas_min_ms, s.tas_max_ms) != (lo, hi) for s in specs):
            raise ValueError("fly: time-keeping needs one airspeed range for the fleet")
        law_p = speed_law.SpeedLawParams(
            lo, hi, keep.kp_per_s, keep.ki_per_s2, keep.accel_up_ms2, keep.accel_down_ms2,
            min_change_ms=keep.min_change_ms, refresh_s=keep.refresh_s,
        )  # fmt: skip
    next_update = 0.0
    sent = np.zeros(n, dtype=np.int64)
    arrival = np.full(n, np.nan)
    finish_prev = np.full(n, -np.inf)
    xt2 = np.zeros(n)
    xt_count = np.zeros(n)
    log_t: list[float] = []
    log_e: list[FloatArray] = []
    log_n: list[FloatArray] = []
    log_u: list[FloatArray] = []
    log_v: list[FloatArray] = []
    log_r: list[float] = []
    last_item = state.item.copy()
    horizon = float(np.max(planned)) + extra_s
    dt = airframe.dt_s

    while True:
        t = state.t_s
        ge, gn = state.ground_velocity
        on_route = np.isnan(arrival)
        if t + 1e-9 >= next_update:  # progress (and time-keeping) at the telemetry rate
            next_update = t + (keep.update_period_s if keep is not None else 0.5)
            prog = []
            for i in range(n):
                p = progress.estimate(tracks[i], state.east_m[i], state.north_m[i], s_est[i])
                prog.append(p)
                s_est[i] = float(p.s_m[0])
                if on_route[i]:
                    xt2[i] += float(p.offset_m[0]) ** 2
                    xt_count[i] += 1
        else:
            prog = []

        if keep is not None and law_p is not None and prog:
            along = np.array([float(prog[i].along(ge[i], gn[i])[0]) for i in range(n)])
            wind_speed = np.hypot(state.wind_e_ms, state.wind_n_ms)
            if keep.shared_clock:
                tau_now = fleet_clock.advance(clock, t).tau_s
                e_tau = np.array([float(s.trajectory.s_at(tau_now)) for s in specs]) - s_est
                v_tau = np.array([float(s.trajectory.v_at(tau_now)) for s in specs])
                deficit = np.where(
                    np.isfinite(law.deficit_ms), law.deficit_ms, state.tas_ms - along
                )
                g_min, g_max = speed_law.ground_speed_bounds_ms(
                    law_p, state.tas_ms, deficit, wind_speed
                )
                report = fleet_clock.update(
                    keep.clock, clock, t, e_tau, v_tau, g_min, g_max, float(np.max(planned)),
                    active=on_route & (s_est < lengths - 1),
                )  # fmt: skip
                clock = report.state
            tau, rate = (clock.tau_s, clock.rate) if keep.shared_clock else (t, 1.0)
            s_ref = np.array([float(s.trajectory.s_at(tau)) for s in specs])
            v_ref = np.array([s.feed_forward_ms(tau) for s in specs]) * rate
            v_plan = np.array([float(s.trajectory.v_at(tau)) for s in specs]) * rate
            # past B the reference stays at B: the schedule is over, hold the last command
            passed_do = _passed_speed_item(cm.command, last_item, state.item)
            law = speed_law.forget_sent(law, passed_do)
            model_now = model_ahead = gain = None
            if keep.turn_lead_s is not None:  # the keeper's wind feed (control.wind_feed)
                model_now, model_ahead, gain = (np.full(n, np.nan) for _ in range(3))
                for i in range(n):
                    wind_i = (float(state.wind_e_ms[i]), float(state.wind_n_ms[i]))
                    now_i, ahead_i, gain_i = wind_feed.model_deficits_ms(
                        tracks[i], s_est[i], state.tas_ms[i], s_ref[i], v_ref[i], wind_i,
                        keep.turn_lead_s,
                    )  # fmt: skip
                    model_now[i], model_ahead[i], gain[i] = float(now_i), float(ahead_i), float(gain_i)
            out = speed_law.step(
                law_p, law,
                speed_law.Measurement(s_est, along, state.tas_ms, wind_speed, model_now),
                speed_law.Reference(s_ref, v_ref, v_plan, model_ahead, gain), t,
            )  # fmt: skip
            send = np.where(on_route, out.send_ms, np.nan)
            law = out.state
            sent += np.isfinite(send)
            state = vehicle.command_airspeed(state, airframe, send)
            last_item = state.item.copy()

        log_t.append(t)
        log_e.append(state.east_m.copy())
        log_n.append(state.north_m.copy())
        log_u.append(state.up_m.copy())
        log_v.append(state.tas_ms.copy())
        log_r.append(clock.rate if keep is not None and keep.shared_clock else 1.0)

        # B's finish line
        f = (state.east_m - end_e) * np.cos(end_h) + (state.north_m - end_n) * np.sin(end_h)
        near_end = s_est > lengths - 150.0
        cross = np.isnan(arrival) & near_end & (f >= 0) & np.isfinite(finish_prev)
        before = np.where(np.isfinite(finish_prev), finish_prev, 0.0)
        frac = np.where(cross, -before / np.maximum(f - before, 1e-9), 0.0)
        arrival = np.where(cross, t - dt + np.clip(frac, 0, 1) * dt, arrival)
        finish_prev = np.where(near_end, f, -np.inf)
        if (not np.any(np.isnan(arrival))) or t > horizon:
            break
        state = vehicle.step(state, cm, airframe, wind, rng, eas_to_tas)

    t_arr = np.asarray(log_t)
    e_arr, n_arr, u_arr = (np.asarray(x) for x in (log_e, log_n, log_u))
    until = np.nanmax(arrival) if np.any(np.isfinite(arrival)) else t_arr[-1]
    span = t_arr <= until + 1e-9
    pair = np.full((n, n), np.inf)
    for i in range(n):
        for j in range(i + 1, n):
            d = np.sqrt(
                (e_arr[span, i] - e_arr[span, j]) ** 2
                + (n_arr[span, i] - n_arr[span, j]) ** 2
                + (u_arr[span, i] - u_arr[span, j]) ** 2
            )
            pair[i, j] = pair[j, i] = float(np.min(d))
    return Flown(
        ids=tuple(s.id for s in specs),
        t_s=t_arr,
        east_m=e_arr,
        north_m=n_arr,
        up_m=u_arr,
        tas_ms=np.asarray(log_v),
        rate=np.asarray(log_r),
        arrival_s=arrival,
        planned_arrival_s=planned,
        commands_sent=sent,
        crosstrack_rms_m=np.sqrt(xt2 / np.maximum(xt_count, 1)),
        pair_min_m=pair,
        lag_s=(clock.t_s - clock.tau_s) if keep is not None and keep.shared_clock else 0.0,
    )


def _passed_speed_item(
    command: NDArray[np.int64], before: NDArray[np.int64], after: NDArray[np.int64]
) -> NDArray[np.bool_]:
    """Per run: did the current item pass a DO_CHANGE_SPEED between ``before`` and ``after``?"""
    out = np.zeros(len(before), dtype=bool)
    k_count = command.shape[1]
    for i in range(len(before)):
        lo, hi = int(before[i]), min(int(after[i]), k_count)
        out[i] = bool(np.any(command[i, lo:hi] == CMD_DO_CHANGE_SPEED))
    return out
