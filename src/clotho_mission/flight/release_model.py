"""When to release each aircraft from its hold so that the fleet passes its start points together.

Pure (no I/O, no clock): values in, values out. ENU metres, seconds of *vehicle* time, radians.
Why: the deconflicted timing has t = 0 at every aircraft's start point A. Releasing the fleet at
one moment (MAV_CMD_DO_SET_MISSION_CURRENT to A) does not make it pass A together, because the time
from the hold circle into A depends on where on the circle each aircraft is (17-25 s spread
measured in ArduPlane SITL). Instead each vehicle i gets its own release time r_i such that
``r_i + t_to_A_i(r_i) = T0``, one common instant T0.

How ArduPlane flies a release (ArduPlane commands.cpp / GCS_MAVLink_Plane.cpp, AP_L1_Control):
DO_SET_MISSION_CURRENT starts the leg to A *before* Plane's handler clears
``next_wp_crosstrack``, so ``set_next_WP(A)`` still copies the loiter centre into ``prev_WP``: the
leg is flown as L1 track following of the line from the hold centre to A (the start route
extended backwards), ``update_waypoint(centre, A)``. Measured in SITL: a release from the far side
of the circle rejoins that line, it does not aim straight at A. The L1 law demands a lateral
acceleration ``K_L1 V^2 / L1 sin(Nu)`` with ``K_L1 = 4 zeta^2``, ``L1 = zeta P V / pi`` and ``Nu``
the L1 angle (Nu1 from the cross-track error over L1, clamped to +-45 deg, plus Nu2 from the
velocity to the track, added as they are, not wrapped; towards the centre itself when more than
45 deg behind it and farther than L1), clamped to +-90 deg; so the steady turn rate is
``omega = (4 zeta pi / P) sin(Nu)``, independent of the speed (0.63 rad/s for NAVL1_PERIOD
P = 15 s, NAVL1_DAMPING zeta = 0.75), capped by the roll limit ``g tan(phi_max) / V``; when the
target is behind (|Nu| > 0.9 pi now and before, the yaw more than 120 deg off the bearing to the
target), ``_prevent_indecision`` keeps the side of the turn once chosen. The bank demand
``atan(a / g)`` (within the roll limit) is followed by the bank with a lag (``roll_tau_s``), and
the heading turns at ``g tan(phi) / V`` (a coordinated turn). This model
integrates that (vectorised over start states, and over many legs at once: :mod:`.l1_batch`) from
the release until the closest approach to A.

In wind the heading and speed are the air's, the ground velocity that plus the wind, and L1
steers the ground course (AP_L1_Control reads the ground speed vector): L1 = zeta P V_g / pi, so
``omega = (4 zeta pi / P) (V_g / V_a) sin(Nu)``; the hold as in :mod:`.hold_wind`.

A later release: the observed state carried round the centre at ``V_g / |p - c|``, re-timed
shortly before each release (:class:`PhaseTable`, :func:`retime_release`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from clotho_mission.flight import hold_wind
from clotho_mission.flight.l1_batch import G_MS2 as G_MS2  # re-exported: callers read it here
from clotho_mission.flight.l1_batch import ReleaseLeg, SpeedRamp, fly_legs

#: release points per loiter turn flown by :func:`arrival_curve` (1 deg apart)
PHASE_SAMPLES = 360

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PursuitModel:
    """ArduPlane's release flight: L1 pure pursuit of A (see the module docstring).

    Defaults are ArduPlane SITL's plane.parm (NAVL1_PERIOD 15, ROLL_LIMIT_DEG 65); a real airframe
    passes its own NAVL1_PERIOD / NAVL1_DAMPING / ROLL_LIMIT_DEG (ArduPlane's firmware defaults are
    17 s, 0.75, 45 deg). ``lag_s`` is a constant added to every prediction (vehicle seconds);
    ``roll_tau_s`` the first-order lag of the bank angle behind its demand. Calibrated against 45
    releases flown in ArduPlane SITL (4.7-dev, speedup 3 and 10, sitl_tests/), each predicted from
    its recorded release state with the flown mean speed: with ``roll_tau_s`` = 1 s the error was
    -0.9 to +1.3 s, mean +0.07 s, std 0.5 s (pure pursuit instead: mean -0.7 s). That calibration
    lagged the turn rate, not the bank, and wrapped Nu1 + Nu2; lagging the bank (as the simulated
    vehicle, :mod:`clotho_mission.sim`, does) predicts still-air releases 0.2 s later on average
    (at most 0.5 s) and was not re-flown in SITL. A constant lag shifts every vehicle's passage
    alike, so it does not change the fleet's spread over A.
    """

    l1_period_s: float = 15.0
    l1_damping: float = 0.75
    bank_max_deg: float = 65.0
    roll_tau_s: float = 1.0
    lag_s: float = 0.0
    dt_s: float = 0.05
    max_time_s: float = 600.0

    @property
    def max_pursuit_rate(self) -> float:
        """omega at |Nu| = 90 deg: 4 zeta pi / P (rad/s)."""
        return 4.0 * self.l1_damping * math.pi / self.l1_period_s


#: ArduPlane SITL's tuning (plane.parm), the default wherever a vehicle's own is not known
SITL_MODEL = PursuitModel()


@dataclass(frozen=True)
class FlightState:
    """Position (ENU m) and ground velocity (m/s) of an aircraft at one instant."""

    east_m: float
    north_m: float
    ve_ms: float
    vn_ms: float

    @property
    def speed_ms(self) -> float:
        return math.hypot(self.ve_ms, self.vn_ms)


@dataclass(frozen=True)
class Hold:
    """A hold loiter: centre (ENU m), radius (m), sense, the airspeed flown in it (m/s) and the
    wind there (the air's east, north velocity, m/s; 0: still air); ``ramp`` the airspeed change
    the release commands for the run-in (None: the hold's speed is kept; a hold is flown faster
    in wind, :mod:`clotho_mission.mission.hold_speed`)."""

    east_m: float
    north_m: float
    radius_m: float
    clockwise: bool
    airspeed_ms: float
    wind_e_ms: float = 0.0
    wind_n_ms: float = 0.0
    ramp: SpeedRamp | None = None

    @property
    def wind(self) -> tuple[float, float]:
        return (self.wind_e_ms, self.wind_n_ms)


def time_to_pass(
    east_m: FloatArray | float,
    north_m: FloatArray | float,
    heading_rad: FloatArray | float,
    speed_ms: FloatArray | float,
    target: tuple[float, float],
    model: PursuitModel = PursuitModel(),
    turn_rate0: FloatArray | float = 0.0,
    track_from: tuple[float, float] | None = None,
    wind: tuple[float, float] = (0.0, 0.0),
    ramp: SpeedRamp | None = None,
) -> FloatArray:
    """Seconds from a release until the closest approach to ``target`` (ArduPlane's L1 law).

    ``track_from`` None: pure pursuit of the target. Given (the hold centre, as ArduPlane flies a
    release): L1 track following of the line from ``track_from`` to the target, flying first to
    ``track_from`` when more than 45 deg behind it and farther than L1 (AP_L1_Control::
    update_waypoint).

    All state arguments broadcast together (vectorised over many release states). ``heading_rad``
    is the ENU course (0 = east, counter-clockwise); ``turn_rate0`` the turn rate at release
    (rad/s, + = counter-clockwise), e.g. the loiter's. Speed is held constant (the hold's
    DO_CHANGE_SPEED is still in force), or changes as ``ramp`` says (the release's own). The closest approach is located to sub-step accuracy by a
    parabola through the last three distances. ``model.lag_s`` is added. ``wind``: the air's
    (east, north) velocity; then ``heading_rad`` and ``speed_ms`` are the air's (module doc).
    """
    return _fly(
        east_m, north_m, heading_rad, speed_ms, target, model, turn_rate0, track_from, wind=wind,
        ramp=ramp,
    )[0]  # fmt: skip


def release_tracks(
    east_m: FloatArray | float,
    north_m: FloatArray | float,
    heading_rad: FloatArray | float,
    speed_ms: FloatArray | float,
    target: tuple[float, float],
    model: PursuitModel = PursuitModel(),
    turn_rate0: FloatArray | float = 0.0,
    track_from: tuple[float, float] | None = None,
    wind: tuple[float, float] = (0.0, 0.0),
    ramp: SpeedRamp | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The flown release legs themselves: (times to pass ``target`` (K,), positions (steps, K, 2)
    every ``model.dt_s`` from the release on). Same model and arguments as :func:`time_to_pass`
    (``model.lag_s`` is not added: the positions are the model's own); the whole-flight safety check
    uses it to know where a released aircraft can be on its way into A."""
    result, track = _fly(
        east_m, north_m, heading_rad, speed_ms, target, model, turn_rate0, track_from,
        record=True, wind=wind, ramp=ramp,
    )  # fmt: skip
    assert track is not None
    return result - model.lag_s, track


def _fly(
    east_m: FloatArray | float,
    north_m: FloatArray | float,
    heading_rad: FloatArray | float,
    speed_ms: FloatArray | float,
    target: tuple[float, float],
    model: PursuitModel,
    turn_rate0: FloatArray | float,
    track_from: tuple[float, float] | None,
    record: bool = False,
    wind: tuple[float, float] = (0.0, 0.0),
    ramp: SpeedRamp | None = None,
) -> tuple[FloatArray, FloatArray | None]:
    """The L1 integration behind :func:`time_to_pass` and :func:`release_tracks`: one leg of
    :func:`.l1_batch.fly_legs` (which flies many legs at once)."""
    leg = ReleaseLeg(east_m, north_m, heading_rad, speed_ms, target, turn_rate0, track_from, ramp)
    return fly_legs([leg], model, wind, record)[0]


def circle_states(
    state: FlightState, hold: Hold, after_s: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, float, FloatArray | float]:
    """The observed state carried round the hold circle ``after_s`` seconds later.

    Returns (east, north, heading, airspeed, turn_rate): the position rotated about the centre in
    the observed sense of motion (the hold's sense when the velocity says nothing) at ``V / |p -
    c|``: in still air V the hold's airspeed (else the observed speed) and the course rotated
    with it (so an observed crab or radial drift is kept); in wind (``hold.wind``) round the
    ground circle as :func:`.hold_wind.carried_round` flies it, the heading the air's.
    """
    re, rn = state.east_m - hold.east_m, state.north_m - hold.north_m
    radius = math.hypot(re, rn)
    speed = hold.airspeed_ms if hold.airspeed_ms > 0.5 else state.speed_ms
    cross = re * state.vn_ms - rn * state.ve_ms  # > 0: counter-clockwise
    if abs(cross) > 1e-6 * max(radius, 1.0):
        sense = 1.0 if cross > 0 else -1.0
    else:
        sense = -1.0 if hold.clockwise else 1.0
    after = np.asarray(after_s, dtype=float)
    we, wn = hold.wind
    if we == 0.0 and wn == 0.0:
        if state.speed_ms > 0.5:
            course0 = math.atan2(state.vn_ms, state.ve_ms)
        else:
            course0 = math.atan2(rn, re) + sense * math.pi / 2
        rate = sense * speed / max(radius, 1.0)
        angle = rate * after
        cos, sin = np.cos(angle), np.sin(angle)
        east = hold.east_m + re * cos - rn * sin
        north = hold.north_m + re * sin + rn * cos
        return east, north, course0 + angle, speed, rate
    east, north, heading, rates = hold_wind.carried_round(
        hold.east_m, hold.north_m, re, rn, sense, speed, (we, wn), after
    )
    return east, north, heading, speed, rates


def hold_turn_s(hold: Hold, speed_ms: float) -> float:
    """One turn of the hold at its radius and ``speed_ms`` of airspeed, in its wind (counted in
    still-air turns, ten holds in 10 m/s had 1.4 of their own turns in the release's horizon,
    and often no common T0)."""
    turn_s = 2 * math.pi * hold.radius_m / speed_ms
    if hold.wind != (0.0, 0.0):
        turn_s = max(turn_s, hold_wind.period_s(hold.radius_m, speed_ms, hold.wind))
    return turn_s


def loiter_period_s(state: FlightState, hold: Hold) -> float:
    """Time for one turn of the hold at the observed radius and speed (in wind: round the
    circle at the tangent ground speed)."""
    radius = math.hypot(state.east_m - hold.east_m, state.north_m - hold.north_m)
    speed = hold.airspeed_ms if hold.airspeed_ms > 0.5 else state.speed_ms
    if hold.wind == (0.0, 0.0):
        return 2 * math.pi * max(radius, 1.0) / speed
    return hold_wind.period_s(max(radius, 1.0), speed, hold.wind)


#: arrival-curve steps steeper than this (arrival seconds per release second) may be a jump ...
STEEP_SLOPE = 4.0
#: ... and a run of them is one where it is somewhere steeper than this
JUMP_SLOPE = 12.0


@dataclass(frozen=True)
class ArrivalCurve:
    """For releases ``release_s`` (vehicle seconds after the observation): passage of A at
    ``arrival_s = release_s + time_to_A`` (same origin)."""

    release_s: FloatArray
    arrival_s: FloatArray
    step_s: float

    @cached_property
    def jumps(self) -> NDArray[np.bool_]:
        """Per step, whether the curve jumps there: the turn flips side when the aircraft heads
        straight away from A, and the phase table smears that over a run of steep steps.

        A run of steps steeper than :data:`STEEP_SLOPE` one way (rising, or falling) is a jump
        when it is somewhere steeper than :data:`JUMP_SLOPE` (a flip: 15-60). Downwind on a hold
        in wind the arrival
        rises or falls steeply for a whole stretch (slopes up to 5.5 on the 10-aircraft
        corridor's holds in 10 m/s, 10 at 14 m/s of airspeed): each step over 4 counted as a
        jump until 2026-12-17, which cut those stretches out of every curve and left ten
        vehicles no common T0 (the release refused)."""
        change = np.diff(self.arrival_s)
        slope = np.abs(change) / self.step_s
        steep = slope > STEEP_SLOPE
        if not steep.any():
            return steep
        # runs of consecutive steep steps the same way: a run id per step, each run's top slope
        same = np.concatenate([[False], steep[:-1] & (np.sign(change[1:]) == np.sign(change[:-1]))])
        starts = steep & ~same
        run = np.cumsum(starts) * steep
        peak = np.zeros(int(run.max()) + 1)
        np.maximum.at(peak, run, np.where(steep, slope, 0.0))
        return steep & (peak[run] > JUMP_SLOPE)

    def roots(self, arrival: float) -> FloatArray:
        """Release offsets whose predicted passage of A is ``arrival`` (linear interpolation).
        Steps where the curve jumps (:attr:`jumps`) are not roots: no release there flies that
        arrival."""
        a, r = self.arrival_s, self.release_s
        a0, a1 = a[:-1], a[1:]
        between = ((a0 - arrival) * (a1 - arrival) <= 0) & ~self.jumps & (a0 != a1)
        idx = np.nonzero(between)[0]
        frac = (arrival - a0[idx]) / (a1[idx] - a0[idx])
        return np.unique(r[idx] + frac * self.step_s)  # sorted; a root on a sample once

    def slope_at(self, release: float) -> float:
        """d arrival / d release at ``release``: how much a release-time error moves the
        passage of A (about 0 heading for A, up to about 2.6 heading away, turning round)."""
        slopes = np.diff(self.arrival_s) / np.diff(self.release_s)
        k = int(np.clip(np.searchsorted(self.release_s, release) - 1, 0, len(slopes) - 1))
        return float(slopes[k])

    def sensitivity_at(self, release: float, within_s: float = 0.0) -> float:
        """How far a release-time error of up to ``within_s`` can move the passage of A, per
        second of it: the steepest secant from ``release`` to any sample within ``within_s``
        (at least |:meth:`slope_at`|). A jump nearby (the turn flipping side) makes it large
        where the slope at the release alone looks gentle (simulated: A 25.5 s late)."""
        local = abs(self.slope_at(release))
        if within_s <= 0.0:
            return local
        r, a = self.release_s, self.arrival_s
        near = (np.abs(r - release) <= within_s) & (np.abs(r - release) > 1e-9)
        if not near.any():
            return local
        at = float(np.interp(release, r, a))
        secant = np.abs(a[near] - at) / np.abs(r[near] - release)
        return max(local, float(np.max(secant)))

    def gentlest_root(self, arrival: float, within_s: float = 0.0) -> float | None:
        """Of the releases that pass A at ``arrival`` (:meth:`roots`), the one a release-time
        error (up to ``within_s``) moves least (smallest :meth:`sensitivity_at`; ties to the
        earliest), None if none. Where the curve folds back the same instant is made by a
        release heading for A and by one turning round; the first root was taken until
        2026-12-18, whatever its slope."""
        roots = self.roots(arrival)
        if not len(roots):
            return None
        slopes = np.array([self.sensitivity_at(float(r), within_s) for r in roots])
        return float(roots[int(np.argmin(slopes))])  # argmin: the first of equals

    def trimmed(self, not_before: float) -> ArrivalCurve:
        """The curve without releases before ``not_before``."""
        keep = self.release_s >= not_before
        return ArrivalCurve(self.release_s[keep], self.arrival_s[keep], self.step_s)


def arrival_curve(
    state: FlightState,
    hold: Hold,
    target: tuple[float, float],
    *,
    earliest_s: float,
    latest_s: float,
    model: PursuitModel = PursuitModel(),
    step_s: float = 0.1,
) -> ArrivalCurve:
    """Predicted passage of A for every release offset in [earliest_s, latest_s] (step ``step_s``).

    The time to A depends only on where on the circle the release happens (the state there is
    the observed one carried round), so it is flown for ``PHASE_SAMPLES`` points of one turn and
    interpolated by angle for every release (the full grid took 30 s of a loaded host: 300 s of
    SITL time at speedup 10, past the horizon, and no common T0 was left)."""
    count = max(2, int(math.ceil((latest_s - earliest_s) / step_s)) + 1)
    release = earliest_s + step_s * np.arange(count, dtype=np.float64)
    period = loiter_period_s(state, hold)
    flown = release if count <= PHASE_SAMPLES else earliest_s + period * np.arange(
        PHASE_SAMPLES, dtype=np.float64) / PHASE_SAMPLES  # fmt: skip
    east, north, course, speed, rate = circle_states(state, hold, flown)
    # ArduPlane flies the release leg from the hold centre (the previous waypoint) to A: the
    # DO_SET_MISSION_CURRENT handler clears next_wp_crosstrack only after starting the new
    # leg, so the leg to A is cross-tracked on the start route extended back through the centre
    t_a = time_to_pass(east, north, course, speed, target, model, turn_rate0=rate,
                       track_from=(hold.east_m, hold.north_m), wind=hold.wind,
                       ramp=hold.ramp)  # fmt: skip
    if count > PHASE_SAMPLES:
        table = PhaseTable(np.arctan2(north - hold.north_m, east - hold.east_m), t_a)
        e, n, _, _, _ = circle_states(state, hold, release)
        t_a = table.time_to_a(np.arctan2(n - hold.north_m, e - hold.east_m))
    return ArrivalCurve(release, release + t_a, step_s)


@dataclass(frozen=True)
class VehicleSchedule:
    """One vehicle's release: at ``release_s``, predicted over A at ``arrival_s`` (fleet clock)."""

    release_s: float
    arrival_s: float
    time_to_a_s: float
    #: d arrival / d release there: a release late by 1 s passes A this many seconds late
    slope: float = 1.0


def earliest_common_arrival(curves: Sequence[ArrivalCurve], not_before: float = -math.inf) -> float:
    """The earliest instant every curve can make (shared origin), at or after ``not_before``.

    Candidates are the curves' own arrival samples; the first one that every curve has a root for
    wins. Raises ValueError when none does within the curves' horizons.
    """
    floor = max(not_before, max(float(np.nanmin(c.arrival_s)) for c in curves))
    candidates = np.unique(np.concatenate([c.arrival_s[np.isfinite(c.arrival_s)] for c in curves]))
    candidates = candidates[candidates >= floor]
    if math.isfinite(not_before) and not_before >= floor:
        candidates = np.concatenate([[not_before], candidates])
    for t0 in candidates:
        if all(len(c.roots(float(t0))) for c in curves):
            return float(t0)
    raise ValueError("no common passage time within the prediction horizon")


def best_common_arrival(
    curves: Sequence[ArrivalCurve],
    earliest: float,
    search_s: float,
    step_s: float = 0.2,
    within_s: float = 0.0,
) -> float:
    """Within ``search_s`` after ``earliest``, the common instant whose worst release is the least
    sensitive (smallest max :meth:`ArrivalCurve.sensitivity_at` over each curve's gentlest root,
    release-time errors up to ``within_s``): each aircraft then turns least after its release,
    where the model is best, and none is released next to a flip; ties go to the earliest."""
    best_t, best_cost = earliest, math.inf
    for t0 in earliest + step_s * np.arange(int(search_s / step_s) + 1):
        cost = 0.0
        for c in curves:
            root = c.gentlest_root(float(t0), within_s)
            if root is None:
                cost = math.inf
                break
            cost = max(cost, c.sensitivity_at(root, within_s))
        if cost < best_cost - 0.05:
            best_t, best_cost = float(t0), cost
    return best_t


@dataclass(frozen=True)
class PhaseTable:
    """Time from a release to A as a function of where on the hold circle the release happens
    (the angle about the centre): it depends on the point only, so one prediction serves every
    later release, and a fresh position is re-timed by interpolation (microseconds, no
    re-simulation that would make the release late)."""

    angle_rad: FloatArray
    time_to_a_s: FloatArray

    @classmethod
    def from_curve(cls, state: FlightState, hold: Hold, curve: ArrivalCurve) -> PhaseTable:
        """From a curve computed with :func:`arrival_curve` from ``state`` (vehicle seconds)."""
        e, n, _, _, _ = circle_states(state, hold, curve.release_s)
        angle = np.arctan2(n - hold.north_m, e - hold.east_m)
        return cls(angle, curve.arrival_s - curve.release_s)

    def time_to_a(self, angle_rad: FloatArray) -> FloatArray:
        return np.interp(angle_rad, self.angle_rad, self.time_to_a_s, period=2 * math.pi)


def retime_release(
    table: PhaseTable,
    observed: FlightState,
    hold: Hold,
    arrival_s: float,
    planned_release_s: float,
    *,
    window_s: float,
    step_s: float = 0.05,
) -> float | None:
    """From a fresh observation (time origin = it), the release in [0, window_s] closest to the
    planned one whose predicted passage of A is ``arrival_s``; None if none in the window.

    The aircraft's motion from the fresh position is predicted at the local angular rate
    (:func:`circle_states`); the time to A of each candidate point comes from ``table``.
    """
    tau = step_s * np.arange(int(window_s / step_s) + 1, dtype=np.float64)
    e, n, _, _, _ = circle_states(observed, hold, tau)
    angle = np.arctan2(n - hold.north_m, e - hold.east_m)
    curve = ArrivalCurve(tau, tau + table.time_to_a(angle), step_s)
    roots = curve.roots(arrival_s)
    if not len(roots):
        return None
    return float(roots[np.argmin(np.abs(roots - planned_release_s))])


def schedule_for(
    curve: ArrivalCurve, t0: float, offset: float = 0.0, within_s: float = 0.0
) -> VehicleSchedule:
    """The release on ``curve`` that passes A at ``t0`` (times shifted by ``offset``).

    Of several, the least sensitive to release-time errors up to ``within_s``
    (:meth:`ArrivalCurve.gentlest_root`); :func:`retime_release` corrects the circle prediction
    from a fresh position.
    """
    r = curve.gentlest_root(t0, within_s)
    if r is None:
        raise ValueError(f"no release on this curve passes A at {t0:.2f} s")
    return VehicleSchedule(r + offset, t0 + offset, t0 - r, curve.sensitivity_at(r, within_s))
