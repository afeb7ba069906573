"""The whole-flight separation of a large fleet without comparing every pair of phases (pure).

:func:`clotho_mission.safety.separation.whole_flight_separation` compares every pair of phases
of every pair of aircraft: N (N - 1) / 2 pairs, each on a common time grid, too slow for 1000
aircraft. What the whole-flight report keeps of that list is (a) every approach closer than
R_safe (losses and advice), (b) the closest approach of each pair of phases ('route/hold', ...)
and (c) the closest non-advisory approach overall. :func:`search_approaches` finds exactly these
with a spatial index:

* every phase gets cheap lower bounds of its distance to others (:mod:`clotho_mission.safety.
  bounds`: time-binned boxes for timed phases, one box for a volume);
* a broad phase (shapely STRtree, per time bin for timed phases) lists the pairs of phases whose
  bound is within a distance D, starting at D = R_safe, and each is compared exactly as before;
* a pair of phases (or the overall minimum) is settled once its closest approach found is within
  D: every pair not compared has a bound above D, so it cannot be closer. D doubles for what is
  not settled, until nothing is, or D spans the whole fleet (then every pair was compared).

The approaches are returned in the order the all-pairs check lists them, so ties resolve alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from clotho_mission.safety.bounds import (
    BIN_S,
    BinnedBoxes,
    binned_boxes,
    box_gaps,
    timed_timed_bound,
    timed_volume_bound,
)
from clotho_mission.safety.occupancy import Occupancy, TimedPhase, Volume
from clotho_mission.safety.separation import (
    PhaseApproach,
    _timed_timed,
    _timed_volume,
    _volume_box,
    _volume_volume,
)


@dataclass(frozen=True, eq=False)
class _Item:
    """One phase of one aircraft: its place in the all-pairs order and its bounds."""

    vehicle: int
    is_volume: bool
    index: int
    name: str
    timed: TimedPhase | None
    volume: Volume | None
    boxes: BinnedBoxes | None
    box: tuple[float, float, float, float, float, float]
    advisory: bool


def _items(occupancies: Sequence[Occupancy]) -> list[_Item]:
    out = []
    for v, occ in enumerate(occupancies):
        for k, p in enumerate(occ.timed):
            bb = binned_boxes(p)
            lo, hi = bb.lo.min(axis=0), bb.hi.max(axis=0)
            box = (lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])
            out.append(_Item(v, False, k, p.phase, p, None, bb, tuple(map(float, box)), False))  # type: ignore[arg-type]
        for k, vol in enumerate(occ.volumes):
            out.append(
                _Item(v, True, k, vol.phase, None, vol, None, _volume_box(vol), vol.operator_timed)
            )
    return out


def _key(a: _Item, b: _Item) -> str:
    return "/".join(sorted((a.name, b.name)))


def _compare(a: _Item, b: _Item) -> PhaseApproach | None:
    """Exactly what pair_separation computes for these two phases (``a`` of the lower index)."""
    if not a.is_volume and not b.is_volume:
        assert a.timed is not None and b.timed is not None
        return _timed_timed(a.timed, b.timed)
    if not a.is_volume:
        assert a.timed is not None and b.volume is not None
        return _timed_volume(a.timed, b.volume, flip=False)
    if not b.is_volume:
        assert b.timed is not None and a.volume is not None
        return _timed_volume(b.timed, a.volume, flip=True)
    assert a.volume is not None and b.volume is not None
    return _volume_volume(a.volume, b.volume)


def _bound(a: _Item, b: _Item) -> float:
    if not a.is_volume and not b.is_volume:
        assert a.boxes is not None and b.boxes is not None
        return timed_timed_bound(a.boxes, b.boxes)
    if a.is_volume and b.is_volume:
        assert a.volume is not None and b.volume is not None
        va, vb = a.volume, b.volume
        if va.t_from_s > vb.t_to_s or vb.t_from_s > va.t_to_s:
            return math.inf
        return _gap(a.box, b.box)
    timed, vol = (b, a) if a.is_volume else (a, b)
    assert timed.boxes is not None and vol.volume is not None
    return timed_volume_bound(timed.boxes, vol.box, vol.volume.t_from_s, vol.volume.t_to_s)


def _gap(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    lo_a, hi_a = np.array(a[0::2]), np.array(a[1::2])
    lo_b, hi_b = np.array(b[0::2]), np.array(b[1::2])
    return float(box_gaps(lo_a, hi_a, lo_b, hi_b))


#: boxes of different time bins are moved this far apart (m) in one index, so that a query
#: within any distance below it only meets boxes of the same bin
_BIN_OFFSET_M = 1e7


def _timed_rows(
    items: list[_Item], members: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(item, bin, 2-D box (e0, n0, e1, n1)) of every time bin of the timed ``members``."""
    item, bins, boxes = [], [], []
    for k in members:
        bb = items[k].boxes
        assert bb is not None
        item.append(np.full(len(bb.bins), k, dtype=np.int64))
        bins.append(bb.bins)
        boxes.append(np.column_stack([bb.lo[:, 0], bb.lo[:, 1], bb.hi[:, 0], bb.hi[:, 1]]))
    if not item:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4))
    return np.concatenate(item), np.concatenate(bins), np.concatenate(boxes)


def _shifted(bins: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    off = bins.astype(float) * _BIN_OFFSET_M
    return shapely.box(boxes[:, 0] + off, boxes[:, 1], boxes[:, 2] + off, boxes[:, 3])


class _Broad:
    """The broad phase over one fleet's items: what does not depend on the distance (each name's
    time-bin rows, their shifted boxes and index, each volume's bins) is built once and kept
    across the pairs of names and the doubling distances of one search."""

    def __init__(self, items: list[_Item]) -> None:
        self.items = items
        self.owner = np.array([it.vehicle for it in items], dtype=np.int64)
        self._named: dict[str, list[int]] = {}
        for k, it in enumerate(items):
            self._named.setdefault(it.name, []).append(k)
        self._rows: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._boxes: dict[str, np.ndarray] = {}
        self._trees: dict[str, shapely.STRtree] = {}
        self._vol_rows: dict[tuple[str, str], tuple[np.ndarray, shapely.STRtree] | None] = {}

    def timed(self, name: str) -> list[int]:
        return [k for k in self._named.get(name, []) if not self.items[k].is_volume]

    def vols(self, name: str) -> list[int]:
        return [k for k in self._named.get(name, []) if self.items[k].is_volume]

    def rows(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if name not in self._rows:
            self._rows[name] = _timed_rows(self.items, self.timed(name))
        return self._rows[name]

    def shifted(self, name: str) -> np.ndarray:
        if name not in self._boxes:
            _, bins, boxes = self.rows(name)
            self._boxes[name] = _shifted(bins, boxes)
        return self._boxes[name]

    def tree(self, name: str) -> shapely.STRtree:
        if name not in self._trees:
            self._trees[name] = shapely.STRtree(self.shifted(name))
        return self._trees[name]

    def volume_rows(self, tn: str, vn: str) -> tuple[np.ndarray, shapely.STRtree] | None:
        """Each volume named ``vn``'s box repeated in every bin of ``tn``'s rows in its window:
        (volume item per row, their index)."""
        if (tn, vn) not in self._vol_rows:
            it_, bt, _ = self.rows(tn)
            out = None
            if len(it_) and self.vols(vn):
                all_bins = np.unique(bt)
                vi, vb, vg = [], [], []
                for k in self.vols(vn):
                    vol = self.items[k].volume
                    assert vol is not None
                    start = all_bins * BIN_S
                    when = all_bins[(start <= vol.t_to_s) & (start + BIN_S >= vol.t_from_s)]
                    box = self.items[k].box
                    vi.append(np.full(len(when), k, dtype=np.int64))
                    vb.append(when)
                    vg.append(np.tile([box[0], box[2], box[1], box[3]], (len(when), 1)))
                vi_a, vb_a, vg_a = np.concatenate(vi), np.concatenate(vb), np.concatenate(vg)
                if len(vi_a):
                    out = (vi_a, shapely.STRtree(_shifted(vb_a, vg_a)))
            self._vol_rows[(tn, vn)] = out
        return self._vol_rows[(tn, vn)]

    def pairs(self, x: str, y: str, distance_m: float) -> set[tuple[int, int]]:
        """Pairs (p < q) of items of different aircraft, one named ``x`` and one ``y``, that may
        come within ``distance_m``: timed phases whose 2-D boxes of a common time bin do, a
        timed phase and a volume whose boxes do in a bin the volume is occupied in, volumes
        whose windows overlap and whose boxes do. A superset of the pairs whose bound is within
        ``distance_m``."""
        items, owner = self.items, self.owner
        found: list[np.ndarray] = []

        def add(p: np.ndarray, q: np.ndarray) -> None:
            keep = owner[p] != owner[q]
            found.append(np.stack([np.minimum(p[keep], q[keep]), np.maximum(p[keep], q[keep])], 1))

        # timed with timed, bin by bin (one index: the bins are set far apart)
        ix, _, _ = self.rows(x)
        iy, _, _ = self.rows(y)
        if len(ix) and len(iy):
            src, dst = self.tree(y).query(self.shifted(x), predicate="dwithin", distance=distance_m)
            add(ix[src], iy[dst])
        # timed with volumes: each volume's box repeated in every bin of its window
        for tn, vn in ((x, y), (y, x)):
            vol_rows = self.volume_rows(tn, vn)
            if vol_rows is None:
                continue
            vi_a, tree = vol_rows
            src, dst = tree.query(self.shifted(tn), predicate="dwithin", distance=distance_m)
            add(self.rows(tn)[0][src], vi_a[dst])
        # volumes with volumes: windows and boxes, all at once
        vx, vy = self.vols(x), self.vols(y)
        if vx and vy:
            a = np.array(vx)
            b = np.array(vy)
            wa = np.array([(items[k].volume.t_from_s, items[k].volume.t_to_s) for k in a])  # type: ignore[union-attr]
            wb = np.array([(items[k].volume.t_from_s, items[k].volume.t_to_s) for k in b])  # type: ignore[union-attr]
            overlap = (wa[:, None, 0] <= wb[None, :, 1]) & (wb[None, :, 0] <= wa[:, None, 1])
            ba = np.array([items[k].box for k in a])
            bb = np.array([items[k].box for k in b])
            gap_e = np.maximum(
                0.0, np.maximum(bb[None, :, 0] - ba[:, None, 1], ba[:, None, 0] - bb[None, :, 1])
            )
            gap_n = np.maximum(
                0.0, np.maximum(bb[None, :, 2] - ba[:, None, 3], ba[:, None, 2] - bb[None, :, 3])
            )
            pa, pb = np.nonzero(overlap & (np.hypot(gap_e, gap_n) <= distance_m))
            add(a[pa], b[pb])
        if not found:
            return set()
        both = np.unique(np.concatenate(found), axis=0)
        return {(int(p), int(q)) for p, q in both}


def search_approaches(
    occupancies: Sequence[Occupancy], safety_distance_m: float
) -> list[PhaseApproach]:
    """Every approach closer than R_safe, the closest of each pair of phases and the closest
    non-advisory one (module docstring), in the all-pairs order."""
    items = _items(occupancies)
    if not items:
        return []
    lo = np.array([[it.box[0], it.box[2], it.box[4]] for it in items])
    hi = np.array([[it.box[1], it.box[3], it.box[5]] for it in items])
    finite = np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1)
    span = (
        float(np.linalg.norm(hi[finite].max(axis=0) - lo[finite].min(axis=0)))
        if finite.any()
        else 0.0
    )
    names = sorted({it.name for it in items})
    keys = {"/".join(sorted((x, y))): (x, y) for x in names for y in names}
    best: dict[str, float] = {}
    best_overall = math.inf
    settled: set[str] = set()
    overall_settled = False
    found: dict[tuple[int, int], PhaseApproach] = {}
    seen: set[tuple[int, int]] = set()
    distance = max(safety_distance_m, 1.0)
    broad = _Broad(items)
    while True:
        for key, (x, y) in keys.items():
            if key in settled and overall_settled:
                continue
            for p, q in sorted(broad.pairs(x, y, distance)):
                if (p, q) in seen:
                    continue
                a, b = items[p], items[q]
                if a.vehicle > b.vehicle:
                    a, b = b, a
                if _bound(a, b) > distance:
                    continue
                seen.add((p, q))
                hit = _compare(a, b)
                if hit is None:
                    continue
                found[(p, q)] = hit
                best[key] = min(best.get(key, math.inf), hit.min_m)
                if not hit.advisory:
                    best_overall = min(best_overall, hit.min_m)
        settled |= {k for k, m in best.items() if m <= distance}
        overall_settled = overall_settled or best_overall <= distance
        if (overall_settled and settled >= set(keys)) or distance > 2.0 * span + 1.0:
            break
        distance = min(2.0 * distance, 0.1 * _BIN_OFFSET_M)
    keep = [
        pq
        for pq, hit in found.items()
        if hit.min_m < safety_distance_m
        or hit.min_m <= best[_key(items[pq[0]], items[pq[1]])]
        or (not hit.advisory and hit.min_m <= best_overall)
    ]

    def order(pq: tuple[int, int]) -> tuple[int, ...]:
        a, b = items[pq[0]], items[pq[1]]
        if a.vehicle > b.vehicle:
            a, b = b, a
        return (a.vehicle, b.vehicle, int(a.is_volume), a.index, int(b.is_volume), b.index)

    return [found[pq] for pq in sorted(keep, key=order)]
