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
B). The first candidate whose own pieces (the run-in and the hold; the run-out and the end
loiter) are clear of the others by R_safe + ``margin_m`` is taken (the pipeline passes both
vehicles' tolerances, 2 x ``mission.max_deviation``); when none is, the first that keeps R_safe.
The route is not a candidate's piece: it is the same for every candidate, and where the
deconfliction leaves it between R_safe and R_safe + margin of another's, judging whole flights
made every candidate fail the margin (all 42 holds and 72 end loiters of two zone-field aircraft
were tried, 1.3 s of a 3.5 s ``plan``).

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
from clotho_mission.safety.bounds import BoundsCache, box_gaps
from clotho_mission.safety.occupancy import Occupancy, TimedPhase, Volume
from clotho_mission.safety.placement_pieces import (
    LAYER_MARGIN_M,
    Aircraft,
    HoldChoice,
    Placement,
    committed_track,
    end_candidates,
    end_pieces,
    hold_candidates,
    hold_clear,
    hold_pieces,
    prefetch_runins,
    route_phase,
    runin_key_of,
    runout_phase,
    shapes_clear,
)
from clotho_mission.safety.runin import remembered
from clotho_mission.safety.separation import losses, occupancy_box, pair_separation

__all__ = ["Aircraft", "HoldChoice", "Placement", "place_fleet"]

#: placements made again in another order when one aircraft cannot be separated (place_fleet)
MAX_REPAIRS = 8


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
    routes = {a.id: Occupancy(a.id, (route_phase(a.id, committed_track(a)),), ()) for a in fleet}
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
              if hold_clear(a, c, zones_union)), None)
        for a in fleet if a.hold_distance_m is not None
    ]  # fmt: skip
    holders = [a for a in fleet if a.hold_distance_m is not None]
    prefetch_runins([(a, c) for a, c in zip(holders, first) if c is not None], model)

    keep_m = safety_distance_m + margin_m

    def conflicts(mine: Occupancy, drop: bool = True) -> tuple[float, frozenset[str]]:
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
        if drop:
            cache.drop(mine.timed)  # a candidate's phases are not needed again
        return worst, frozenset(blockers)

    def choose(
        fixed: tuple[float, frozenset[str]], tried: list[tuple[float, frozenset[str], Any]]
    ) -> tuple[float, Any, frozenset[str]]:
        """Of the candidates tried in order, (their own pieces' closest approach, blockers,
        candidate), the first whose pieces are clear by R_safe + margin (the last tried, if
        any), else the first that keeps R_safe, else the one that comes least close; with
        what the aircraft's fixed parts come to (``fixed``: its route, the hold chosen
        before its end) as (closest approach, candidate, blockers)."""
        whole = [(min(fixed[0], w), c, fixed[1] | who) for w, who, c in tried]
        if math.isinf(tried[-1][0]):
            return whole[-1]
        kept = next((x for x in whole if x[0] >= safety_distance_m), None)
        return kept if kept is not None else max(whole, key=lambda x: x[0])

    blocked: list[tuple[str, frozenset[str]]] = []
    worst_all = math.inf

    for a in fleet:
        hold = None
        hold_parts: tuple[TimedPhase, ...] = ()
        hold_volumes: tuple[Volume, ...] = ()
        route_only = (route_phase(a.id, a.route),)
        if a.hold_distance_m is not None:
            options = hold_candidates(a, spacing, safety_distance_m)
            # the route is the same whatever the hold: how close it comes is counted once, and
            # a candidate is judged by its own pieces (the run-in and the hold), so that a route
            # that passes within the margin of another (the deconfliction's, >= R_safe) does
            # not make every candidate fail the margin (and every one be tried)
            fixed = conflicts(Occupancy(a.id, route_only, ()), drop=False)
            tried: list[tuple[float, frozenset[str], Any]] = []
            ahead = 1  # run-ins flown at once when one is missing: 1, 2, 4, ... distances
            for i, choice in enumerate(options):
                if not hold_clear(a, choice, zones_union):
                    continue
                if not remembered(runin_key_of(a, choice, model)):
                    later = [c for c in options[i:] if hold_clear(a, c, zones_union)]
                    distances = list(dict.fromkeys(c.distance_m for c in later))[:ahead]
                    picks = [next(c for c in later if c.distance_m == d) for d in distances]
                    prefetch_runins([(a, c) for c in picks], model)
                    ahead *= 2
                runin, volume = hold_pieces(a, choice, model)
                tried.append((*conflicts(Occupancy(a.id, (runin,), (volume,))), choice))
                if math.isinf(tried[-1][0]):
                    break
            best = choose(fixed, tried) if tried else (0.0, options[0], frozenset())
            hold = best[1]
            if best[0] < safety_distance_m:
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
            # as for the hold: the route and the hold are counted once, a candidate by its own
            # pieces (the run-out past B and the loiter)
            fixed = conflicts(
                Occupancy(a.id, (*hold_parts, route_phase(a.id, a.route)), hold_volumes),
                drop=False,
            )
            tried_ends: list[tuple[float, frozenset[str], Any]] = []
            for cand in end_candidates(a, spacing, safety_distance_m):
                track, volume = end_pieces(a, cand)
                circle = shapely.buffer(
                    shapely.Point(*cand.centre_en_m), a.flown_radius_m(cand.altitude_m)
                )
                shapes = [circle.exterior]
                if cand.runout_en_m is not None:
                    shapes.append(shapely.LineString([a.goal[:2], cand.runout_en_m]))
                if not shapes_clear(zones_union, shapes):
                    continue
                runout = runout_phase(a.id, track, a.route)
                mine = Occupancy(a.id, () if runout is None else (runout,), (volume,))
                tried_ends.append((*conflicts(mine), cand))
                if math.isinf(tried_ends[-1][0]):
                    break
            if tried_ends:
                best_end = choose(fixed, tried_ends)
                end = best_end[1]
                end_track, volume = end_pieces(a, end)
                end_volumes = (volume,)
                if best_end[0] < safety_distance_m:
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
            a.id, (*hold_parts, route_phase(a.id, end_track)), (*hold_volumes, *end_volumes)
        )
        lo_all[order[a.id]], hi_all[order[a.id]] = occupancy_box(placed[a.id])
        out[a.id] = Placement(hold, end)
    return _Pass(out, tuple(notes), tuple(blocked), worst_all)
