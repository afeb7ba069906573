"""The time-keeping airspeed controller: a pure function of (state, measurement, reference, t).

The law (per vehicle; arrays of shape (runs,) work as well as floats)::

    e    = s_ref - s                      schedule error along the path (m, + = behind)
    d    = lowpass(TAS - v_ground_along)  the "wind deficit": headwind plus crab losses (m/s)
    e_p  = e - (v_ground_along - v_plan) H   the error when a command sent now takes effect
    u    = v_ref + d + kp e_p + ki I      feed-forward + PI,  I = integral of e dt
    c    = clip(u, tas_min, tas_max)      saturation at the vehicle's airspeed range
    cmd  = c rate-limited to +accel_up / -accel_down (m/s^2) from the previous command
    send cmd only if it moved >= min_change_ms from the last sent value, or refresh_s passed

Why each part:

- Feed-forward ``v_ref + d``: the plan's speed is a ground speed along the path (``v_ref`` is
  ds_ref/dt, the planned speed times the fleet clock's rate); the airspeed that gives it is that
  plus the deficit, measured as TAS minus the ground velocity's along-path component (VFR_HUD /
  GLOBAL_POSITION_INT). To first order this is the headwind component plus the crab-angle loss in
  a crosswind, with no wind vector needed. Low-passed (``deficit_tau_s``) so gusts and turn
  transients do not reach the command. Where the wind vector is known (``model_deficit_ms`` of
  the measurement and the reference: :mod:`.wind_feed`), only what the wind triangle leaves
  unexplained is low-passed and the triangle's part is taken where the command will act, so a
  turn through the wind is fed forward instead of lagged; the PI terms are then scaled by the
  triangle's airspeed per ground speed (``Reference.airspeed_per_ground``).
- PI on ``e``: with the feed-forward, the along-track error obeys e' = -(TAS - TAS_ff), the
  airspeed loop is nearly a unit gain, and the closed loop is e'' + kp e' + ki e = 0:
  ``omega_n = sqrt(ki)``, ``zeta = kp / (2 omega_n)``. Gains: omega_n = 0.1 rad/s, zeta = 0.9
  (kp = 0.18 1/s, ki = 0.01 1/s^2). The airspeed response (TECS ramp, a 1-2 s lag, a few tenths
  of a second of command latency) has a bandwidth of about 0.5 rad/s; keeping the position loop
  five times slower leaves it ~10 deg of phase, so the lag barely matters. A 1 s schedule error
  at 18 m/s asks for kp * 18 = 3.2 m/s, which the ramp delivers in 3-7 s, faster than the loop's
  time constant 1 / (zeta omega_n) = 11 s, so the rate limit rarely binds in normal tracking. The
  integral removes what the feed-forward misses (a deficit that changes along the path, a
  commanded-vs-flown airspeed bias).
- The predicted error ``e_p``: the airframe answers a command only after a delay, 0.5 s
  speeding up and 2.7 s slowing down for ArduPlane (:mod:`clotho_mission.mission.
  autopilot_speed`, fitted to SITL), and until then it keeps its speed whatever is sent; so the
  law acts on the error it will have by then, ``e - (v_g - v_plan) H``, with ``H`` the delay of
  the change that would undo the present mismatch (slowing when it flies faster than the plan,
  speeding up when slower) and ``v_plan`` the plan's own speed now (the trajectory's, not the
  led feed-forward: the mission's led items change the feed before the plan's speed changes).
  This is the dead-time predictor of a Smith predictor with the present mismatch held over the
  delay; it adds damping ``kp H`` exactly where the airframe is slow to answer. Without it, in
  ArduPlane SITL (10 aircraft, 10 m/s from 0), an aircraft 9.6 m behind during one of the plan's
  speed-ups was sped past the plan by 3.5 m/s, and with the slow-down's delay and TECS's
  0.45 m/s^2 it was 25.7 m ahead 12 s later (two aircraft swung +-19..29 m, 16.4-21.4 m apart
  where the plan had 33-42 m).
- Saturation: never command outside [tas_min, tas_max] (ArduPlane ignores a DO_CHANGE_SPEED
  outside AIRSPEED_MIN..MAX; the plan's own range is usually narrower).
- Rate limit: the airframe cannot follow faster (TECS ramps its demand at about +1.2 / -0.5
  m/s^2 near 20 m/s); limiting the command the same way keeps the controller's idea of the
  command equal to what the aircraft is doing, so a big error does not produce a step the
  aircraft overshoots with, and a deadbanded send is never far ahead of the aircraft.
- A braking bound: a speed excess dv over the feed-forward must be taken back before the error
  closes; slowing at ``accel_down`` after the response lag tau covers ``dv tau + dv^2/(2 a)``,
  so ``dv <= a (sqrt(tau^2 + 2 e / a) - tau)`` (and the same for a deficit with
  ``accel_up``), plus 0.5 m/s of room for the integral's steady corrections. Without it the
  asymmetric airframe (it speeds up 2.4 times faster than it slows down) overshoots: 40 m
  behind became 15 m ahead; with it the overshoot is a few metres.
- Anti-windup by conditional integration (clamping): the integral stops whenever the command is
  held by the saturation, the rate limit or the braking bound and the error pushes further
  the same way; it
  resumes as soon as the error turns. Chosen over back-calculation because the limits are known
  exactly here (they are ours, not measured), so clamping is exact and needs no extra tracking
  gain to tune; the integral is also bounded to what the whole airspeed range could use
  (``|ki I| <= tas_max - tas_min``). A vehicle that was held saturated for minutes comes off the
  limit as soon as it catches up, without an overshoot from a stored integral.
- A wind floor: with an airspeed below the wind speed an aircraft cannot hold every track
  direction (in a turn or a crosswind it is blown off its path: seen in the simulation, a
  vehicle ahead of schedule in a 10 m/s tailwind slowed to 6 m/s and drifted 70 m off its final
  turn). When the wind speed is known the lower bound is ``max(tas_min, wind + 1 m/s)``.
- Deadband: DO_CHANGE_SPEED is a COMMAND_LONG each (acknowledged, over a shared radio); a value is
  sent only when it moved by ``min_change_ms`` (0.25 m/s: below ArduPlane's airspeed sensor
  noise, and at 18 m/s a 0.25 m/s bias drifts 1 s in 72 s, which the next send corrects), or,
  if it moved at all, after ``refresh_s``. At most one command per ``min_interval_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clotho_mission.mission.autopilot_speed import ARDUPLANE_DELAY_DOWN_S, ARDUPLANE_DELAY_UP_S

FloatArray = NDArray[np.float64]

#: the smallest PI scaling taken from the wind triangle (``Reference.airspeed_per_ground``)
MIN_AIRSPEED_PER_GROUND = 0.25


@dataclass(frozen=True)
class SpeedLawParams:
    """Limits (true airspeed, m/s; accelerations m/s^2) and gains of the controller."""

    tas_min_ms: float
    tas_max_ms: float
    kp_per_s: float = 0.18
    ki_per_s2: float = 0.01
    accel_up_ms2: float = 1.2
    accel_down_ms2: float = 0.5
    deficit_tau_s: float = 5.0
    min_change_ms: float = 0.25
    refresh_s: float = 5.0
    min_interval_s: float = 0.5
    wind_floor_margin_ms: float = 1.0
    response_lag_s: float = 2.0  # the airframe's airspeed lag plus the command latency
    #: the predictor's horizon (s): the delay before the airframe starts speeding up / slowing
    #: down after a command (ArduPlane's, mission.autopilot_speed); 0 turns the predictor off
    predict_up_s: float = ARDUPLANE_DELAY_UP_S
    predict_down_s: float = ARDUPLANE_DELAY_DOWN_S

    def __post_init__(self) -> None:
        if not 0 < self.tas_min_ms < self.tas_max_ms:
            raise ValueError("speed law: need 0 < tas_min_ms < tas_max_ms")
        if self.kp_per_s < 0 or self.ki_per_s2 < 0:
            raise ValueError("speed law: gains must be >= 0")
        if self.accel_up_ms2 <= 0 or self.accel_down_ms2 <= 0:
            raise ValueError("speed law: acceleration bounds must be positive")
        if self.predict_up_s < 0 or self.predict_down_s < 0:
            raise ValueError("speed law: the predictor's horizons must be >= 0")

    @staticmethod
    def for_bandwidth(
        tas_min_ms: float, tas_max_ms: float, omega_rad_s: float = 0.1, zeta: float = 0.9, **kw: Any
    ) -> SpeedLawParams:
        """Gains from the closed loop's natural frequency and damping (see the module doc)."""
        return SpeedLawParams(
            tas_min_ms, tas_max_ms, kp_per_s=2 * zeta * omega_rad_s, ki_per_s2=omega_rad_s**2, **kw
        )


@dataclass(frozen=True, eq=False)
class SpeedLawState:
    """What the controller remembers (arrays of shape (runs,); NaN ``t_s`` = never updated)."""

    t_s: FloatArray
    integral_ms: FloatArray  # integral of e dt (m s)
    deficit_ms: FloatArray
    command_ms: FloatArray  # the rate-limited command (what the aircraft is being led to)
    sent_ms: FloatArray  # last value sent (NaN: none yet)
    sent_t_s: FloatArray
    #: the low-passed deficit the wind triangle does not explain (None: no wind model given)
    residual_ms: FloatArray | None = None

    @staticmethod
    def initial(runs: int = 1) -> SpeedLawState:
        nan = np.full(runs, np.nan)
        return SpeedLawState(nan.copy(), np.zeros(runs), nan.copy(), nan.copy(), nan.copy(), nan)


@dataclass(frozen=True, eq=False)
class Measurement:
    """Per run: arc length along the path (m), ground velocity along the path and TAS (m/s);
    optionally the wind speed (m/s, e.g. ArduPlane's WIND message), which raises the floor."""

    s_m: ArrayLike
    ground_along_ms: ArrayLike
    tas_ms: ArrayLike
    wind_speed_ms: ArrayLike | None = None
    #: the wind triangle's deficit where the vehicle flies now (TAS less the ground speed it
    #: gives along the path's heading there in the measured wind, ``TAS - geometry.wind.
    #: ground_speed_ms``)
    model_deficit_ms: ArrayLike | None = None


@dataclass(frozen=True, eq=False)
class Reference:
    """Per run: where the schedule says the vehicle is (m), the speed fed forward (m/s: the
    mission's led stretch, or the plan's speed) and the plan's own speed now (``v_plan_ms``,
    m/s, for the predictor; None: no predictor, the law acts on the error as it is)."""

    s_m: ArrayLike
    v_ms: ArrayLike
    v_plan_ms: ArrayLike | None = None
    #: the wind triangle's deficit where a command sent now takes effect (the path's heading
    #: there: ``geometry.wind.airspeed_for_ms(v_ms, ...) - v_ms``); with ``Measurement.model_deficit_ms`` the
    #: feed-forward anticipates a turn's change of wind component instead of lagging it
    model_deficit_ms: ArrayLike | None = None
    #: d(airspeed) / d(ground speed along the path) there (the wind triangle's, in (0, 1]: in a
    #: crosswind one m/s of airspeed gives more than one over the ground); scales the PI terms
    #: (None: 1)
    airspeed_per_ground: ArrayLike | None = None


@dataclass(frozen=True, eq=False)
class Output:
    """The new state, the command to send now (NaN: none) and figures for a status table."""

    state: SpeedLawState
    send_ms: FloatArray
    error_m: FloatArray
    saturated: NDArray[np.bool_]  # the unsaturated law is outside the airspeed range
    floor_ms: FloatArray  # the lower bound used: tas_min, or raised by the wind


def floor_ms(p: SpeedLawParams, wind_speed_ms: ArrayLike | None) -> FloatArray:
    """The lowest TAS the law commands: the range's, raised to wind + margin when the wind speed
    is known (the wind floor above); the fleet clock must count on this, not the range."""
    if wind_speed_ms is None:
        return np.asarray(p.tas_min_ms, dtype=float)
    wind = np.asarray(wind_speed_ms, dtype=float)
    return np.minimum(np.maximum(p.tas_min_ms, wind + p.wind_floor_margin_ms), p.tas_max_ms)


def ground_speed_at_ms(
    airspeed_ms: ArrayLike,
    tas_ms: ArrayLike,
    deficit_ms: ArrayLike,
    wind_speed_ms: ArrayLike | None,
) -> FloatArray:
    """The along-path ground speed that ``airspeed_ms`` would give where the vehicle flies now
    (TAS ``tas_ms``, along-path ground speed ``tas - deficit``), for the fleet clock's bounds.

    With the wind speed W known, by the wind triangle: the vehicle holds its path, so
    ``TAS^2 = (V_g - w_par)^2 + w_perp^2`` with ``w_par^2 + w_perp^2 = W^2`` gives the wind
    along the path ``w_par = (V_g^2 + W^2 - TAS^2) / (2 V_g)``, and airspeed A gives
    ``w_par + sqrt(A^2 - w_perp^2)``. The deficit alone (``A - deficit``) is exact only along
    the wind: in a crosswind it changes with the airspeed (10 m/s across the path: 4.2 m/s at
    14 m/s TAS, 6.4 at 11), so a vehicle flying fast was thought unable to slow to a planned
    4.6 m/s at its floor, and the clock hastened a 10-aircraft fleet by 10-20 % (simulated).
    Without the wind speed, or where the measurement does not fit it (|w_par| > W, or under
    1 m/s over the ground), the deficit's line."""
    a = np.asarray(airspeed_ms, dtype=float)
    tas = np.asarray(tas_ms, dtype=float)
    d = np.asarray(deficit_ms, dtype=float)
    linear = a - d
    if wind_speed_ms is None:
        return np.asarray(linear, dtype=float)
    w = np.asarray(wind_speed_ms, dtype=float)
    vg = tas - d
    fits = (w > 0) & (vg > 1.0)
    vg_safe = np.where(fits, vg, 1.0)
    w_par = (vg_safe**2 + w**2 - tas**2) / (2.0 * vg_safe)
    fits &= np.abs(w_par) <= w
    w_perp2 = np.where(fits, w**2 - w_par**2, 0.0)
    triangle = w_par + np.sqrt(np.maximum(a**2 - w_perp2, 0.0))
    return np.asarray(np.where(fits, triangle, linear), dtype=float)


def ground_speed_bounds_ms(
    p: SpeedLawParams, tas_ms: ArrayLike, deficit_ms: ArrayLike, wind_speed_ms: ArrayLike | None
) -> tuple[FloatArray, FloatArray]:
    """The slowest and fastest along-path ground speeds the law can give now: its floor
    (:func:`floor_ms`) and the range's top through :func:`ground_speed_at_ms`."""
    lo = ground_speed_at_ms(floor_ms(p, wind_speed_ms), tas_ms, deficit_ms, wind_speed_ms)
    hi = ground_speed_at_ms(p.tas_max_ms, tas_ms, deficit_ms, wind_speed_ms)
    return lo, hi


def step(
    p: SpeedLawParams, st: SpeedLawState, meas: Measurement, ref: Reference, t_s: float
) -> Output:
    """One update at time ``t_s`` (any rate; the law integrates over the elapsed time)."""
    s = np.atleast_1d(np.asarray(meas.s_m, dtype=float))
    runs = len(st.t_s)
    s = np.broadcast_to(s, (runs,))
    g_along = np.broadcast_to(np.asarray(meas.ground_along_ms, dtype=float), (runs,))
    tas = np.broadcast_to(np.asarray(meas.tas_ms, dtype=float), (runs,))
    s_ref = np.broadcast_to(np.asarray(ref.s_m, dtype=float), (runs,))
    v_ref = np.broadcast_to(np.asarray(ref.v_ms, dtype=float), (runs,))

    floor = np.broadcast_to(floor_ms(p, meas.wind_speed_ms), (runs,))
    first = ~np.isfinite(st.t_s)
    dt = np.where(first, 0.0, np.maximum(t_s - np.where(first, t_s, st.t_s), 0.0))
    error = s_ref - s
    # the error when a command sent now takes effect (module docstring: the predictor); none
    # without the plan's speed (the run-in's reference is a line, not the plan's profile)
    predicted = error
    if ref.v_plan_ms is not None:
        mismatch = g_along - np.broadcast_to(np.asarray(ref.v_plan_ms, dtype=float), (runs,))
        horizon = np.where(mismatch > 0.0, p.predict_down_s, p.predict_up_s)
        predicted = error - mismatch * horizon

    raw_deficit = tas - g_along
    alpha = 1.0 - np.exp(-dt / p.deficit_tau_s)
    residual = None
    if meas.model_deficit_ms is not None and ref.model_deficit_ms is not None:
        # only what the wind triangle leaves unexplained is low-passed; the wind's part is
        # taken where the command will act (a turn changes it faster than the low pass)
        now = np.broadcast_to(np.asarray(meas.model_deficit_ms, dtype=float), (runs,))
        ahead = np.broadcast_to(np.asarray(ref.model_deficit_ms, dtype=float), (runs,))
        known = np.isfinite(now) & np.isfinite(ahead)
        raw_res = raw_deficit - np.where(known, now, 0.0)
        before = st.residual_ms if st.residual_ms is not None else np.full(runs, np.nan)
        # the first time (at A, after the run-in): from the low-passed deficit so far, not from
        # one raw sample
        before = np.where(
            np.isfinite(before) | first, before, st.deficit_ms - np.where(known, now, 0.0)
        )
        start = first | ~np.isfinite(before)
        residual = np.where(start, raw_res, before + (raw_res - np.where(start, 0.0, before)) * alpha)
        deficit = np.where(known, residual + now, residual)
        feed_deficit = np.where(known, residual + ahead, residual)
    else:
        deficit = np.where(first, raw_deficit, st.deficit_ms + (raw_deficit - st.deficit_ms) * alpha)
        feed_deficit = deficit
    previous = np.where(first | ~np.isfinite(st.command_ms), tas, st.command_ms)

    feed = v_ref + feed_deficit
    # what the airframe can take back before the error closes: an excess dv, removed at the
    # opposite acceleration after the response lag, covers dv tau + dv^2 / (2 a) <= |e|
    tau = p.response_lag_s
    excess_up = p.accel_down_ms2 * (
        np.sqrt(tau * tau + 2.0 * np.maximum(predicted, 0.0) / p.accel_down_ms2) - tau
    )
    excess_down = p.accel_up_ms2 * (
        np.sqrt(tau * tau + 2.0 * np.maximum(-predicted, 0.0) / p.accel_up_ms2) - tau
    )

    gain = (
        np.ones(runs)
        if ref.airspeed_per_ground is None
        else np.clip(
            np.nan_to_num(np.broadcast_to(np.asarray(ref.airspeed_per_ground, dtype=float), (runs,)), nan=1.0),
            MIN_AIRSPEED_PER_GROUND, 1.0,
        )
    )  # fmt: skip

    def law(integral: FloatArray) -> FloatArray:
        u = feed + gain * (p.kp_per_s * predicted + p.ki_per_s2 * integral)
        return np.clip(u, feed - excess_down - 0.5, feed + excess_up + 0.5)

    trial_i = st.integral_ms + error * dt
    span = p.tas_max_ms - p.tas_min_ms
    if p.ki_per_s2 > 0:
        trial_i = np.clip(trial_i, -span / p.ki_per_s2, span / p.ki_per_s2)
    u_trial = law(trial_i)
    lo = np.maximum(floor, previous - p.accel_down_ms2 * dt)
    hi = np.minimum(p.tas_max_ms, previous + p.accel_up_ms2 * dt)
    pi_trial = feed + gain * (p.kp_per_s * predicted + p.ki_per_s2 * trial_i)
    held_up = ((u_trial > hi) | (pi_trial > u_trial)) & (error > 0)
    held_down = ((u_trial < lo) | (pi_trial < u_trial)) & (error < 0)
    integral = np.where(held_up | held_down, st.integral_ms, trial_i)
    u = law(integral)
    saturated = (u > p.tas_max_ms) | (u < floor)
    command = np.clip(np.clip(u, lo, hi), floor, p.tas_max_ms)

    never = ~np.isfinite(st.sent_ms)
    since = np.where(never, np.inf, t_s - np.where(never, 0.0, st.sent_t_s))
    change = np.where(never, np.inf, np.abs(command - np.where(never, 0.0, st.sent_ms)))
    send = (since >= p.min_interval_s) & (
        (change >= p.min_change_ms) | ((since >= p.refresh_s) & (change >= 0.01))
    )
    send_ms = np.where(send, command, np.nan)
    new = SpeedLawState(
        t_s=np.full(runs, float(t_s)),
        integral_ms=integral,
        deficit_ms=deficit,
        command_ms=command,
        sent_ms=np.where(send, command, st.sent_ms),
        sent_t_s=np.where(send, float(t_s), st.sent_t_s),
        residual_ms=residual if residual is not None else st.residual_ms,  # kept over a gap
    )
    return Output(new, send_ms, error, saturated, floor)


def forget_sent(st: SpeedLawState, mask: ArrayLike) -> SpeedLawState:
    """Where ``mask``: the vehicle's demand was changed by someone else (a DO_CHANGE_SPEED item
    of its mission, a pilot); the next step sends the command whatever the deadband says."""
    m = np.broadcast_to(np.asarray(mask, dtype=bool), st.sent_ms.shape)
    return SpeedLawState(
        st.t_s,
        st.integral_ms,
        st.deficit_ms,
        st.command_ms,
        np.where(m, np.nan, st.sent_ms),
        np.where(m, np.nan, st.sent_t_s),
        st.residual_ms,
    )


def update(
    p: SpeedLawParams,
    st: SpeedLawState,
    s_m: float,
    ground_along_ms: float,
    tas_ms: float,
    s_ref_m: float,
    v_ref_ms: float,
    t_s: float,
) -> tuple[SpeedLawState, float | None]:
    """The single-vehicle form: (new state, the true airspeed to command now, or None)."""
    out = step(p, st, Measurement(s_m, ground_along_ms, tas_ms), Reference(s_ref_m, v_ref_ms), t_s)
    value = float(out.send_ms[0])
    return out.state, (value if math.isfinite(value) else None)
