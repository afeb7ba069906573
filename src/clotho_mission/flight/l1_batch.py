"""The L1 release integration of :mod:`.release_model`, for many release legs at once (pure).

A release leg is a set of start states (e.g. the points round one hold circle) flown into one
target A, optionally tracking the line from ``track_from`` (the hold centre) to A. The time-step
loop is the same for every leg, so :func:`fly_legs` integrates all of them together: one numpy
operation per step for every state of every leg, not one per leg. The step count is what the
integration costs (about a hundred small array operations a step), so a fleet's run-ins cost about
as much as one aircraft's. Each state's arithmetic is the same operation for operation as when its
leg is flown alone, so the results are identical, and each leg's recorded track ends where its own
flight would have stopped (when its last state passed A).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import G0 as G_MS2  # standard gravity, one definition

FloatArray = NDArray[np.float64]

#: AP_L1_Control's indecision limit on |Nu| (0.9 pi)
INDECISION_NU = 0.9 * math.pi
#: _prevent_indecision acts only when the yaw is this far off the bearing to the target (12000 cd)
INDECISION_BEARING_RAD = math.radians(120.0)


class L1Tuning(Protocol):
    """What the integration reads of a :class:`.release_model.PursuitModel`."""

    @property
    def l1_period_s(self) -> float: ...
    @property
    def l1_damping(self) -> float: ...
    @property
    def bank_max_deg(self) -> float: ...
    @property
    def roll_tau_s(self) -> float: ...
    @property
    def lag_s(self) -> float: ...
    @property
    def dt_s(self) -> float: ...
    @property
    def max_time_s(self) -> float: ...
    @property
    def max_pursuit_rate(self) -> float: ...


@dataclass(frozen=True)
class SpeedRamp:
    """The airspeed after a DO_CHANGE_SPEED sent with the release (a hold flown faster than its
    run-in): the speed held for ``delay_s``, then ramped to ``to_ms`` at ``rate_ms2`` (the
    autopilot's delay model: :meth:`clotho_mission.mission.autopilot_speed.AutopilotSpeedModel.
    step_timing` gives both)."""

    to_ms: float
    delay_s: float
    rate_ms2: float

    def __post_init__(self) -> None:
        if not (self.to_ms > 0 and self.delay_s >= 0 and self.rate_ms2 > 0):
            raise ValueError("SpeedRamp: need to_ms > 0, delay_s >= 0, rate_ms2 > 0")


@dataclass(frozen=True)
class ReleaseLeg:
    """Start states (broadcast together, any shape; flattened) flown into ``target``; ``ramp``
    the airspeed change at the release (None: the speed is held)."""

    east_m: FloatArray | float
    north_m: FloatArray | float
    heading_rad: FloatArray | float
    speed_ms: FloatArray | float
    target: tuple[float, float]
    turn_rate0: FloatArray | float = 0.0
    track_from: tuple[float, float] | None = None
    ramp: SpeedRamp | None = None


def fly_legs(
    legs: Sequence[ReleaseLeg],
    model: L1Tuning,
    wind: tuple[float, float] = (0.0, 0.0),
    record: bool = False,
) -> list[tuple[FloatArray, FloatArray | None]]:
    """Per leg: (times to pass its target + ``model.lag_s`` (K,), positions (steps, K, 2) when
    ``record``, else None). Legs with and without ``track_from`` are flown in separate batches."""
    out: list[tuple[FloatArray, FloatArray | None]] = [(np.empty(0), None)] * len(legs)
    for tracking in (True, False):
        idx = [i for i, leg in enumerate(legs) if (leg.track_from is not None) == tracking]
        if idx:
            for i, res in zip(idx, _fly_batch([legs[i] for i in idx], model, wind, record)):
                out[i] = res
    return out


def _states(leg: ReleaseLeg) -> list[FloatArray]:
    arrays = np.broadcast_arrays(
        *(np.asarray(x, dtype=float)
          for x in (leg.east_m, leg.north_m, leg.heading_rad, leg.speed_ms, leg.turn_rate0))
    )  # fmt: skip
    return [x.astype(float).ravel().copy() for x in arrays]


def _fly_batch(
    legs: Sequence[ReleaseLeg], model: L1Tuning, wind: tuple[float, float], record: bool
) -> list[tuple[FloatArray, FloatArray | None]]:
    """One integration over every state of ``legs`` (all tracking a line, or none). A leg whose
    states have all passed drops out of the arrays (the others go on with fewer columns)."""
    states = [_states(leg) for leg in legs]
    sizes = [len(s[0]) for s in states]
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    tracking = legs[0].track_from is not None

    def per_state(values: Sequence[float]) -> FloatArray:
        return np.repeat(np.asarray(values, dtype=float), sizes)

    # every per-state array, compacted together when a leg drops out
    x: dict[str, NDArray[Any]] = {
        key: np.concatenate([s[j] for s in states])
        for j, key in enumerate(("e", "n", "psi", "v", "w"))
    }
    x["te"] = per_state([leg.target[0] for leg in legs])
    x["tn"] = per_state([leg.target[1] for leg in legs])
    if tracking:
        starts = [leg.track_from for leg in legs if leg.track_from is not None]
        ab = []
        for leg, (se, sn) in zip(legs, starts):
            length = math.hypot(leg.target[0] - se, leg.target[1] - sn)
            ab.append(((leg.target[0] - se) / length, (leg.target[1] - sn) / length))
        x["fe"], x["fn"] = per_state([s[0] for s in starts]), per_state([s[1] for s in starts])
        x["abe"], x["abn"] = per_state([a[0] for a in ab]), per_state([a[1] for a in ab])
    dt = model.dt_s
    we, wn = float(wind[0]), float(wind[1])
    still = we == 0.0 and wn == 0.0
    w_pursuit = model.max_pursuit_rate
    ramped = any(leg.ramp is not None for leg in legs)
    if ramped:  # per state: the ramp's end speed, delay and rate (a held speed: rate 0)
        ramps = [leg.ramp for leg in legs]
        x["v0"] = x["v"].copy()
        x["v_to"] = np.where(
            np.repeat([r is not None for r in ramps], sizes),
            per_state([r.to_ms if r else 0.0 for r in ramps]), x["v"])  # fmt: skip
        x["ramp_delay"] = per_state([r.delay_s if r else 0.0 for r in ramps])
        x["ramp_rate"] = per_state([r.rate_ms2 if r else 0.0 for r in ramps])
    x["v_floor"] = np.maximum(x["v"], 0.1)
    # the bank angle is the lagged state (the roll controller tracks a bank demand): from the
    # turn rate at the release, phi = atan(w V / g)
    x["phi"] = np.arctan(x["w"] * x["v_floor"] / G_MS2)
    bank_max = math.radians(model.bank_max_deg)
    l1_gain = model.l1_damping * model.l1_period_s
    # floors that cannot bind are skipped (the same values: rounding is monotonic): the ground
    # speed's 0.1 m/s when every airspeed is above 0.2 in still air (|(v cos, v sin)| >= v/sqrt 2),
    # L1's 0.1 m when L1 at the lowest ground speed (0.1) is already above it
    slowest = np.minimum(x["v"], x["v_to"]) if ramped else x["v"]
    fast_ground = still and bool(np.all(slowest > 0.2))
    fast_l1 = l1_gain * 0.1 / math.pi > 0.1
    # a passage is a local minimum closer than the pursuit's turn radius (three times that when
    # tracking a line, which the aircraft may still be joining when it passes A)
    fastest = np.maximum(x["v"], x["v_to"]) if ramped else x["v"]
    top = np.maximum(fastest + math.hypot(we, wn), 0.1)
    x["capture"] = np.maximum(top / w_pursuit, 5.0) * (1.0 if not tracking else 3.0)
    # the loiter's own Nu is about +-90 deg (tangent to the circle): no latch at the first step
    x["last_nu"] = np.zeros(len(x["e"]))
    x["far"] = np.zeros(len(x["e"]), dtype=bool)  # |last_nu| > INDECISION_NU
    alpha = 1.0 if model.roll_tau_s <= 0 else 1.0 - math.exp(-dt / model.roll_tau_s)
    result = np.full(len(x["e"]), np.nan)
    x["d_prev2"] = np.full(len(x["e"]), np.inf)
    x["d_prev"] = np.hypot(x["te"] - x["e"], x["tn"] - x["n"])
    x["active"] = np.ones(len(x["e"]), dtype=bool)
    x["cols"] = np.arange(len(x["e"]))  # each live column's index among all states
    # recorded positions: segments of steps with the same live columns
    segments: list[tuple[FloatArray, list[FloatArray], list[FloatArray]]] = []
    east_rows: list[FloatArray] = [x["e"]] if record else []
    north_rows: list[FloatArray] = [x["n"]] if record else []
    # the step after which each leg's last state passed (its own flight would stop there)
    done_at = [-1] * len(legs)
    steps = int(model.max_time_s / dt)
    half_pi, two_pi = math.pi / 2, 2 * math.pi
    k = 0
    e, n, psi, phi = x["e"], x["n"], x["psi"], x["phi"]
    for k in range(1, steps + 1):
        if ramped:  # the airspeed at the step's start, (k - 1) dt after the release
            step_v = x["v_to"] - x["v0"]
            moved = x["ramp_rate"] * np.maximum((k - 1) * dt - x["ramp_delay"], 0.0)
            x["v"] = x["v0"] + np.sign(step_v) * np.minimum(np.abs(step_v), moved)
            x["v_floor"] = np.maximum(x["v"], 0.1)
        v, te, tn, v_floor = x["v"], x["te"], x["tn"], x["v_floor"]
        # the ground velocity: L1 steers the ground course (in still air, the heading)
        cos_psi, sin_psi = np.cos(psi), np.sin(psi)
        if still:
            ground = np.hypot(v * cos_psi, v * sin_psi)
            if not fast_ground:
                ground = np.maximum(ground, 0.1)
            course, cos_c, sin_c = psi, cos_psi, sin_psi
        else:
            ge, gn = v * cos_psi + we, v * sin_psi + wn
            ground = np.maximum(np.hypot(ge, gn), 0.1)
            course = np.arctan2(gn, ge)
            cos_c, sin_c = np.cos(course), np.sin(course)
        if not tracking:
            bearing = np.arctan2(tn - n, te - e)
            nu = (bearing - course + math.pi) % two_pi - math.pi
        else:
            # L1's Nu (ENU: + = turn counter-clockwise) for the leg from (fe, fn) along (abe, abn)
            abe, abn = x["abe"], x["abn"]
            l1 = l1_gain * ground / math.pi
            ae, an = e - x["fe"], n - x["fn"]
            wpa = np.hypot(ae, an)
            along = ae * abe + an * abn
            # behind the leg's start by more than 45 deg and farther than L1: fly to it first
            to_start = (wpa > l1) & (along < -0.7071 * np.maximum(wpa, 1.0))
            nu2 = np.arctan2(cos_c * abn - sin_c * abe, cos_c * abe + sin_c * abn)
            xtrack = ae * abn - an * abe  # > 0: right of the track, turn left
            ratio = xtrack / (l1 if fast_l1 else np.maximum(l1, 0.1))
            nu1 = np.arcsin(np.minimum(np.maximum(ratio, -0.7071), 0.7071))
            # not wrapped: AP_L1_Control adds Nu1 (+-45 deg) to Nu2 (+-180 deg) as they are and
            # clamps the sum to +-90 deg, so an aircraft heading away from the track (|Nu2|
            # near 180 deg) turns the way Nu2 says even when the sum passes 180 deg (wrapped,
            # it turned the other way: the run-ins that turn back towards A, 3-8 s off)
            nu = nu1 + nu2
            if to_start.any():  # (rarely: only while a state is still behind the centre)
                nu_start = (np.arctan2(-an, -ae) - course + math.pi) % two_pi - math.pi
                nu = np.where(to_start, nu_start, nu)
        # AP_L1_Control::_prevent_indecision: pointing away (|Nu| > 0.9 pi now and before, and
        # the aircraft's heading (yaw: the air's) more than 120 deg off the bearing to the
        # target) and Nu changed sign: keep turning the way it was decided (the roll lag would
        # otherwise carry the aircraft across the flip and the turn would reverse). A kept Nu is
        # itself beyond the limit, so |last Nu| > 0.9 pi next step is this step's |Nu| > 0.9 pi.
        last_nu = x["last_nu"]
        far = np.abs(nu) > INDECISION_NU
        both_far = far & x["far"]
        if both_far.any():
            off = (np.arctan2(tn - n, te - e) - psi + math.pi) % two_pi - math.pi
            keep = both_far & (nu * last_nu < 0) & (np.abs(off) > INDECISION_BEARING_RAD)
            nu = np.where(keep, last_nu, nu)
        x["last_nu"], x["far"] = nu, far
        nu = np.minimum(np.maximum(nu, -half_pi), half_pi)
        # the lateral acceleration demand K_L1 V_g^2 / L1 sin(Nu) = (4 zeta pi / P) V_g sin(Nu),
        # the bank demand atan(a / g) within the roll limit, the bank lagged behind it, and the
        # coordinated turn's rate g tan(phi) / V_a
        phi_cmd = np.arctan(w_pursuit * ground * np.sin(nu) / G_MS2)
        phi_cmd = np.minimum(np.maximum(phi_cmd, -bank_max), bank_max)
        phi = phi + alpha * (phi_cmd - phi)
        w = G_MS2 * np.tan(phi) / v_floor
        # midpoint step of the unicycle (exact for a constant turn rate over dt, to O(dt^3)),
        # carried by the wind
        # (0.5 w) dt is 0.5 (w dt) exactly: halving is exact in binary
        turn = w * dt
        mid = psi + 0.5 * turn
        if still:  # adding the zero wind would change nothing but the sign of a zero
            e = e + (v * np.cos(mid)) * dt
            n = n + (v * np.sin(mid)) * dt
        else:
            e = e + (v * np.cos(mid) + we) * dt
            n = n + (v * np.sin(mid) + wn) * dt
        psi = psi + turn
        d = np.hypot(te - e, tn - n)
        if record:
            east_rows.append(e)
            north_rows.append(n)
        # the passage is the local minimum of the distance reached *on the way in* (closer than
        # the pursuit's own turn radius): moving away at first, before the turn, is not one
        d_prev, d_prev2, active = x["d_prev"], x["d_prev2"], x["active"]
        passed = active & (d > d_prev) & (d_prev < d_prev2) & (d_prev < x["capture"])
        if passed.any():
            # parabola through (k-2, k-1, k) distances: vertex offset from step k-1
            d0, d1, d2 = d_prev2[passed], d_prev[passed], d[passed]
            curvature = d0 - 2 * d1 + d2
            offset = np.where(
                curvature > 1e-12, 0.5 * (d0 - d2) / np.maximum(curvature, 1e-12), 0.0
            )
            cols = x["cols"]
            result[cols[passed]] = (k - 1 + np.minimum(np.maximum(offset, -1.0), 1.0)) * dt
            active = active & ~passed
            pending = np.zeros(len(bounds) - 1, dtype=bool)
            np.logical_or.at(pending, np.searchsorted(bounds, cols[active], side="right") - 1, True)
            finished = [g for g in range(len(legs)) if done_at[g] < 0 and not pending[g]]
            for g in finished:
                done_at[g] = k
            if not active.any():
                break
            if finished:  # drop the finished legs' columns
                keep = pending[np.searchsorted(bounds, cols, side="right") - 1]
                if record:
                    segments.append((cols, east_rows, north_rows))
                    east_rows, north_rows = [], []
                x.update(e=e, n=n, psi=psi, phi=phi, d_prev2=d, active=active)
                x = {key: value[keep] for key, value in x.items()}
                x["d_prev"], x["d_prev2"] = x["d_prev2"], x["d_prev"]
                e, n, psi, phi = x["e"], x["n"], x["psi"], x["phi"]
                continue
        x["d_prev2"], x["d_prev"], x["active"] = d_prev, d, active
    result = result + model.lag_s
    out: list[tuple[FloatArray, FloatArray | None]] = []
    if record:
        segments.append((x["cols"], east_rows, north_rows))
    stacked = [(cols, np.array(east), np.array(north)) for cols, east, north in segments if east]
    for g in range(len(legs)):
        lo, hi = int(bounds[g]), int(bounds[g + 1])
        track = None
        if record:
            rows = (done_at[g] if done_at[g] >= 0 else k) + 1
            parts = []
            for cols, east_a, north_a in stacked:
                a, b = np.searchsorted(cols, lo), np.searchsorted(cols, hi)
                if rows <= 0 or a == b:
                    break  # done (or dropped: every later segment is without it too)
                take = min(rows, len(east_a))
                parts.append(np.stack([east_a[:take, a:b], north_a[:take, a:b]], axis=2))
                rows -= take
            track = np.concatenate(parts, axis=0)
        out.append((result[lo:hi], track))
    return out
