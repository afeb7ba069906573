"""build_mission's planned clearance (mission.densify.points_clearance_m) is the distance of every
sample to the whole zone union, bit for bit, with far (run, zone) pairs skipped.

References: ``min(shapely.distance(shapely.points(xy), union))``, the check it replaced. Cases:
the grown zones of a 1000-aircraft corridor fleet with random walks that pass near, along and
into them, a single zone with a hole (points in the hole), and points all inside a zone.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from clotho_mission.mission.densify import CLEARANCE_CHUNK, grown_zone_union, points_clearance_m
from clotho_mission.synthetic.corridors import corridor_fleet


def _reference(xy, union) -> float:
    return float(np.min(shapely.distance(shapely.points(xy), union)))


def _walk(rng, start, n, step):
    heading = np.cumsum(rng.normal(0.0, 0.05, n))
    d = step * np.column_stack([np.cos(heading), np.sin(heading)])
    return start + np.cumsum(d, axis=0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clearance_of_walks_among_the_corridor_zones_is_the_unions(seed):
    sc = corridor_fleet(1000, seed=seed)
    union = grown_zone_union(sc.zones, sc.planner.margin_m)
    assert len(shapely.get_parts(union)) >= 9
    rng = np.random.default_rng(seed)
    box = np.array(shapely.bounds(union))
    inside = 0
    for _ in range(40):
        start = rng.uniform(box[:2], box[2:])
        xy = _walk(rng, start, int(rng.integers(1, 5 * CLEARANCE_CHUNK)), 0.5)
        want = _reference(xy, union)
        inside += want == 0.0
        assert points_clearance_m(xy, union) == want
    assert 0 < inside < 40  # some walks enter a zone, some stay out


def test_clearance_in_a_hole_and_inside_a_zone_is_the_unions():
    outer = [(0.0, 0.0), (400.0, 0.0), (400.0, 300.0), (0.0, 300.0)]
    hole = [(150.0, 100.0), (250.0, 100.0), (250.0, 200.0), (150.0, 200.0)]
    union = shapely.Polygon(outer, [hole])
    rng = np.random.default_rng(7)
    in_hole = rng.uniform((160.0, 110.0), (240.0, 190.0), (700, 2))
    in_zone = rng.uniform((10.0, 10.0), (100.0, 290.0), (300, 2))
    around = rng.uniform((-300.0, -300.0), (700.0, 600.0), (900, 2))
    for xy in (in_hole, in_zone, around, np.concatenate([in_hole, around])):
        assert points_clearance_m(xy, union) == _reference(xy, union)
    assert points_clearance_m(in_zone, union) == 0.0
    assert points_clearance_m(in_hole, union) > 0.0
