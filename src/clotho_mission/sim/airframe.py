"""The simulated aircraft's parameters and its airspeed response (pure, vectorised).

Airspeed: one model of an airframe's speed response serves the simulation and the as-commanded
check (:mod:`clotho_mission.mission.as_flown`): ``speed_response``, by default
:data:`clotho_mission.mission.autopilot_speed.ARDUPLANE`, ArduPlane's TECS demand-rate law from
the source (up at ``0.5 TECS_CLMB_MAX g / TAS``, down at TECS_SINK_MIN / TECS_SINK_MAX's rates)
flown after a delay per direction (0.5 s speeding up, 2.7 s slowing down: the delays that keep
the along-track distance of the closed TECS loop, :mod:`clotho_mission.mission.tecs_loop`, which
reaches SITL's measured speeds within 0.8 s; figures in /work/shared/reference/autopilot-sitl.md
and the modules named). A change of the autopilot's demand (a DO_CHANGE_SPEED item, or a
commanded airspeed once its link latency ``command_delay_s`` has passed) takes effect after the
delay of its direction (up or down from the last speed asked for); one that takes effect sooner
supersedes those still pending that would take effect no sooner (as the as-commanded model
queues them). The airspeed then moves towards the speed in effect at the rate limit of its
present value, with no further lag. Until 2026-12 the simulation had constant rates (+1.2,
-0.5 m/s^2), a 1.5 s lag and no delay: the two models passed B 1.1-1.5 s apart in 6-10 m/s winds.

Lateral: the L1 law (see :mod:`.guidance`) gives a lateral acceleration; the bank demand is
``atan(a / g)`` limited to ``roll_limit_deg``, the bank follows it as a first-order lag of
``roll_tau_s`` and the heading turns at ``g tan(phi) / TAS`` (a coordinated turn).

Defaults are ArduPlane's firmware defaults where they exist (NAVL1_PERIOD 17 s, NAVL1_DAMPING
0.75, ROLL_LIMIT_DEG 45, WP_RADIUS 90 m, WP_LOITER_RAD 60 m); SITL's plane.parm uses
NAVL1_PERIOD 15, ROLL_LIMIT_DEG 65, WP_RADIUS 50, WP_LOITER_RAD 80 (pass them for SITL).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.limits import G0 as G_MS2  # standard gravity, one definition
from clotho_mission.mission.autopilot_speed import ARDUPLANE, AutopilotSpeedModel
from clotho_mission.mission.speed_response import TecsSpeedLimits

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Airframe:
    """What the simulation needs of the aircraft and its autopilot's tuning (SI units)."""

    airspeed_min_ms: float = 10.0  # ARSPD_FBW_MIN / AIRSPEED_MIN: commands below are ignored
    airspeed_max_ms: float = 30.0  # ARSPD_FBW_MAX / AIRSPEED_MAX: commands above are ignored
    #: the airspeed response (rate limits at a TAS, delay per direction): the module docstring
    speed_response: AutopilotSpeedModel = ARDUPLANE
    command_delay_s: float = 0.3  # link latency: a commanded airspeed reaches the autopilot later
    l1_period_s: float = 17.0  # NAVL1_PERIOD
    l1_damping: float = 0.75  # NAVL1_DAMPING
    roll_limit_deg: float = 45.0  # ROLL_LIMIT_DEG
    roll_tau_s: float = 1.0  # bank lag behind the demand
    wp_radius_m: float = 90.0  # WP_RADIUS (acceptance when an item's param2 is 0)
    loiter_radius_m: float = 60.0  # WP_LOITER_RAD (loiters with radius 0, and RTL)
    climb_rate_ms: float = 5.0  # altitude changes at most this fast
    nav_rate_hz: float = 10.0  # the mission executor's rate: at most one item per tick
    #: the speed the aircraft moves through the air over the TAS its autopilot believes it flies
    #: (1: exact). ArduPlane SITL flies ~0.7 % fast for its own airspeed (cause not found): see
    #: clotho_mission.mavlink.sim_autopilot.SITL_AIRSPEED_SCALE
    airspeed_scale: float = 1.0

    def __post_init__(self) -> None:
        if not 0 < self.airspeed_min_ms <= self.airspeed_max_ms:
            raise ValueError("airframe: need 0 < airspeed_min_ms <= airspeed_max_ms")
        if self.speed_response.delay_up_s < 0 or self.speed_response.delay_down_s < 0:
            raise ValueError("airframe: the speed response's delays must not be negative")
        if not 0 < self.roll_limit_deg < 90:
            raise ValueError("airframe: roll_limit_deg must be in (0, 90)")

    @property
    def dt_s(self) -> float:
        """The step of the simulation: one navigation tick."""
        return 1.0 / self.nav_rate_hz

    def steady_turn_radius_m(self, tas_ms: float, bank_deg: float | None = None) -> float:
        """Radius of a coordinated turn in still air, ``v^2 / (g tan(phi))``."""
        phi = math.radians(self.roll_limit_deg if bank_deg is None else bank_deg)
        return tas_ms * tas_ms / (G_MS2 * math.tan(phi))


#: speed changes an aircraft holds pending at once (more: the oldest takes effect at once)
SPEED_QUEUE = 4


def airspeed_step(
    frame: Airframe,
    t_s: float,
    tas: FloatArray,
    target: FloatArray,
    queue_ms: FloatArray,
    queue_at_s: FloatArray,
    demand_before: FloatArray,
    demand: FloatArray,
    dt_s: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(new TAS, speed in effect, queue, its times) one step of ``dt_s`` after ``t_s``.

    ``target`` is the speed in effect (what the airspeed ramps to); ``queue_ms`` /
    ``queue_at_s`` (runs, :data:`SPEED_QUEUE`) the changes pending, sorted by the time they take
    effect (NaN / inf: free); where ``demand`` differs from ``demand_before`` the autopilot's
    demand changed during this tick and is queued (module docstring)."""
    response = frame.speed_response
    changed = demand != demand_before
    if changed.any():
        queue_ms, queue_at_s = queue_ms.copy(), queue_at_s.copy()
        rows = np.flatnonzero(changed)
        qv, qa = queue_ms[rows], queue_at_s[rows]
        count = np.sum(np.isfinite(qa), axis=1)
        last = np.where(count > 0, qv[np.arange(len(rows)), np.maximum(count - 1, 0)], target[rows])
        new = demand[rows]
        up = new > last
        at = t_s + np.where(up, response.delay_up_s, response.delay_down_s)
        superseded = qa >= at[:, None]  # would take effect no sooner: dropped
        qv = np.where(superseded, np.nan, qv)
        qa = np.where(superseded, np.inf, qa)
        count = np.sum(np.isfinite(qa), axis=1)
        full = count >= SPEED_QUEUE  # the oldest takes effect now to make room
        if full.any():
            target = target.copy()
            target[rows[full]] = qv[full, 0]
            qv[full] = np.concatenate([qv[full, 1:], np.full((int(full.sum()), 1), np.nan)], 1)
            qa[full] = np.concatenate([qa[full, 1:], np.full((int(full.sum()), 1), np.inf)], 1)
            count = np.minimum(count, SPEED_QUEUE - 1)
        qv[np.arange(len(rows)), count] = new
        qa[np.arange(len(rows)), count] = at
        queue_ms[rows], queue_at_s[rows] = qv, qa
    due = queue_at_s <= t_s + 1e-9
    if due.any():
        rows = np.flatnonzero(due.any(axis=1))
        n_due = np.sum(due[rows], axis=1)
        target = target.copy()
        target[rows] = queue_ms[rows, n_due - 1]
        take = np.arange(SPEED_QUEUE)[None, :] + n_due[:, None]
        inside = take < SPEED_QUEUE
        take = np.minimum(take, SPEED_QUEUE - 1)
        queue_ms, queue_at_s = queue_ms.copy(), queue_at_s.copy()
        queue_ms[rows] = np.where(inside, np.take_along_axis(queue_ms[rows], take, 1), np.nan)
        queue_at_s[rows] = np.where(inside, np.take_along_axis(queue_at_s[rows], take, 1), np.inf)
    # towards the speed in effect at the rate limit of the present airspeed (explicit Euler, as
    # mission.as_flown.ground_flight flies it)
    v = np.maximum(tas, 1.0)
    rate_up, rate_down = tecs_rates_ms2(response.limits, v)
    step = np.minimum(np.maximum(target - tas, -rate_down * dt_s), rate_up * dt_s)
    return tas + step, target, queue_ms, queue_at_s


def tecs_rates_ms2(limits: TecsSpeedLimits, tas: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(up, down) rate limits at each TAS: :meth:`TecsSpeedLimits.accel_up_ms2` and
    :meth:`~TecsSpeedLimits.accel_down_ms2` over an array (the same arithmetic)."""
    up = 0.5 * limits.clmb_max_ms * G_MS2 / tas
    cruise, top = limits.airspeed_cruise_ms, limits.airspeed_max_ms
    at_cruise = 0.9 * limits.sink_min_ms * G_MS2 / cruise
    at_top = 0.9 * limits.sink_max_ms * G_MS2 / top
    x = np.minimum(np.maximum((tas - cruise) / (top - cruise), 0.0), 1.0)
    return up, at_cruise + x * (at_top - at_cruise)


def empty_queue(runs: int) -> tuple[FloatArray, FloatArray]:
    """No speed change pending: (values, times) for ``runs`` aircraft."""
    return np.full((runs, SPEED_QUEUE), np.nan), np.full((runs, SPEED_QUEUE), np.inf)


def roll_step(frame: Airframe, roll: FloatArray, lat_acc: FloatArray, dt_s: float) -> FloatArray:
    """The bank angle (rad, + = right) after ``dt_s``: demand ``atan(a/g)`` within the limit."""
    limit = math.radians(frame.roll_limit_deg)
    demand = np.minimum(np.maximum(np.arctan(lat_acc / G_MS2), -limit), limit)
    alpha = 1.0 - math.exp(-dt_s / frame.roll_tau_s) if frame.roll_tau_s > 0 else 1.0
    return roll + (demand - roll) * alpha
