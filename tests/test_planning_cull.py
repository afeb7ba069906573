"""Each aircraft plans among only the zones near it (issue 12, item 3), and plans the same paths.

``plan_path(..., cull_zones=True)`` (the default) tests clearance only against the zones that a
path no longer than the search's bound can come near (``ZoneChecker.near``), searches the
tangent routes' own path under bounds, and leaves out the routes that miss the bound's ellipse.
The goal: the path planned among every zone, segment for segment. The reference is the same
planner with ``cull_zones=False`` (every zone, every route, the unbounded tangent search: the
planner as it was before), not a recorded result of the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from clotho_mission.fleet_paths import fleet_jobs, planner_config
from clotho_mission.geometry.dubins import dubins_distance
from clotho_mission.geometry.limits import turn_limits
from clotho_mission.planning import PlannerConfig, plan_path
from clotho_mission.planning.clearance import NEAR_SLACK_M, ZoneChecker
from clotho_mission.planning.crossings import reaching
from clotho_mission.scenario.model import Pose, Zone
from clotho_mission.synthetic.corridors import corridor_fleet
from clotho_mission.synthetic.zone_field import zone_field_scenario

TOL = 1e-9
LIMITS = turn_limits(speed_ms=25, bank_rate_max_deg_s=10, min_turn_radius_m=260)


def _box(name: str, x0: float, y0: float, x1: float, y1: float) -> Zone:
    return Zone(name, ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


#: A scene where a zone far from the straight line matters: the big zone blocks A -> B and the
#: path goes over its top; the small one sits on that detour, at dist(A) + dist(B) = 6186 m,
#: above the Dubins distance from A to B (6000 m) and below the path (6456 m): a culling bound
#: below the path's length would drop it and fly through it.
FAR_A = Pose(0.0, 0.0, 0.0)
FAR_B = Pose(6000.0, 0.0, 0.0)
FAR_ZONES = (
    _box("block", 2000.0, -1500.0, 4000.0, 900.0),
    _box("far", 1950.0, 880.0, 2050.0, 1000.0),
    # and zones far from everything, which culling drops
    _box("away1", 1000.0, 5000.0, 1500.0, 5500.0),
    _box("away2", 4000.0, -6000.0, 4600.0, -5400.0),
)


def _same_path(culled, every) -> None:
    assert len(culled.path.segments) == len(every.path.segments)
    for a, b in zip(culled.path.segments, every.path.segments, strict=True):
        assert a.kind == b.kind
        got = (a.east0, a.north0, a.heading0, a.kappa0, a.sigma, a.length_m)
        want = (b.east0, b.north0, b.heading0, b.kappa0, b.sigma, b.length_m)
        assert got == pytest.approx(want, abs=TOL, rel=0)
    assert culled.path.length_m == pytest.approx(every.path.length_m, abs=TOL, rel=0)
    assert culled.graph_length_m == pytest.approx(every.graph_length_m, abs=TOL, rel=0)


def _fleet(name: str):
    if name.startswith("zone_field_"):
        return zone_field_scenario(int(name.rsplit("_", 1)[1]))
    n, seed = (int(v) for v in name.split("_")[1:])
    return corridor_fleet(n, seed)


@pytest.mark.parametrize(
    ("name", "step"),
    [("corridors_100_1", 17), ("corridors_300_0", 50), ("corridors_300_5", 75)]
    + [("corridors_1000_0", 333)]
    + [(f"zone_field_{s}", 1) for s in (1, 2, 3)],
)
def test_culled_planning_plans_the_paths_of_planning_among_every_zone(name, step):
    scenario = _fleet(name)
    cfg = planner_config(scenario)
    for vid, start, goal, limits in fleet_jobs(scenario)[::step]:
        culled = plan_path(start, goal, scenario.zones, limits, cfg, vehicle_id=vid)
        every = plan_path(
            start, goal, scenario.zones, limits, cfg, vehicle_id=vid, cull_zones=False
        )
        _same_path(culled, every)


@pytest.mark.parametrize(
    "cfg",
    [PlannerConfig(), PlannerConfig(tangent_routes=False), PlannerConfig(margin_m=40.0)],
)
def test_a_far_zone_on_the_detour_is_kept_and_the_path_is_the_same(cfg):
    culled = plan_path(FAR_A, FAR_B, FAR_ZONES, LIMITS, cfg)
    every = plan_path(FAR_A, FAR_B, FAR_ZONES, LIMITS, cfg, cull_zones=False)
    _same_path(culled, every)
    # the path does go over the block, past the small zone
    xy = culled.path.sample(np.linspace(0.0, culled.path.length_m, 4000)).xy
    assert xy[:, 1].max() > 1000.0
    grown = shapely.union_all([shapely.Polygon(z.exterior).buffer(cfg.margin_m) for z in FAR_ZONES])
    assert not shapely.intersects(shapely.LineString(xy), shapely.buffer(grown, -1e-3))


def test_the_far_zone_matters_a_bound_below_the_path_would_change_it(monkeypatch):
    """The scene is sensitive: culling with the Dubins distance (a lower bound, not an upper
    one) drops the small zone and plans another, shorter path through it."""
    d_ab = float(dubins_distance(0.0, 0.0, 0.0, 6000.0, 0.0, 0.0, LIMITS.min_turn_radius_m))
    right = plan_path(FAR_A, FAR_B, FAR_ZONES, LIMITS)
    near = ZoneChecker.near

    def wrong(self, a_xy, b_xy, bound_m):
        return near(self, a_xy, b_xy, None if bound_m is None else min(bound_m, d_ab))

    monkeypatch.setattr(ZoneChecker, "near", wrong)
    wrongly = plan_path(FAR_A, FAR_B, FAR_ZONES, LIMITS)
    assert wrongly.path.length_m < right.path.length_m - 1.0
    far = shapely.Polygon(FAR_ZONES[1].exterior)
    xy = wrongly.path.sample(np.linspace(0.0, wrongly.path.length_m, 4000)).xy
    assert shapely.intersects(shapely.LineString(xy), far)


def test_near_keeps_every_zone_that_comes_near_the_ellipse():
    checker = ZoneChecker.build(FAR_ZONES, 0.0)
    a, b = (0.0, 0.0), (6000.0, 0.0)
    # dist(A) + dist(B): block 4000, far 6186.207, away1 11826, away2 12299
    assert [z.id for z in checker.near(a, b, 6186.3 - 2 * NEAR_SLACK_M).zones] == ["block", "far"]
    assert [z.id for z in checker.near(a, b, 6186.1 - 2 * NEAR_SLACK_M).zones] == ["block"]
    assert checker.near(a, b, None) is checker
    assert checker.near(a, b, 1e6) is checker
    local = checker.near(a, b, 6200.0)
    assert local.every is checker and local.near(a, b, 6200.0) is local
    # every point within NEAR_SLACK_M of the ellipse of a bound lies in a kept zone or none
    rng = np.random.default_rng(3)
    for bound in (6010.0, 6100.0, 6300.0, 8000.0):
        kept = shapely.union_all(checker.near(a, b, bound).grown)
        pts = rng.uniform((-1000, -7000), (7000, 7000), size=(20000, 2))
        f = np.hypot(*(pts - a).T) + np.hypot(*(pts - b).T)
        close = pts[f <= bound + 2 * NEAR_SLACK_M - 1e-6]
        all_zones = shapely.union_all(checker.grown)
        inside = shapely.contains_xy(all_zones, close[:, 0], close[:, 1])
        assert shapely.contains_xy(kept, close[inside, 0], close[inside, 1]).all()


def test_reaching_keeps_exactly_the_lines_that_meet_the_ellipse():
    rng = np.random.default_rng(7)
    a, b = np.array([0.0, 0.0]), np.array([5000.0, 1000.0])
    pt = rng.uniform(-4000, 9000, size=(400, 2))
    head = rng.uniform(-math.pi, math.pi, size=400)
    unit = np.stack([np.cos(head), np.sin(head)], axis=-1)
    bound = 5400.0
    keep = reaching(pt, unit, a, b, bound)
    # the minimum of |A - x| + |x - B| along each line, by dense sampling
    t = np.linspace(-30000, 30000, 600001)
    for i in range(0, 400, 8):
        x = pt[i] + t[:, None] * unit[i]
        lowest = float((np.hypot(*(x - a).T) + np.hypot(*(x - b).T)).min())
        if lowest <= bound:
            assert keep[i]
        elif lowest > bound + 1.0:
            assert not keep[i]
    assert 0 < keep.sum() < keep.size
