"""What one hold or end-loiter candidate is and occupies, for :mod:`.placement` (pure).

The candidates (holds on the start route extended backwards, end loiters tangent at B or after a
run-out, in altitude layers) in the order :mod:`.placement` tries them, and the phases and
volumes each one adds to its aircraft's whole flight: the run-in flown from every point of the
hold circle, the hold annulus, the run-out past B and the end-loiter annulus.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from clotho_mission.flight.release_model import PursuitModel
from clotho_mission.mission.hold_speed import hold_airspeed_ms
from clotho_mission.mission.values import EndLoiter
from clotho_mission.safety.loiter_ring import LoiterScaling, flown_hold, flown_radius_m, loiter_ring
from clotho_mission.safety.occupancy import (
    ALTITUDE_BAND_M,
    TimedPhase,
    Track,
    Volume,
    end_loiter_volume,
    extend_track,
    loiter_band_m,
    runin_key,
    runin_phase,
)
from clotho_mission.safety.runin import RunInKey, runin_legs

#: vertical spacing of stacked holds and loiters beyond R_safe (m): room for altitude-keeping error
LAYER_MARGIN_M = 10.0
#: the lowest altitude (m above home) a hold or loiter is moved down to
MIN_LAYER_ALTITUDE_M = 30.0
MAX_STEPS = 5
MAX_LAYERS = 4
#: the straight flight into A and out of B that every placement of an aircraft shares (m)
LEAD_M = 150.0


@dataclass(frozen=True)
class HoldChoice:
    distance_m: float
    altitude_m: float


@dataclass(frozen=True)
class Placement:
    hold: HoldChoice | None
    end: EndLoiter | None


@dataclass(frozen=True)
class Aircraft:
    """What placement needs of one aircraft: its timed route (t = 0 at A, ending at B), poses of A
    and B (ENU m, rad), route altitude, loiter radius, hold distance, speeds at A and B."""

    id: str
    route: Track
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    altitude_m: float
    loiter_radius_m: float
    hold_distance_m: float | None  # None: no hold (start: immediate)
    end_loiter: bool
    speed_at_a_ms: float
    speed_at_b_ms: float
    #: wind speed (m/s) and the top airspeed its loiters are flown at: widens their rings
    wind_ms: float = 0.0
    airspeed_max_ms: float = 0.0
    #: the true airspeed at A, which the run-in is flown at (None: ``speed_at_a_ms``, still air)
    airspeed_at_a_ms: float | None = None
    #: the site's scaling of loiter radii by the autopilot (:mod:`.loiter_ring`; None: none)
    loiter_scaling: LoiterScaling | None = None

    @property
    def band_m(self) -> float:
        return loiter_band_m(self.loiter_radius_m, self.wind_ms, self.airspeed_max_ms)

    def flown_radius_m(self, altitude_m: float) -> float:
        """The largest radius its loiters are circled at ``altitude_m`` (m above home)."""
        return flown_radius_m(self.loiter_radius_m, altitude_m, self.loiter_scaling)

    def loiter_step_m(self, altitude_m: float, safety_m: float) -> float:
        """One loiter ring's outer diameter at ``altitude_m`` plus R_safe: the step between two
        candidates' centres."""
        return 2 * (self.flown_radius_m(altitude_m) + self.band_m) + safety_m


def layers(altitude_m: float, spacing_m: float) -> list[float]:
    """The route's altitude, then layers above and below it alternately (above first)."""
    out = [altitude_m]
    for k in range(1, MAX_LAYERS + 1):
        out.append(altitude_m + k * spacing_m)
        if altitude_m - k * spacing_m >= MIN_LAYER_ALTITUDE_M:
            out.append(altitude_m - k * spacing_m)
    return out


def hold_candidates(a: Aircraft, spacing_m: float, safety_m: float) -> list[HoldChoice]:
    """Hold positions to try, nearest to the given one first (module docstring)."""
    if a.hold_distance_m is None:
        raise ValueError(f"{a.id} starts without a hold")
    out = []
    for rank, alt in enumerate(layers(a.altitude_m, spacing_m)):
        step = a.loiter_step_m(alt, safety_m)
        for k in range(MAX_STEPS + 1):
            out.append((rank + k, HoldChoice(a.hold_distance_m + k * step, alt)))
    return [c for _, c in sorted(out, key=lambda x: x[0])]


def end_candidates(a: Aircraft, spacing_m: float, safety_m: float) -> list[EndLoiter]:
    """End loiters to try, tangent at B first, then after longer run-outs and in layers."""
    e, n, psi = a.goal
    r = a.loiter_radius_m
    ranked = []
    for rank, alt in enumerate(layers(a.altitude_m, spacing_m)):
        step = a.loiter_step_m(alt, safety_m)
        for k in range(MAX_STEPS + 1):
            d = k * step
            if k == 0 and rank > 0:
                continue  # a layer is reached on a run-out leg, not by climbing in the circle
            w = (e + d * math.cos(psi), n + d * math.sin(psi))
            for side in (1.0, -1.0):  # right of the heading (clockwise), then left
                centre = (w[0] + side * r * math.sin(psi), w[1] - side * r * math.cos(psi))
                ranked.append((rank + k, EndLoiter(centre, side * r, alt, w if d > 0 else None)))
    return [c for _, c in sorted(ranked, key=lambda x: x[0])]


def hold_of(a: Aircraft, choice: HoldChoice) -> tuple[tuple[float, float, float, float], float]:
    """The hold (centre, altitude, signed radius as circled: where its releases start) of
    ``choice`` and the run-in's airspeed."""
    e, n, psi = a.start
    ce, cn = e - choice.distance_m * math.cos(psi), n - choice.distance_m * math.sin(psi)
    v_a = a.speed_at_a_ms if a.airspeed_at_a_ms is None else a.airspeed_at_a_ms
    return flown_hold((ce, cn, choice.altitude_m, a.loiter_radius_m), a.loiter_scaling), v_a


def hold_speed_ms(a: Aircraft) -> float:
    """The true airspeed the mission will fly ``a``'s hold at (mission.hold_speed's rule, in the
    strongest wind, as the pipeline builds it)."""
    v_a = a.speed_at_a_ms if a.airspeed_at_a_ms is None else a.airspeed_at_a_ms
    if a.airspeed_max_ms <= 0.0:
        return v_a
    return hold_airspeed_ms(v_a, a.wind_ms, a.airspeed_max_ms)


def prefetch_runins(pairs: Sequence[tuple[Aircraft, HoldChoice]], model: PursuitModel) -> None:
    """Fly the run-ins of these candidates in one batch (:mod:`.runin` remembers them), so that
    :func:`hold_pieces` finds them; the altitude does not matter to a run-in."""
    runin_legs([runin_key_of(a, choice, model) for a, choice in pairs])


def runin_key_of(a: Aircraft, choice: HoldChoice, model: PursuitModel) -> RunInKey:
    hold, v_a = hold_of(a, choice)
    return runin_key(hold, a.start[:2], v_a, model, hold_speed_ms=hold_speed_ms(a))


def hold_pieces(a: Aircraft, choice: HoldChoice, model: PursuitModel) -> tuple[TimedPhase, Volume]:
    e, n, _ = a.start
    hold, v_a = hold_of(a, choice)
    ce, cn = hold[0], hold[1]
    runin = runin_phase(
        a.id, hold, (e, n), a.altitude_m, v_a, model, hold_speed_ms=hold_speed_ms(a)
    )
    release_by = float(max(runin.t_s[np.argmax(row)] for row in runin.valid))
    volume = Volume(
        a.id,
        "hold",
        (loiter_ring(ce, cn, a.loiter_radius_m, a.band_m, choice.altitude_m, a.loiter_scaling),),
        choice.altitude_m - ALTITUDE_BAND_M,
        choice.altitude_m + ALTITUDE_BAND_M,
        -math.inf,
        release_by,
    )
    return runin, volume


def end_pieces(a: Aircraft, choice: EndLoiter) -> tuple[Track, Volume]:
    track = a.route
    entry = (float(track.east_m[-1]), float(track.north_m[-1]))
    entry_up = a.altitude_m
    if choice.runout_en_m is not None:
        track = extend_track(track, (*choice.runout_en_m, choice.altitude_m), a.speed_at_b_ms)
        entry, entry_up = choice.runout_en_m, choice.altitude_m
    volume = end_loiter_volume(
        a.id,
        choice.centre_en_m,
        choice.signed_radius_m,
        choice.altitude_m,
        entry,
        entry_up,
        float(track.t_s[-1]),
        a.wind_ms,
        a.airspeed_max_ms,
        scaling=a.loiter_scaling,
    )
    return track, volume


def route_phase(vid: str, track: Track) -> TimedPhase:
    t = np.asarray(track.t_s, dtype=float)
    return TimedPhase(
        vid,
        "route",
        t,
        track.east_m[None, :],
        track.north_m[None, :],
        track.up_m[None, :],
        np.ones((1, len(t)), dtype=bool),
    )


def runout_phase(vid: str, track: Track, route: Track) -> TimedPhase | None:
    """The part of ``track`` past the end of ``route`` (from B, the run-out), None if none."""
    k = len(route.t_s) - 1
    if len(track.t_s) <= k + 1:
        return None
    tail = Track(track.t_s[k:], track.east_m[k:], track.north_m[k:], track.up_m[k:])
    return route_phase(vid, tail)


def committed_track(a: Aircraft) -> Track:
    """The route with :data:`LEAD_M` of straight flight before A and after B."""
    e0, n0, h0 = a.start
    t_in = LEAD_M / a.speed_at_a_ms
    before = np.linspace(-t_in, 0.0, 21)[:-1]
    back = (before / t_in) * LEAD_M  # negative: metres before A
    out = extend_track(
        a.route,
        (
            a.goal[0] + LEAD_M * math.cos(a.goal[2]),
            a.goal[1] + LEAD_M * math.sin(a.goal[2]),
            a.altitude_m,
        ),
        a.speed_at_b_ms,
    )
    return Track(
        np.concatenate([before, out.t_s]),
        np.concatenate([e0 + back * math.cos(h0), out.east_m]),
        np.concatenate([n0 + back * math.sin(h0), out.north_m]),
        np.concatenate([np.full(len(before), a.altitude_m), out.up_m]),
    )


def shapes_clear(union: Any | None, shapes: Sequence[Any]) -> bool:
    return union is None or all(not shapely.intersects(s, union) for s in shapes)


def hold_clear(a: Aircraft, choice: HoldChoice, zones_union: Any | None) -> bool:
    """Whether the hold circle of ``choice`` (as circled) and its line into A stay out of every
    grown zone."""
    e, n, psi = a.start
    ce = e - choice.distance_m * math.cos(psi)
    cn = n - choice.distance_m * math.sin(psi)
    circle = shapely.buffer(shapely.Point(ce, cn), a.flown_radius_m(choice.altitude_m)).exterior
    return shapes_clear(zones_union, [circle, shapely.LineString([(ce, cn), (e, n)])])
