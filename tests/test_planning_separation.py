"""The separation test that spares shapely most clearance questions (planning.separation) never
contradicts shapely: a shape it calls apart meets no zone, one it says meets a convex zone does.
Checked against shapely's own predicates on random segments and triangles among convex and
non-convex zones, including shapes that only touch a zone or pass a hair's breadth from it."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from clotho_mission.planning.separation import APART_M, hulls, separation


def _zones(rng, convex):
    out = []
    for _ in range(4):
        centre = rng.uniform(500, 3500, 2)
        if convex:
            pts = centre + rng.uniform(-300, 300, (8, 2))
            out.append(shapely.convex_hull(shapely.MultiPoint(pts)))
        else:  # an L-shape, rotated
            a = rng.uniform(0, np.pi)
            rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            ell = np.array([(0, 0), (400, 0), (400, 150), (150, 150), (150, 400), (0, 400)])
            out.append(shapely.Polygon(centre + (ell - 200) @ rot.T))
    return out


def _shapes(rng, zones, corners, n):
    shapes = rng.uniform(0, 4000, (n, 1, 2)) + rng.uniform(-200, 200, (n, corners, 2))
    # a quarter start on a zone vertex, some nudged by a few APART_M: touching and near misses
    verts = np.concatenate([np.asarray(z.exterior.coords)[:-1] for z in zones])
    k = n // 4
    pick = verts[rng.integers(0, len(verts), k)]
    shapes[:k] += pick[:, None, :] - shapes[:k, :1, :]
    shapes[:k] += rng.choice([0.0, 0.5, 3.0], (k, 1, 1)) * APART_M * rng.normal(size=(k, 1, 2))
    return shapes


@pytest.mark.parametrize("convex", [True, False])
@pytest.mark.parametrize("corners", [2, 3])
def test_separation_never_contradicts_shapely(convex, corners):
    rng = np.random.default_rng(10 + corners + 2 * convex)
    zones = _zones(rng, convex)
    union = shapely.union_all(zones)
    shapes = _shapes(rng, zones, corners, 40000)
    geoms = (
        shapely.linestrings(shapes)
        if corners == 2
        else shapely.polygons(np.concatenate([shapes, shapes[:, :1]], axis=1))
    )
    meets_zone = shapely.intersects(geoms, union)
    away, meets = separation(shapes, hulls(shapely.get_parts(union)))
    assert not (away & meets_zone).any()
    assert not (meets & ~meets_zone).any()
    # and it decides most of the shapes away from the vertices (else it would be no use): for
    # convex zones nearly all, else at least those clear of the zones' hulls
    rest = slice(len(shapes) // 4, None)
    if convex:
        assert (away | meets)[rest].mean() > 0.95
    else:
        assert not meets.any()  # it claims a meeting only with a convex part
        assert away[rest].mean() > 0.5
