"""The graph planner (paper Algorithm 1): flyable, clear of zones, exact end poses, near-optimal."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely

from clotho_mission.errors import PlanningError
from clotho_mission.geometry.limits import turn_limits
from clotho_mission.geometry.turns import make_turn
from clotho_mission.planning import PlannerConfig, grown_zones, plan_path
from clotho_mission.planning.clearance import ZoneChecker
from clotho_mission.planning.directions import admissible_directions, build_turn_table
from clotho_mission.planning.graph import search_graph as _search
from clotho_mission.planning.grid import grid_points, workspace_box
from clotho_mission.planning.result import Stopwatch as _Stopwatch
from clotho_mission.scenario.model import Pose, Zone

LIMITS = turn_limits(speed_ms=25, bank_rate_max_deg_s=10, min_turn_radius_m=260)
A = Pose(0.0, 0.0, math.pi / 4)
B = Pose(2000.0, 2000.0, math.pi / 8)
OBSTACLE = Zone("P1", ((600.0, 600.0), (1200.0, 600.0), (1200.0, 1600.0), (600.0, 1600.0)))
#: Dubins lower bound for test case 1 (OMPL DubinsStateSpace agrees) and the shortest
#: straight-line path around the obstacle of test case 2 (a lower bound for any path)
CASE1_BOUND_M = 2831.10
CASE2_BOUND_M = 2954.1
T12 = PlannerConfig(grid_points=32, directions=12)


@pytest.fixture(scope="module")
def case1_t12():
    return plan_path(A, B, [], LIMITS, T12)


@pytest.fixture(scope="module")
def case2_t12():
    return plan_path(A, B, [OBSTACLE], LIMITS, T12)


@pytest.fixture(scope="module")
def case2_margin():
    return plan_path(A, B, [OBSTACLE], LIMITS, PlannerConfig(grid_points=16, margin_m=60.0))


def _all_plans(case1_t12, case2_t12, case2_margin):
    return [case1_t12, case2_t12, case2_margin]


def test_path_starts_at_a_with_psi_a_and_ends_at_b_with_psi_b(case1_t12, case2_t12, case2_margin):
    for planned in _all_plans(case1_t12, case2_t12, case2_margin):
        e0, n0, h0 = planned.path.start_pose
        e1, n1, h1 = planned.path.end_pose
        assert math.hypot(e0 - A.east_m, n0 - A.north_m) < 1e-6
        assert math.hypot(e1 - B.east_m, n1 - B.north_m) < 1e-6
        assert abs(math.remainder(h0 - A.heading_rad, math.tau)) < 1e-9
        assert abs(math.remainder(h1 - B.heading_rad, math.tau)) < 1e-9


def test_segments_join_in_position_heading_and_curvature(case1_t12, case2_t12, case2_margin):
    for planned in _all_plans(case1_t12, case2_t12, case2_margin):
        segs = planned.path.segments
        assert segs[0].kappa0 == 0.0 and abs(segs[-1].kappa1) < 1e-12
        for prev, nxt in zip(segs[:-1], segs[1:], strict=True):
            e, n, h, k = prev.end
            assert math.hypot(e - nxt.east0, n - nxt.north0) < 1e-6
            assert abs(math.remainder(h - nxt.heading0, math.tau)) < 1e-9
            # curvature continuous: lines are 0, turns start and end at 0
            assert abs(k - nxt.kappa0) < 1e-9


def test_path_respects_curvature_and_sharpness_bounds(case2_t12):
    for seg in case2_t12.path.segments:
        assert abs(seg.kappa0) <= LIMITS.kappa_max * (1 + 1e-9)
        assert abs(seg.kappa1) <= LIMITS.kappa_max * (1 + 1e-9)
        assert abs(seg.sigma) <= LIMITS.sigma_max * (1 + 1e-9)


@pytest.mark.parametrize("margin", [0.0, 60.0])
def test_path_never_enters_a_grown_zone(margin, case2_t12, case2_margin):
    planned = case2_t12 if margin == 0.0 else case2_margin
    samples = planned.path.sample_spacing(0.25)
    (grown,) = grown_zones([OBSTACLE], margin)
    inner = grown.buffer(-0.01)
    assert not shapely.contains_xy(inner, samples.east_m, samples.north_m).any()
    assert not shapely.LineString(samples.xy).intersects(inner)
    # the grown zone keeps the path `margin` away from the zone itself
    base = shapely.Polygon(OBSTACLE.exterior)
    d = shapely.distance(shapely.points(samples.xy), base)
    assert d.min() >= margin - 0.01


def test_length_equals_the_dijkstra_distance_without_refinement():
    for zones, margin in (([], 0.0), ([OBSTACLE], 0.0), ([OBSTACLE], 60.0)):
        cfg = PlannerConfig(grid_points=16, margin_m=margin, refine=False)
        planned = plan_path(A, B, zones, LIMITS, cfg)
        assert planned.path.length_m == pytest.approx(planned.graph_length_m, abs=1e-6)


def test_refined_paths_are_never_longer_than_the_graph_optimum(case1_t12, case2_t12, case2_margin):
    for planned in _all_plans(case1_t12, case2_t12, case2_margin):
        assert planned.path.length_m <= planned.graph_length_m + 1e-6


def test_case1_t12_is_within_half_a_percent_of_the_dubins_bound(case1_t12):
    length = case1_t12.path.length_m
    assert CASE1_BOUND_M <= length <= 1.005 * CASE1_BOUND_M


def test_case2_t12_is_within_three_percent_of_the_straight_line_bound(case2_t12):
    length = case2_t12.path.length_m
    assert CASE2_BOUND_M <= length <= 1.03 * CASE2_BOUND_M


def test_finer_grids_never_lose_to_the_paper_configuration_t1():
    paper = PlannerConfig(grid_points=8, directions=2, tangent_routes=False, refine=False)
    t1 = plan_path(A, B, [OBSTACLE], LIMITS, paper)
    t9 = plan_path(A, B, [OBSTACLE], LIMITS, replace(paper, grid_points=32))
    assert t9.path.length_m <= t1.path.length_m + 1e-6


def test_pruned_search_returns_the_exact_optimum_of_the_full_graph():
    cfg = PlannerConfig(grid_points=16, directions=6, refine=False)
    checker = ZoneChecker.build([OBSTACLE], 0.0)
    full = _search(A, B, LIMITS, cfg, checker, _Stopwatch(), None)
    pruned = plan_path(A, B, [OBSTACLE], LIMITS, cfg)
    assert full is not None
    assert "bound" in pruned.stage_times_s  # the bound was actually used
    assert pruned.path.length_m == pytest.approx(full.path.length_m, abs=1e-6)
    assert pruned.graph_nodes < full.graph_nodes


def test_corner_routes_do_not_lengthen_the_path():
    paper = PlannerConfig(grid_points=8, directions=2, tangent_routes=False, refine=False)
    for zones in ([], [OBSTACLE]):
        on = plan_path(A, B, zones, LIMITS, paper)
        off = plan_path(A, B, zones, LIMITS, replace(paper, corner_routes=False))
        assert on.path.length_m <= off.path.length_m + 1e-6


def test_goal_boxed_in_by_a_zone_ring_raises_planning_error():
    ring = Zone(
        "ring",
        ((1500.0, 1500.0), (2500.0, 1500.0), (2500.0, 2500.0), (1500.0, 2500.0)),
        (((1900.0, 1900.0), (1900.0, 2100.0), (2100.0, 2100.0), (2100.0, 1900.0)),),
    )
    with pytest.raises(PlanningError) as err:
        plan_path(
            A, B, [ring], LIMITS, PlannerConfig(grid_points=8, directions=2), vehicle_id="uav7"
        )
    text = str(err.value)
    assert text.startswith("uav7: no flyable path")
    assert "grid_points" in text and "margin" in text


def test_start_inside_a_grown_zone_raises_planning_error():
    zone = Zone("Z", ((-100.0, -100.0), (100.0, -100.0), (100.0, 100.0), (-100.0, 100.0)))
    with pytest.raises(PlanningError, match="start point"):
        plan_path(A, B, [zone], LIMITS, PlannerConfig(grid_points=8, directions=2))


def test_goal_straight_ahead_is_one_line():
    planned = plan_path(
        Pose(0.0, 0.0, 0.0), Pose(1500.0, 0.0, 0.0), [], LIMITS, PlannerConfig(grid_points=8)
    )
    assert len(planned.path.segments) == 1
    assert planned.path.segments[0].kind == "line"
    assert planned.path.length_m == pytest.approx(1500.0, abs=1e-9)


def test_grid_has_exactly_m_points_inside_the_box():
    box = (0.0, 0.0, 2000.0, 2000.0)
    for m in range(1, 41):
        pts = grid_points(box, m)
        assert pts.shape == (m, 2)
        assert (pts > 0).all() and (pts < 2000).all()
    sixteen = grid_points(box, 16)
    assert sorted(set(sixteen[:, 0])) == [250.0, 750.0, 1250.0, 1750.0]
    assert sorted(set(sixteen[:, 1])) == [250.0, 750.0, 1250.0, 1750.0]
    wide = grid_points((0.0, 0.0, 4000.0, 1000.0), 16)  # 2 rows of 8: square 500 m cells
    assert sorted(set(wide[:, 1])) == [250.0, 750.0]
    assert sorted(set(wide[:, 0]))[:2] == [250.0, 750.0]


def test_workspace_box_grows_by_margin_and_has_a_minimum_extent():
    box = workspace_box([(0.0, 0.0), (2000.0, 0.0)], [], 50.0, 1040.0)
    assert box[0] == -50.0 and box[2] == 2050.0
    assert box[3] - box[1] == pytest.approx(1040.0)


def test_directions_hold_prescribed_edges_start_and_goal_exactly_once():
    dirs = admissible_directions(4, [0.0, math.pi / 2, 0.3], 0.7, -2.5, math.radians(0.5))
    h = dirs.headings
    assert h[dirs.start] == 0.7 and h[dirs.goal] == -2.5
    # lines: 0.7, -2.5 (0.6416), edges 0 / 90 deg / 0.3 rad, prescribed 45 and 135 deg (the
    # prescribed 0 and 90 deg duplicate edges): 7 lines, 14 headings
    assert dirs.count == 2 * 7
    tight = admissible_directions(4, [0.79], 0.7, -2.5, math.radians(0.5))
    # 45 deg lies within 0.5 deg of the 0.79 rad edge and merges: 0.7, 0.64, 0.79, 0, 90, 135
    assert tight.count == 2 * 6
    lines = np.remainder(h, math.pi)
    for i in range(dirs.count):
        same = np.abs(np.remainder(lines - lines[i] + math.pi / 2, math.pi) - math.pi / 2) < 1e-9
        assert same.sum() == 2  # both orientations of each line direction, nothing else


def test_turn_table_matches_make_turn_for_every_pair():
    dirs = admissible_directions(6, [], math.pi / 4, math.pi / 8, math.radians(0.5))
    table = build_turn_table(dirs, LIMITS, math.radians(150))
    h = dirs.headings
    for a in range(dirs.count):
        for b in range(dirs.count):
            if not table.valid[a, b]:
                continue
            turn = make_turn(float(h[a]), float(h[b]), LIMITS)
            assert table.offset_m[a, b] == pytest.approx(turn.offset_m, abs=1e-9)
            assert table.length_m[a, b] == pytest.approx(turn.length_m, abs=1e-9)
            np.testing.assert_allclose(table.outline(a, b), turn.outline, atol=1e-8)
    assert not table.valid[0, 1]  # a reversal is never one turn


def _random_zones(rng: np.random.Generator) -> list[Zone]:
    """A non-convex L-shaped zone, a rotated rectangle and a zone with a hole, placed randomly."""
    zones = []
    ox, oy = rng.uniform(300, 900, size=2)
    zones.append(
        Zone(
            "L",
            (
                (ox, oy),
                (ox + 500, oy),
                (ox + 500, oy + 150),
                (ox + 150, oy + 150),
                (ox + 150, oy + 600),
                (ox, oy + 600),
            ),
        )
    )
    angle = rng.uniform(0, math.pi)
    c, s = math.cos(angle), math.sin(angle)
    cx, cy = rng.uniform(1200, 1700, size=2)
    rect = [(-250.0, -80.0), (250.0, -80.0), (250.0, 80.0), (-250.0, 80.0)]
    zones.append(Zone("R", tuple((cx + c * x - s * y, cy + s * x + c * y) for x, y in rect)))
    hx, hy = rng.uniform(200, 1500), rng.uniform(1700, 1900)
    zones.append(
        Zone(
            "H",
            ((hx, hy), (hx + 300, hy), (hx + 300, hy + 300), (hx, hy + 300)),
            (
                (
                    (hx + 100, hy + 100),
                    (hx + 100, hy + 200),
                    (hx + 200, hy + 200),
                    (hx + 200, hy + 100),
                ),
            ),
        )
    )
    return zones


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_random_scenes_give_flyable_paths_clear_of_every_zone(seed):
    rng = np.random.default_rng(seed)
    zones = _random_zones(rng)
    margin = float(rng.choice([0.0, 25.0]))
    start = Pose(0.0, float(rng.uniform(0, 300)), float(rng.uniform(-math.pi, math.pi)))
    goal = Pose(2300.0, float(rng.uniform(1800, 2300)), float(rng.uniform(-math.pi, math.pi)))
    planned = plan_path(
        start, goal, zones, LIMITS, PlannerConfig(grid_points=8, directions=4, margin_m=margin)
    )
    path = planned.path
    assert math.hypot(path.end_pose[0] - goal.east_m, path.end_pose[1] - goal.north_m) < 1e-6
    assert abs(math.remainder(path.end_pose[2] - goal.heading_rad, math.tau)) < 1e-9
    for prev, nxt in zip(path.segments[:-1], path.segments[1:], strict=True):
        e, n, h, k = prev.end
        assert math.hypot(e - nxt.east0, n - nxt.north0) < 1e-6
        assert abs(math.remainder(h - nxt.heading0, math.tau)) < 1e-9
        assert abs(k - nxt.kappa0) < 1e-9
    samples = path.sample_spacing(0.5)
    line = shapely.LineString(samples.xy)
    for grown in grown_zones(zones, margin):
        inner = grown.buffer(-0.01)
        assert not line.intersects(inner)
    assert planned.path.length_m <= planned.graph_length_m + 1e-6


def test_a_reversal_is_flown_as_turns_of_at_most_the_cap():
    cfg = PlannerConfig(grid_points=16, max_turn_deg=150.0)
    planned = plan_path(Pose(0.0, 0.0, 0.0), Pose(-1500.0, 0.0, math.pi), [], LIMITS, cfg)
    path = planned.path
    assert math.hypot(path.end_pose[0] + 1500.0, path.end_pose[1]) < 1e-6
    turns: list[float] = []
    current = 0.0
    for seg in path.segments:
        if seg.kind == "line":
            if current:
                turns.append(current)
            current = 0.0
        else:
            current += float(seg.heading_at(seg.length_m) - seg.heading0)
    if current:
        turns.append(current)
    assert len(turns) >= 2
    assert max(abs(t) for t in turns) <= math.radians(150.0) + 1e-9
    assert abs(sum(turns) - math.pi) < 1e-9 or abs(sum(turns) + math.pi) < 1e-9


def test_a_bound_below_the_optimum_finds_nothing_and_one_above_finds_the_optimum():
    cfg = PlannerConfig(grid_points=8, directions=4)
    checker = ZoneChecker.build([OBSTACLE], 0.0)
    full = _search(A, B, LIMITS, cfg, checker, _Stopwatch(), None)
    assert full is not None
    best = full.graph_length_m
    assert _search(A, B, LIMITS, cfg, checker, _Stopwatch(), 0.999 * best) is None
    tight = _search(A, B, LIMITS, cfg, checker, _Stopwatch(), best + 1e-6)
    assert tight is not None
    assert tight.graph_length_m == pytest.approx(best, abs=1e-9)
    assert tight.graph_nodes < full.graph_nodes


def test_config_from_scenario_settings_and_validation():
    from clotho_mission.scenario.model import PlannerSettings

    cfg = PlannerConfig.from_settings(PlannerSettings(grid_points=32, directions=12, margin_m=5.0))
    assert (cfg.grid_points, cfg.directions, cfg.margin_m, cfg.corner_routes) == (32, 12, 5.0, True)
    assert (cfg.tangent_routes, cfg.refine) == (True, True)
    for bad in ({"directions": 0}, {"margin_m": -1.0}, {"max_turn_deg": 180.0}):
        with pytest.raises(ValueError):
            PlannerConfig(**bad)
