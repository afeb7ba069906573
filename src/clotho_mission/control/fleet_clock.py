"""One schedule clock for the fleet (time-critical cooperative path following), pure.

Every vehicle i tracks ``s_i(tau)``, its planned arc length at the fleet's schedule time tau, not
at the wall-clock time t. The clock runs at a rate ``r = dtau/dt`` in [rate_min, rate_max]:
r = 1 while every vehicle can keep its schedule, so the flight is the plan; when a wind the plan
did not expect leaves one of them unable to (its airspeed range cannot give the planned ground
speed), r drops (or rises) for everybody, so all vehicles stay where the plan puts them *relative
to each other* and the planned separation holds while the arrival moves.

The rate, at each update: vehicle i needs the ground speed ``r v_i(tau) + k e_i`` along its path
(keeping up with the moving reference and closing its error e_i at rate k), and can fly ground
speeds in [g_min_i, g_max_i] (its lowest and highest airspeed through the wind triangle its
telemetry gives: :func:`clotho_mission.control.speed_law.ground_speed_bounds_ms`), less a margin.
So r must lie in ``[(g_min_i + margin - k e_i) / v_i, (g_max_i - margin - k e_i) / v_i]`` for
every i. The clock takes the value of
that intersection nearest ``1 + lag / restore_s`` (1, or a little faster while the fleet is
late, so a lag built up where the wind forbade keeping time is made up where it allows), clipped to [rate_min, rate_max]; when the intervals do not
intersect it takes the midpoint of the conflict (both sides equally short) and says so. The
rate changes at most ``rate_accel_per_s`` per second, slow against the vehicles' speed response,
so a vehicle following it is never asked for a jump in speed. ``margin_ms`` keeps a little of
each vehicle's range for its own PI correction, but never more than the plan itself leaves it at
that moment (:func:`rate_bounds`): a plan that puts a vehicle at its floor (the deconfliction
slows it there) must not make the clock hasten by margin / v. In 10 m/s of crosswind the
10-aircraft corridor has vehicles planned at 4-5 m/s over the ground at their floor, and a
0.5 m/s margin there hastened the whole fleet by 10 % (simulated: B 13-17 s early, 19.1 m).

The report: ``lag_s = t - tau`` (how late the fleet is against the plan now) and the predicted
arrival deviation ``t + (T_arrival - tau) / r - T_arrival`` (after the arrival too: then
when tau passed it, at the present rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ClockParams:
    rate_min: float = 0.5
    #: 2, not 1.5: in SITL 10 m/s of tailwind held one aircraft at its wind floor (wind + 1 m/s
    #: over AIRSPEED_MIN 10) at 1.6 x its planned ground speed, and at a 1.5 cap the others could
    #: not follow it (B 2.1 s apart); the others' airspeed ranges bound the rate anyway
    rate_max: float = 2.0
    rate_accel_per_s: float = 0.02  # <= a_down / v: 0.5 m/s^2 at 20 m/s is 0.025 /s
    catch_up_per_s: float = 0.05  # k: errors are closed at this rate (1/s)
    margin_ms: float = 0.5
    restore_s: float = 30.0  # a lag t - tau is made up over about this long when feasible

    def __post_init__(self) -> None:
        if not 0 < self.rate_min <= 1.0 <= self.rate_max:
            raise ValueError("fleet clock: need 0 < rate_min <= 1 <= rate_max")
        if self.rate_accel_per_s <= 0:
            raise ValueError("fleet clock: rate_accel_per_s must be positive")


@dataclass(frozen=True)
class ClockState:
    t_s: float  # wall-clock (vehicle) seconds since the fleet passed A
    tau_s: float  # schedule seconds
    rate: float

    @staticmethod
    def start(t_s: float = 0.0) -> ClockState:
        return ClockState(t_s, t_s, 1.0)


@dataclass(frozen=True)
class ClockReport:
    state: ClockState
    wanted_rate: float  # before the rate-of-change limit
    feasible: bool  # the vehicles' intervals intersect inside [rate_min, rate_max]
    limiting: int  # index of the vehicle that bounds the rate (-1: none, the nominal rate)
    lag_s: float
    arrival_deviation_s: float


def rate_bounds(
    p: ClockParams,
    error_m: ArrayLike,
    v_planned_ms: ArrayLike,
    ground_min_ms: ArrayLike,
    ground_max_ms: ArrayLike,
    active: ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """Each vehicle's interval of clock rates [r_lo, r_hi] (module docstring), elementwise;
    inactive vehicles get (-inf, inf).

    Vehicle i can fly ground speeds [g_min, g_max] along its path now
    (:func:`clotho_mission.control.speed_law.ground_speed_bounds_ms`) and needs ``r v + k e``;
    of ``margin_ms`` at each end it keeps only what its plan leaves it there (v - g_min below,
    g_max - v above, at least 0), so r = 1 stays inside the interval of a vehicle on schedule
    (e = 0) wherever its plan is flyable in the present wind; where it is not, the vehicle is
    asked for its bound and the k e term closes what it lost.
    """
    e = np.asarray(error_m, dtype=float)
    v = np.asarray(v_planned_ms, dtype=float)
    g_min = np.asarray(ground_min_ms, dtype=float)
    g_max = np.asarray(ground_max_ms, dtype=float)
    below = np.clip(v - g_min, 0.0, p.margin_ms)
    above = np.clip(g_max - v, 0.0, p.margin_ms)
    ke = p.catch_up_per_s * e
    on = np.asarray(active, dtype=bool)
    r_lo = np.where(on, (g_min + below - ke) / v, -np.inf)
    r_hi = np.where(on, (g_max - above - ke) / v, np.inf)
    return r_lo, r_hi


def advance(state: ClockState, t_s: float) -> ClockState:
    """The clock at ``t_s`` at its present rate (between updates)."""
    dt = max(t_s - state.t_s, 0.0)
    return ClockState(t_s, state.tau_s + state.rate * dt, state.rate)


def update(
    p: ClockParams,
    state: ClockState,
    t_s: float,
    error_m: ArrayLike,
    v_planned_ms: ArrayLike,
    ground_min_ms: ArrayLike,
    ground_max_ms: ArrayLike,
    arrival_s: float,
    active: ArrayLike | None = None,
) -> ClockReport:
    """Advance to ``t_s`` and choose the rate from every vehicle's progress (arrays (vehicles,)).

    ``active`` masks vehicles still on their route (arrived ones no longer bound the rate).
    """
    now = advance(state, t_s)
    dt = max(t_s - state.t_s, 0.0)
    e = np.atleast_1d(np.asarray(error_m, dtype=float))
    v = np.maximum(np.broadcast_to(np.asarray(v_planned_ms, dtype=float), e.shape), 0.1)
    g_min = np.broadcast_to(np.asarray(ground_min_ms, dtype=float), e.shape)
    g_max = np.broadcast_to(np.asarray(ground_max_ms, dtype=float), e.shape)
    on = np.ones(e.shape, bool) if active is None else np.asarray(active, bool)
    r_lo, r_hi = rate_bounds(p, e, v, g_min, g_max, on)
    low, high = float(np.max(r_lo)), float(np.min(r_hi))
    feasible = low <= high and high >= p.rate_min and low <= p.rate_max
    lag = state.t_s - state.tau_s
    nominal = min(max(1.0 + lag / p.restore_s, p.rate_min), p.rate_max)
    if low <= high:
        wanted = min(max(nominal, low), high)
    else:
        wanted = 0.5 * (low + high)
    wanted = min(max(wanted, p.rate_min), p.rate_max)
    if wanted < nominal - 1e-12:
        limiting = int(np.argmin(r_hi))
    elif wanted > nominal + 1e-12:
        limiting = int(np.argmax(r_lo))
    else:
        limiting = -1
    step = p.rate_accel_per_s * dt
    rate = min(max(wanted, state.rate - step), state.rate + step)
    new = ClockState(now.t_s, now.tau_s, rate)
    # when tau reaches the arrival at this rate; past it (the last round comes after the last
    # vehicle passed B), when it did: clamping the remainder at 0 reported the round's own delay
    # past the planned arrival (1.2 s in a flight that was on time)
    deviation = new.t_s + (arrival_s - new.tau_s) / rate - arrival_s
    return ClockReport(new, wanted, feasible, limiting, new.t_s - new.tau_s, deviation)


def schedule_reference(
    clock: ClockState, s_at: ArrayLike, v_at: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """(s_ref, v_ref) for a vehicle from its planned (s, v) at tau: the reference moves at r v."""
    s = np.asarray(s_at, dtype=float)
    v = np.asarray(v_at, dtype=float)
    return s, v * clock.rate


@dataclass(frozen=True, eq=False)
class ClockStates:
    """One clock per run of a batch (arrays of shape (runs,)), as :class:`ClockState` each."""

    t_s: FloatArray
    tau_s: FloatArray
    rate: FloatArray

    @staticmethod
    def start(runs: int, t_s: float = 0.0) -> ClockStates:
        return ClockStates(np.full(runs, float(t_s)), np.full(runs, float(t_s)), np.ones(runs))

    def tau_at(self, t_s: float) -> FloatArray:
        """Each clock's tau at ``t_s`` at its present rate (:func:`advance`)."""
        return self.tau_s + self.rate * np.maximum(t_s - self.t_s, 0.0)

    def take(self, keep: NDArray[np.intp]) -> ClockStates:
        return ClockStates(self.t_s[keep], self.tau_s[keep], self.rate[keep])


def update_runs(
    p: ClockParams,
    state: ClockStates,
    t_s: float,
    error_m: FloatArray,
    v_planned_ms: FloatArray,
    ground_min_ms: ArrayLike,
    ground_max_ms: ArrayLike,
    active: NDArray[np.bool_],
) -> ClockStates:
    """:func:`update` for every run of a batch at once: arrays (runs, vehicles), one clock per
    row; each row's new state is the one :func:`update` gives for that row alone."""
    dt = np.maximum(t_s - state.t_s, 0.0)
    tau = state.tau_s + state.rate * dt
    v = np.maximum(v_planned_ms, 0.1)
    r_lo, r_hi = rate_bounds(p, error_m, v, ground_min_ms, ground_max_ms, active)
    low, high = np.max(r_lo, axis=1), np.min(r_hi, axis=1)
    lag = state.t_s - state.tau_s
    nominal = np.minimum(np.maximum(1.0 + lag / p.restore_s, p.rate_min), p.rate_max)
    with np.errstate(invalid="ignore"):  # -inf + inf where no vehicle is active: not taken
        wanted = np.where(
            low <= high, np.minimum(np.maximum(nominal, low), high), 0.5 * (low + high)
        )
    wanted = np.minimum(np.maximum(wanted, p.rate_min), p.rate_max)
    step = p.rate_accel_per_s * dt
    rate = np.minimum(np.maximum(wanted, state.rate - step), state.rate + step)
    return ClockStates(np.full(len(tau), float(t_s)), tau, rate)
