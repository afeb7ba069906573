"""One vehicle's timed release as a pure state machine: wait, re-read the position shortly before
the release, re-aim the release at the planned passage of A, release.

Pure (no threads, links or clocks): events in (:class:`Tick`, :class:`Observed`), commands out
(:class:`Observe`, :class:`Release`); :mod:`clotho_mission.fleet.release` carries them out on a
link and a clock. The schedule itself (T0, each vehicle's release) is :mod:`.release_core`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from clotho_mission.fleet.release_core import (
    REFINE_LEADS_S,
    Observation,
    Plan,
    ReleaseGeometry,
)
from clotho_mission.flight.release_model import retime_release

#: the largest correction (vehicle seconds) a fresh position may make to a release
MAX_RETIME_S = 3.0
#: while a release is further away than the first refine lead, a fresh position every this many
#: vehicle seconds: a hold drifts from its model as fast as its airspeed is off, amplified on the
#: upwind side (ArduPlane SITL flies its holds EAS2TAS, 0.7-1 %, faster than its own TAS; in
#: 10 m/s that put the hold 0.23-0.33 s ahead per 20 s, 2026-12-18), and a release a few minutes
#: after the schedule then asked 4-7 s at its first refinement, was refused (MAX_RETIME_S) and
#: missed A by 12-28 s (the simulated corridor in 10 m/s from 0). Read every 30 s, each
#: correction is a few tenths of a second, and a stray reading is still refused
TRACK_PERIOD_S = 30.0


@dataclass(frozen=True)
class Correction:
    """One re-reading of the position before the release: taken ``lead_s`` vehicle seconds
    before it, it asked to move the release by ``moved_s`` (fleet clock; None: no release in the
    window passes A at T0, or no position came), and the move was ``applied`` or refused (more
    than :data:`MAX_RETIME_S`)."""

    lead_s: float
    moved_s: float | None
    applied: bool


# -- commands -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Observe:
    """Command: read vehicle ``id``'s position now and feed it back as :class:`Observed`."""

    id: str


@dataclass(frozen=True)
class Release:
    """Command: release vehicle ``id`` now (it was planned for ``release_at_utc_s``)."""

    id: str
    release_at_utc_s: float
    predicted_a_utc_s: float
    time_to_a_s: float | None = None  # the schedule's: vehicle seconds from the release to A
    sensitivity: float | None = None  # the schedule's d arrival / d release there
    #: the schedule's release instant, before the corrections, and the corrections
    planned_release_at_utc_s: float | None = None
    corrections: tuple[Correction, ...] = ()


# -- events and the machine ---------------------------------------------------------------------


@dataclass(frozen=True)
class Tick:
    """Event: the fleet clock reads ``now_s``."""

    now_s: float


@dataclass(frozen=True)
class Observed:
    """Event: the position asked for by :class:`Observe` (None: none came, keep the estimate)."""

    observation: Observation | None


@dataclass(frozen=True)
class Timing:
    """One vehicle waiting for its release: the plan, the current release instant, the
    refinements still to make (vehicle seconds before the release), and whether a reading is
    awaited (its lead) or the vehicle was released."""

    id: str
    plan: Plan
    geometry: ReleaseGeometry
    time_scale: float
    release_at_utc_s: float
    leads_s: tuple[float, ...] = REFINE_LEADS_S
    reading_lead_s: float | None = None
    released: bool = False
    corrections: tuple[Correction, ...] = ()


def start_timing(
    vehicle: str,
    plan: Plan,
    geometry: ReleaseGeometry,
    time_scale: float,
    now_s: float | None = None,
) -> Timing:
    """The state before any event: released at the plan's instant, refined first if it can be;
    given the fleet clock ``now_s``, also tracked every :data:`TRACK_PERIOD_S` until then."""
    if plan.table is None:
        return Timing(vehicle, plan, geometry, time_scale, plan.row.release_at_utc_s, ())
    leads: tuple[float, ...] = REFINE_LEADS_S
    if now_s is not None:
        ahead_s = (plan.row.release_at_utc_s - now_s) * time_scale
        count = int(math.floor((ahead_s - REFINE_LEADS_S[0]) / TRACK_PERIOD_S - 1e-9))
        tracking = tuple(REFINE_LEADS_S[0] + TRACK_PERIOD_S * k for k in range(count, 0, -1))
        leads = tracking + leads
    return Timing(vehicle, plan, geometry, time_scale, plan.row.release_at_utc_s, leads)


def next_wake_s(state: Timing) -> float | None:
    """When the next :class:`Tick` has something to do (None: released, or a reading awaited)."""
    if state.released or state.reading_lead_s is not None:
        return None
    if state.leads_s:
        return state.release_at_utc_s - state.leads_s[0] / state.time_scale
    return state.release_at_utc_s


def step(state: Timing, event: Tick | Observed) -> tuple[Timing, list[Observe | Release]]:
    """The next state and the commands to carry out. Raises ValueError on an event the state
    does not allow (a tick or reading after the release, a reading nobody asked for, a tick
    while a reading is awaited)."""
    if state.released:
        raise ValueError(f"{state.id}: {type(event).__name__} after the release")
    if isinstance(event, Observed):
        if state.reading_lead_s is None:
            raise ValueError(f"{state.id}: a position nobody asked for")
        correction = _retime(state, event.observation, state.reading_lead_s)
        release_at = state.release_at_utc_s
        if correction.applied and correction.moved_s is not None:
            release_at += correction.moved_s
        return replace(
            state,
            release_at_utc_s=release_at,
            reading_lead_s=None,
            corrections=(*state.corrections, correction),
        ), []
    if state.reading_lead_s is not None:
        raise ValueError(f"{state.id}: a tick while its position is awaited")
    wake = next_wake_s(state)
    assert wake is not None
    if event.now_s < wake:
        return state, []
    if state.leads_s:
        lead, *rest = state.leads_s
        return replace(state, leads_s=tuple(rest), reading_lead_s=lead), [Observe(state.id)]
    row = state.plan.row
    release = Release(
        state.id,
        state.release_at_utc_s,
        row.predicted_a_utc_s,
        row.time_to_a_s,
        row.sensitivity,
        row.release_at_utc_s,
        state.corrections,
    )
    return replace(state, released=True), [release]


def _retime(state: Timing, obs: Observation | None, lead_s: float) -> Correction:
    """The correction a fresh observation taken ``lead_s`` before the release asks for,
    re-aiming it at T0 over A: refused (not applied) when it would exceed :data:`MAX_RETIME_S`;
    none without an observation or a release in the window."""
    release_at, plan, scale = state.release_at_utc_s, state.plan, state.time_scale
    if obs is None or plan.table is None:
        return Correction(lead_s, None, False)
    retimed = retime_release(
        plan.table,
        state.geometry.state(plan.frame, obs),
        plan.hold,
        (plan.t0_utc_s - obs.clock_s) * scale,
        (release_at - obs.clock_s) * scale,
        window_s=min(2.0 * lead_s, lead_s + 2.0 * MAX_RETIME_S) + 5.0,
    )
    if retimed is None:
        return Correction(lead_s, None, False)
    moved = obs.clock_s + retimed / scale - release_at
    # a large move means the reading or the circle model is off, not the plan: in SITL one of 9
    # releases was moved 9 s the wrong way; keep corrections to MAX_RETIME_S
    return Correction(lead_s, moved, abs(moved) * scale <= MAX_RETIME_S)
