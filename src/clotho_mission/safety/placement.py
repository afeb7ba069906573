"""Place each aircraft's hold and end loiter so that no two occupied volumes meet (pure).

The rules, in priority order (the fleet's ``deconfliction.priority``), each aircraft taking the
first candidate that keeps every pair at least R_safe apart against the aircraft already placed
(all their phases) and the routes of the others:

* hold: on the start route extended backwards (the release model and the lined-up arrival at A
  need that), at ``mission.hold_distance``, then farther back in steps of one hold diameter plus
  R_safe; at the route's altitude, then in altitude layers ``R_safe + 10 m`` apart (above first).
  The run-in from each hold is flown from every point of its circle (``run-in`` in
  :mod:`clotho_mission.safety.occupancy`), so a layer that another aircraft descends through while
  this one still circles is refused.
* end loiter: tangent to the arrival at B (centre one radius to the right, flown clockwise, or to
  the left, counter-clockwise), so the aircraft enters it without crossing it; then after a
  run-out waypoint straight ahead of B (one loiter diameter plus R_safe per step), at the route's
  altitude or an altitude layer reached on the run-out leg.

Margin: the routes, run-outs and end-loiter entries are flown as their missions command them,
within each mission's deviation tolerance of the plan (along and across the track), so a hold or
end loiter at exactly R_safe from another's planned route can come closer in flight (at N = 1000:
an end loiter 21.05 m from a route as planned, 19.69 m as commanded, its aircraft 0.1 s early at
B). The first candidate clear by R_safe + ``margin_m`` is taken (the pipeline passes both
vehicles' tolerances, 2 x ``mission.max_deviation``); when none is, the first that keeps R_safe.

A candidate must keep its circle and run-out leg out of every grown zone. Placed greedily, an
aircraft can take the place a later one needs (in a wind that brings B arrivals apart, a loiter
tangent at its B clear of a neighbour's route when it passes, but across every run-out of the
neighbour's own end): when one finds no candidate that keeps R_safe, the fleet is placed again
with it just before the first aircraft that blocked it (:func:`place_fleet`). When still no
candidate keeps R_safe, the best one is kept and the whole-flight check names the pair: a plan is
never made to look separated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import shapely

from clotho_mission.flight.release_model import SITL_MODEL, PursuitModel
from clotho_mission.mission.hold_speed import hold_airspeed_ms
from clotho_mission.mission.values import EndLoiter
from clotho_mission.safety.bounds import BoundsCache, box_gaps
from clotho_mission.safety.footprint import annulus
from clotho_mission.safety.occupancy import (
    ALTITUDE_BAND_M,
    Occupancy,
    TimedPhase,
    Track,
    Volume,
    end_loiter_volume,
    extend_track,
    loiter_band_m,
    runin_key,
    runin_phase,
)
from clotho_mission.safety.runin import RunInKey, remembered, runin_legs
from clotho_mission.safety.separation import losses, occupancy_box, pair_separation

#: vertical spacing of stacked holds and loiters beyond R_safe (m): room for altitude-keeping error
LAYER_MARGIN_M = 10.0
#: the lowest altitude (m above home) a hold or loiter is moved down to
MIN_LAYER_ALTITUDE_M = 30.0
MAX_STEPS = 5
MAX_LAYERS = 4
#: placements made again in another order when one aircraft cannot be separated (place_fleet)
MAX_REPAIRS = 8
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

    @property
    def band_m(self) -> float:
        return loiter_band_m(self.loiter_radius_m, self.wind_ms, self.airspeed_max_ms)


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
    step = 2 * (a.loiter_radius_m + a.band_m) + safety_m
    out = []
    for rank, alt in enumerate(layers(a.altitude_m, spacing_m)):
        for k in range(MAX_STEPS + 1):
            out.append((rank + k, HoldChoice(a.hold_distance_m + k * step, alt)))
    return [c for _, c in sorted(out, key=lambda x: x[0])]


def end_candidates(a: Aircraft, spacing_m: float, safety_m: float) -> list[EndLoiter]:
    """End loiters to try, tangent at B first, then after longer run-outs and in layers."""
    e, n, psi = a.goal
    r = a.loiter_radius_m
    step = 2 * (r + a.band_m) + safety_m
    ranked = []
    for rank, alt in enumerate(layers(a.altitude_m, spacing_m)):
        for k in range(MAX_STEPS + 1):
            d = k * step
            if k == 0 and rank > 0:
                continue  # a layer is reached on a run-out leg, not by climbing in the circle
            w = (e + d * math.cos(psi), n + d * math.sin(psi))
            for side in (1.0, -1.0):  # right of the heading (clockwise), then left
                centre = (w[0] + side * r * math.sin(psi), w[1] - side * r * math.cos(psi))
                ranked.append(
                    (rank + k, EndLoiter(centre, side * r, alt, w if d > 0 else None))
                )
    return [c for _, c in sorted(ranked, key=lambda x: x[0])]


def _hold(a: Aircraft, choice: HoldChoice) -> tuple[tuple[float, float, float, float], float]:
    """The hold (centre, altitude, signed radius) of ``choice`` and the run-in's airspeed."""
    e, n, psi = a.start
    ce, cn = e - choice.distance_m * math.cos(psi), n - choice.distance_m * math.sin(psi)
    v_a = a.speed_at_a_ms if a.airspeed_at_a_ms is None else a.airspeed_at_a_ms
    return (ce, cn, choice.altitude_m, a.loiter_radius_m), v_a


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
    runin_legs([_runin_key(a, choice, model) for a, choice in pairs])


def _runin_key(a: Aircraft, choice: HoldChoice, model: PursuitModel) -> RunInKey:
    hold, v_a = _hold(a, choice)
    return runin_key(hold, a.start[:2], v_a, model, hold_speed_ms=hold_speed_ms(a))


def hold_pieces(
    a: Aircraft, choice: HoldChoice, model: PursuitModel
) -> tuple[TimedPhase, Volume]:
    e, n, _ = a.start
    hold, v_a = _hold(a, choice)
    ce, cn = hold[0], hold[1]
    runin = runin_phase(a.id, hold, (e, n), a.altitude_m, v_a, model, hold_speed_ms=hold_speed_ms(a))
    release_by = float(max(runin.t_s[np.argmax(row)] for row in runin.valid))
    volume = Volume(
        a.id,
        "hold",
        (annulus(ce, cn, a.loiter_radius_m, a.band_m),),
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
    )
    return track, volume


def _route_phase(vid: str, track: Track) -> TimedPhase:
    t = np.asarray(track.t_s, dtype=float)
    return TimedPhase(
        vid, "route", t, track.east_m[None, :], track.north_m[None, :], track.up_m[None, :],
        np.ones((1, len(t)), dtype=bool),
    )


def _committed(a: Aircraft) -> Track:
    """The route with :data:`LEAD_M` of straight flight before A and after B."""
    e0, n0, h0 = a.start
    t_in = LEAD_M / a.speed_at_a_ms
    before = np.linspace(-t_in, 0.0, 21)[:-1]
    back = (before / t_in) * LEAD_M  # negative: metres before A
    out = extend_track(
        a.route,
        (a.goal[0] + LEAD_M * math.cos(a.goal[2]), a.goal[1] + LEAD_M * math.sin(a.goal[2]),
         a.altitude_m),
        a.speed_at_b_ms,
    )
    return Track(
        np.concatenate([before, out.t_s]),
        np.concatenate([e0 + back * math.cos(h0), out.east_m]),
        np.concatenate([n0 + back * math.sin(h0), out.north_m]),
        np.concatenate([np.full(len(before), a.altitude_m), out.up_m]),
    )


def _clear(union: Any | None, shapes: Sequence[Any]) -> bool:
    return union is None or all(not shapely.intersects(s, union) for s in shapes)


def _hold_clear(a: Aircraft, choice: HoldChoice, zones_union: Any | None) -> bool:
    """Whether the hold circle of ``choice`` and its line into A stay out of every grown zone."""
    e, n, psi = a.start
    ce = e - choice.distance_m * math.cos(psi)
    cn = n - choice.distance_m * math.sin(psi)
    circle = shapely.buffer(shapely.Point(ce, cn), a.loiter_radius_m).exterior
    return _clear(zones_union, [circle, shapely.LineString([(ce, cn), (e, n)])])


def place_fleet(
    fleet: Sequence[Aircraft],
    safety_distance_m: float,
    zones_union: Any | None = None,
    model: PursuitModel = SITL_MODEL,
    margin_m: float = 0.0,
) -> tuple[dict[str, Placement], list[str]]:
    """A placement per aircraft and notes on what moved or could not be separated.

    ``margin_m``: a candidate clear of the others by R_safe + margin is preferred (the first
    such one), then the first that keeps R_safe (module docstring: the commanded flight's room).
    The margin is a preference, never a cause of a loss: when the fleet placed with it leaves an
    aircraft inside R_safe, it is placed again without and the better of the two is kept (the
    10-aircraft corridor in 10 m/s from 90: with the margin an end loiter 18.3 m from a route).

    The aircraft are placed one after another in ``fleet`` order (the priority). When one of
    them finds no candidate that keeps R_safe, the aircraft whose placed hold or end blocks its
    best candidate were placed too greedily (an end loiter tangent at its B where a later
    aircraft's run-out must pass, say): the placement is made again with the blocked aircraft
    placed just before the first of its blockers, so that they take the candidates left around
    it, up to :data:`MAX_REPAIRS` times, and the pass that separates the most is kept. A fleet the
    first pass separates is placed exactly as without repairs."""
    best = _repaired(fleet, safety_distance_m, zones_union, model, margin_m)
    if best.blocked and margin_m > 0.0:
        bare = _repaired(fleet, safety_distance_m, zones_union, model, 0.0)
        if (len(bare.blocked), -bare.worst_m) < (len(best.blocked), -best.worst_m):
            best = bare
    out = {a.id: best.placements[a.id] for a in fleet}
    return out, list(best.notes)


def _repaired(
    fleet: Sequence[Aircraft],
    safety_distance_m: float,
    zones_union: Any | None,
    model: PursuitModel,
    margin_m: float,
) -> _Pass:
    """:func:`place_fleet` at one margin: the first pass, repaired while aircraft are blocked."""
    order = list(fleet)
    best = current = _place_in_order(order, safety_distance_m, zones_union, model, margin_m)
    tried = {tuple(a.id for a in order)}
    moves: tuple[str, ...] = ()
    for _ in range(MAX_REPAIRS):
        if not best.blocked:
            break
        ids = [a.id for a in order]
        # the first blocked aircraft that an aircraft placed before it blocks
        move = next(
            ((vid, [b for b in ids[: ids.index(vid)] if b in who])
             for vid, who in current.blocked if any(b in who for b in ids[: ids.index(vid)])),
            None,
        )  # fmt: skip
        if move is None:
            break  # only routes of aircraft placed later block: moving earlier cannot help
        vid, blockers = move
        moved = order[ids.index(vid)]
        order = [a for a in order if a.id != vid]
        order.insert(ids.index(blockers[0]), moved)
        key = tuple(a.id for a in order)
        if key in tried:
            break
        tried.add(key)
        moves += (
            f"{vid}: placed before {', '.join(blockers)}, whose hold or end placed first left it "
            f"no placement keeping {safety_distance_m:g} m",
        )
        current = _place_in_order(order, safety_distance_m, zones_union, model, margin_m)
        current = replace(current, notes=(*moves, *current.notes))
        if (len(current.blocked), -current.worst_m) < (len(best.blocked), -best.worst_m):
            best = current
    return best


@dataclass(frozen=True)
class _Pass:
    """One placement of the fleet in one order."""

    placements: dict[str, Placement]
    notes: tuple[str, ...]
    #: aircraft no candidate separated, in placement order, with the aircraft that blocked it
    blocked: tuple[tuple[str, frozenset[str]], ...]
    #: the closest approach left (inf: all separated)
    worst_m: float


def _place_in_order(
    fleet: Sequence[Aircraft],
    safety_distance_m: float,
    zones_union: Any | None,
    model: PursuitModel,
    margin_m: float = 0.0,
) -> _Pass:
    """Each aircraft in ``fleet`` order takes its first candidate clear of those placed before
    it and of the routes of the others (module docstring)."""
    spacing = safety_distance_m + LAYER_MARGIN_M
    # an aircraft not placed yet is at least on its route, plus the straight stretch into A and
    # out of B that every hold and end of its own will use: nobody may be placed on those
    routes = {a.id: Occupancy(a.id, (_route_phase(a.id, _committed(a)),), ()) for a in fleet}
    placed: dict[str, Occupancy] = {}
    out: dict[str, Placement] = {}
    notes: list[str] = []
    # broad phase: every aircraft's occupancy box as it stands (route, then placed); only those
    # within R_safe of a candidate's box are compared with it
    order = {a.id: k for k, a in enumerate(fleet)}
    lo_all = np.empty((len(fleet), 3))
    hi_all = np.empty((len(fleet), 3))
    for a in fleet:
        lo_all[order[a.id]], hi_all[order[a.id]] = occupancy_box(routes[a.id])
    cache = BoundsCache()
    # every aircraft's first hold candidate clear of the zones, flown in one batch (the later
    # ones when tried)
    first = [
        next((c for c in hold_candidates(a, spacing, safety_distance_m)
              if _hold_clear(a, c, zones_union)), None)
        for a in fleet if a.hold_distance_m is not None
    ]  # fmt: skip
    holders = [a for a in fleet if a.hold_distance_m is not None]
    prefetch_runins([(a, c) for a, c in zip(holders, first) if c is not None], model)

    keep_m = safety_distance_m + margin_m

    def conflicts(mine: Occupancy) -> tuple[float, frozenset[str]]:
        """The closest approach (m) of ``mine`` to everyone else (inf when clear by R_safe +
        margin) and the aircraft it comes closer than R_safe to."""
        worst = math.inf
        blockers: set[str] = set()
        lo, hi = occupancy_box(mine)
        near = box_gaps(lo_all, hi_all, lo, hi) <= keep_m
        near[order[mine.vehicle]] = False
        for k in np.nonzero(near)[0].tolist():
            other = fleet[k]
            against = placed.get(other.id, routes[other.id])
            hits = pair_separation(mine, against, cutoff_m=keep_m, bounds=cache)
            for hit in losses(hits, keep_m):
                worst = min(worst, hit.min_m)
                if hit.min_m < safety_distance_m:
                    blockers.add(other.id)
        cache.drop(mine.timed)  # a candidate's phases are not needed again
        return worst, frozenset(blockers)

    blocked: list[tuple[str, frozenset[str]]] = []
    worst_all = math.inf

    for a in fleet:
        hold = None
        hold_parts: tuple[TimedPhase, ...] = ()
        hold_volumes: tuple[Volume, ...] = ()
        route_only = (_route_phase(a.id, a.route),)
        if a.hold_distance_m is not None:
            options = hold_candidates(a, spacing, safety_distance_m)
            best: tuple[float, HoldChoice, frozenset[str]] | None = None
            kept: tuple[float, HoldChoice, frozenset[str]] | None = None  # first >= R_safe
            ahead = 1  # run-ins flown at once when one is missing: 1, 2, 4, ... distances
            for i, choice in enumerate(options):
                if not _hold_clear(a, choice, zones_union):
                    continue
                if not remembered(_runin_key(a, choice, model)):
                    later = [c for c in options[i:] if _hold_clear(a, c, zones_union)]
                    distances = list(dict.fromkeys(c.distance_m for c in later))[:ahead]
                    picks = [next(c for c in later if c.distance_m == d) for d in distances]
                    prefetch_runins([(a, c) for c in picks], model)
                    ahead *= 2
                runin, volume = hold_pieces(a, choice, model)
                worst, who = conflicts(Occupancy(a.id, (runin, *route_only), (volume,)))
                if math.isinf(worst):
                    best = (math.inf, choice, who)
                    break
                if kept is None and worst >= safety_distance_m:
                    kept = (math.inf, choice, who)
                if best is None or worst > best[0]:
                    best = (worst, choice, who)
            if best is None:
                best = (0.0, options[0], frozenset())
            if kept is not None and not math.isinf(best[0]):
                best = kept  # none clear by the margin: the first that keeps R_safe
            hold = best[1]
            if not math.isinf(best[0]):
                blocked.append((a.id, best[2]))
                worst_all = min(worst_all, best[0])
                notes.append(
                    f"{a.id}: no hold placement keeps {safety_distance_m:g} m from the others "
                    f"(best {best[0]:.1f} m)"
                )
            runin, volume = hold_pieces(a, hold, model)
            hold_parts, hold_volumes = (runin,), (volume,)
        end = None
        end_track = a.route
        end_volumes: tuple[Volume, ...] = ()
        if a.end_loiter:
            best_end: tuple[float, EndLoiter, frozenset[str]] | None = None
            kept_end: tuple[float, EndLoiter, frozenset[str]] | None = None  # first >= R_safe
            for cand in end_candidates(a, spacing, safety_distance_m):
                track, volume = end_pieces(a, cand)
                circle = shapely.buffer(shapely.Point(*cand.centre_en_m), a.loiter_radius_m)
                shapes = [circle.exterior]
                if cand.runout_en_m is not None:
                    shapes.append(shapely.LineString([a.goal[:2], cand.runout_en_m]))
                if not _clear(zones_union, shapes):
                    continue
                mine = Occupancy(
                    a.id, (*hold_parts, _route_phase(a.id, track)), (*hold_volumes, volume)
                )
                worst, who = conflicts(mine)
                if math.isinf(worst):
                    best_end = (math.inf, cand, who)
                    break
                if kept_end is None and worst >= safety_distance_m:
                    kept_end = (math.inf, cand, who)
                if best_end is None or worst > best_end[0]:
                    best_end = (worst, cand, who)
            if kept_end is not None and best_end is not None and not math.isinf(best_end[0]):
                best_end = kept_end  # none clear by the margin: the first that keeps R_safe
            if best_end is not None:
                end = best_end[1]
                end_track, volume = end_pieces(a, end)
                end_volumes = (volume,)
                if not math.isinf(best_end[0]):
                    if blocked and blocked[-1][0] == a.id:  # its hold was blocked too
                        blocked[-1] = (a.id, blocked[-1][1] | best_end[2])
                    else:
                        blocked.append((a.id, best_end[2]))
                    worst_all = min(worst_all, best_end[0])
                    notes.append(
                        f"{a.id}: no end-loiter placement keeps {safety_distance_m:g} m from the "
                        f"others (best {best_end[0]:.1f} m)"
                    )
            else:
                notes.append(f"{a.id}: every end-loiter placement enters a no-fly zone")
        placed[a.id] = Occupancy(
            a.id, (*hold_parts, _route_phase(a.id, end_track)), (*hold_volumes, *end_volumes)
        )
        lo_all[order[a.id]], hi_all[order[a.id]] = occupancy_box(placed[a.id])
        out[a.id] = Placement(hold, end)
    return _Pass(out, tuple(notes), tuple(blocked), worst_all)
