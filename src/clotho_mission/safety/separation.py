"""One separation check over the whole flight of every pair of aircraft (pure).

Every pair of phases of two aircraft (:mod:`clotho_mission.safety.occupancy`) whose times can
overlap is compared in 3-D:

* timed with timed: on a common grid :data:`~clotho_mission.safety.occupancy.SAMPLE_DT_S` apart,
  every alternative of one against every alternative of the other (the run-in's release points);
* timed with a volume: every sample inside the volume's window against its footprint (horizontal
  distance, shapely) and its altitude band (vertical gap), combined as ``hypot``;
* volume with volume: when their windows overlap, the distance between footprints and between
  altitude bands, combined the same way.

The horizontal and vertical gaps of volumes combine into a lower bound of the true 3-D distance.
Sampling can miss at most ``closing speed x dt / 2`` (2.5 m at 50 m/s closing, dt = 0.1 s); the
route's exact dense check stays in :mod:`clotho_mission.timing.verify`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from clotho_mission.geometry.proximity import separation_m
from clotho_mission.safety.bounds import (
    BinnedBoxes,
    BoundsCache,
    near_instants,
    timed_timed_bound,
    timed_volume_bound,
)
from clotho_mission.safety.footprint import Ring
from clotho_mission.safety.occupancy import SAMPLE_DT_S, Occupancy, TimedPhase, Volume

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PhaseApproach:
    """The closest two aircraft come while ``a`` is in ``phase_a`` and ``b`` in ``phase_b``.

    ``t_s`` and ``place_en_m`` (midpoint, ENU) are known where at least one phase is timed.
    ``advisory``: one of the phases is flown when the operator decides (a takeoff and the climb
    to the hold), so a small distance asks for the launches to be sequenced rather than proving a
    loss of separation."""

    a: str
    phase_a: str
    b: str
    phase_b: str
    min_m: float
    t_s: float | None
    place_en_m: tuple[float, float] | None
    advisory: bool = False

    @property
    def phases(self) -> str:
        """'route/end loiter' style label, sorted so the same pair of phases reads the same."""
        return "/".join(sorted((self.phase_a, self.phase_b)))

    def message(self, safety_distance_m: float) -> str:
        when = f" at t = {self.t_s:.1f} s" if self.t_s is not None else ""
        where = (
            f" near E {self.place_en_m[0]:.0f} m, N {self.place_en_m[1]:.0f} m"
            if self.place_en_m is not None
            else ""
        )
        return (
            f"{self.a} ({self.phase_a}) and {self.b} ({self.phase_b}) come {self.min_m:.1f} m "
            f"apart{when}{where} (safety distance {safety_distance_m:g} m)"
        )


def whole_flight_separation(occupancies: Sequence[Occupancy]) -> list[PhaseApproach]:
    """The closest approach of every pair of aircraft in every pair of their phases."""
    out: list[PhaseApproach] = []
    for i, oa in enumerate(occupancies):
        for ob in occupancies[i + 1 :]:
            out += pair_separation(oa, ob)
    return out


def pair_separation(
    oa: Occupancy, ob: Occupancy, cutoff_m: float = math.inf, bounds: BoundsCache | None = None
) -> list[PhaseApproach]:
    """Every pair of phases of two aircraft. Pairs of phases whose bounding boxes are farther than
    ``cutoff_m`` apart are skipped (a search for losses passes R_safe; reports keep every one);
    with ``bounds``, also those whose time-binned boxes (:mod:`clotho_mission.safety.bounds`)
    are: they cannot come closer than ``cutoff_m`` either."""
    out: list[PhaseApproach] = []
    binned = bounds is not None and math.isfinite(cutoff_m)
    for pa in oa.timed:
        for pb in ob.timed:
            if _box_gap(_box(pa), _box(pb)) > cutoff_m:
                continue
            if binned and timed_timed_bound(bounds.of(pa), bounds.of(pb)) > cutoff_m:  # type: ignore[union-attr]
                continue
            near = (bounds.of(pa), bounds.of(pb), cutoff_m) if binned else None  # type: ignore[union-attr]
            hit = _timed_timed(pa, pb, near=near)
            if hit is not None:
                out.append(hit)
        for vb in ob.volumes:
            if _box_gap(_box(pa), _volume_box(vb)) > cutoff_m:
                continue
            if binned and _volume_bound(bounds.of(pa), vb) > cutoff_m:  # type: ignore[union-attr]
                continue
            hit = _timed_volume(pa, vb, flip=False)
            if hit is not None:
                out.append(hit)
    for va in oa.volumes:
        for pb in ob.timed:
            if _box_gap(_box(pb), _volume_box(va)) > cutoff_m:
                continue
            if binned and _volume_bound(bounds.of(pb), va) > cutoff_m:  # type: ignore[union-attr]
                continue
            hit = _timed_volume(pb, va, flip=True)
            if hit is not None:
                out.append(hit)
        for vb in ob.volumes:
            hit = _volume_volume(va, vb)
            if hit is not None:
                out.append(hit)
    return out


def closest_approaches(
    tracks: Mapping[str, Any], dt_s: float = SAMPLE_DT_S, phase: str = "route"
) -> list[PhaseApproach]:
    """Every pair's closest 3-D approach over the time both are flying: ``tracks`` maps an id to
    a timed track ``(t_s, east_m, north_m, up_m)`` (planned, commanded or flown alike), sampled
    ``dt_s`` apart on the common time."""
    phases = {
        vid: TimedPhase(
            vid,
            phase,
            np.asarray(tr[0], dtype=float),
            np.asarray(tr[1], dtype=float)[None, :],
            np.asarray(tr[2], dtype=float)[None, :],
            np.asarray(tr[3], dtype=float)[None, :],
            np.ones((1, len(tr[0])), dtype=bool),
        )
        for vid, tr in tracks.items()
    }
    ids = list(phases)
    out = []
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            hit = _timed_timed(phases[a], phases[b], dt_s)
            if hit is not None:
                out.append(hit)
    return out


Box = tuple[float, float, float, float, float, float]


def _volume_bound(boxes: BinnedBoxes, v: Volume) -> float:
    return timed_volume_bound(boxes, _volume_box(v), v.t_from_s, v.t_to_s)


def _box(p: TimedPhase) -> Box:
    """East, north and up extent of a timed phase (every alternative)."""
    return p.extent


def _volume_box(v: Volume) -> Box:
    e0, n0, e1, n1 = math.inf, math.inf, -math.inf, -math.inf
    for part in v.parts:
        xs: tuple[float, ...]
        ys: tuple[float, ...]
        if isinstance(part, Ring):
            xs, ys, pad = (part.east_m,), (part.north_m,), part.outer_m
        else:
            xs, ys, pad = part.east_m, part.north_m, part.half_width_m
        e0, e1 = min(e0, min(xs) - pad), max(e1, max(xs) + pad)
        n0, n1 = min(n0, min(ys) - pad), max(n1, max(ys) + pad)
    return (e0, e1, n0, n1, v.floor_m, v.ceiling_m)


def occupancy_box(occ: Occupancy) -> tuple[FloatArray, FloatArray]:
    """(east, north, up) minima and maxima of everything an occupancy holds."""
    boxes = [_box(p) for p in occ.timed] + [_volume_box(v) for v in occ.volumes]
    if not boxes:
        return np.full(3, np.inf), np.full(3, -np.inf)
    arr = np.array(boxes)
    return arr[:, 0::2].min(axis=0), arr[:, 1::2].max(axis=0)


def _box_gap(a: Box, b: Box) -> float:
    """A lower bound of the distance between anything in two boxes (m)."""
    gaps = [max(0.0, b[2 * k] - a[2 * k + 1], a[2 * k] - b[2 * k + 1]) for k in range(3)]
    return math.sqrt(sum(g * g for g in gaps))


def _timed_timed(
    pa: TimedPhase,
    pb: TimedPhase,
    dt_s: float = SAMPLE_DT_S,
    near: tuple[BinnedBoxes, BinnedBoxes, float] | None = None,
) -> PhaseApproach | None:
    """The closest approach of two timed phases on their common grid. ``near`` (both phases'
    binned boxes and a cutoff): only the grid's instants in time bins whose boxes come within
    the cutoff are compared, so an approach closer than the cutoff is found exactly (the same
    distance, instant and place: every instant closer lies in such a bin) and a farther one may
    be reported farther than it is, or not at all."""
    t0 = max(float(pa.t_s[0]), float(pb.t_s[0]))
    t1 = min(float(pa.t_s[-1]), float(pb.t_s[-1]))
    if t1 < t0:
        return None
    n = max(2, int(math.ceil((t1 - t0) / dt_s)) + 1)
    grid = np.linspace(t0, t1, n)
    if near is not None:
        grid = grid[near_instants(grid, *near)]
        if not len(grid):
            return None
    ea, na, ua, ma = _resample(pa, grid)
    eb, nb, ub, mb = _resample(pb, grid)
    d = separation_m(
        np.stack([ea, na], axis=-1)[:, None], np.stack([eb, nb], axis=-1)[None], ua[:, None], ub[None]
    )
    d = np.where(ma[:, None, :] & mb[None, :, :], d, np.inf)
    flat = int(np.argmin(d))
    ka, kb, k = np.unravel_index(flat, d.shape)
    if not math.isfinite(float(d[ka, kb, k])):
        return None
    mid = (0.5 * (ea[ka, k] + eb[kb, k]), 0.5 * (na[ka, k] + nb[kb, k]))
    return PhaseApproach(
        pa.vehicle,
        pa.phase,
        pb.vehicle,
        pb.phase,
        float(d[ka, kb, k]),
        float(grid[k]),
        (float(mid[0]), float(mid[1])),
    )


def _resample(
    p: TimedPhase, grid: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Every alternative of ``p`` linearly interpolated at ``grid`` (clamped at the ends)."""
    t = p.t_s
    hi = np.clip(np.searchsorted(t, grid, side="left"), 1, max(len(t) - 1, 1))
    lo = hi - 1
    span = np.where(t[hi] > t[lo], t[hi] - t[lo], 1.0)
    w = np.clip((grid - t[lo]) / span, 0.0, 1.0) if len(t) > 1 else np.zeros(len(grid))
    if len(t) == 1:
        lo = hi = np.zeros(len(grid), dtype=int)

    def at(x: FloatArray) -> FloatArray:
        return x[:, lo] * (1.0 - w) + x[:, hi] * w

    valid = p.valid[:, np.where(w < 0.5, lo, hi)]
    return at(p.east_m), at(p.north_m), at(p.up_m), valid


def _timed_volume(p: TimedPhase, v: Volume, *, flip: bool) -> PhaseApproach | None:
    inside = (p.t_s >= v.t_from_s) & (p.t_s <= v.t_to_s)
    mask = p.valid & inside[None, :]
    if not mask.any():
        return None
    e, n, u = p.east_m[mask], p.north_m[mask], p.up_m[mask]
    t = np.broadcast_to(p.t_s[None, :], p.valid.shape)[mask]
    horizontal = v.horizontal_distance_m(e, n)
    vertical = np.maximum(0.0, np.maximum(v.floor_m - u, u - v.ceiling_m))
    d = np.hypot(horizontal, vertical)
    k = int(np.argmin(d))
    place = (float(e[k]), float(n[k]))
    advice = v.operator_timed
    if flip:
        return PhaseApproach(
            v.vehicle, v.phase, p.vehicle, p.phase, float(d[k]), float(t[k]), place, advice
        )
    return PhaseApproach(
        p.vehicle, p.phase, v.vehicle, v.phase, float(d[k]), float(t[k]), place, advice
    )


def _volume_volume(va: Volume, vb: Volume) -> PhaseApproach | None:
    if va.t_from_s > vb.t_to_s or vb.t_from_s > va.t_to_s:
        return None
    horizontal = float(shapely.distance(va.footprint, vb.footprint))
    vertical = max(0.0, va.floor_m - vb.ceiling_m, vb.floor_m - va.ceiling_m)
    place = None
    if horizontal == 0.0:
        overlap = shapely.intersection(va.footprint, vb.footprint)
        if not overlap.is_empty:
            c = shapely.centroid(overlap)
            place = (float(c.x), float(c.y))
    return PhaseApproach(
        va.vehicle,
        va.phase,
        vb.vehicle,
        vb.phase,
        math.hypot(horizontal, vertical),
        None,
        place,
        advisory=va.operator_timed or vb.operator_timed,
    )


def per_phase_minimum(approaches: Sequence[PhaseApproach]) -> dict[str, PhaseApproach]:
    """The closest approach for each pair of phases ('hold/hold', 'end loiter/route', ...)."""
    best: dict[str, PhaseApproach] = {}
    for a in approaches:
        key = a.phases
        if key not in best or a.min_m < best[key].min_m:
            best[key] = a
    return dict(sorted(best.items()))


def losses(approaches: Sequence[PhaseApproach], safety_distance_m: float) -> list[PhaseApproach]:
    """Approaches closer than the safety distance that are not mere advice."""
    return [a for a in approaches if a.min_m < safety_distance_m - 1e-6 and not a.advisory]
