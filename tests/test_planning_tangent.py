"""Tangent routes and the refinement (issue 10): near the Dubins bound, never in a grown zone,
never longer, always within the curvature and sharpness bounds (checked on the sampled path)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely
from scipy.integrate import quad

from clotho_mission.geometry.limits import turn_limits
from clotho_mission.geometry.turns import arc_centre, make_turn
from clotho_mission.planning import PlannerConfig, grown_zones, plan_path
from clotho_mission.planning.clearance import ZoneChecker
from clotho_mission.planning.tangents import tangent_routes
from clotho_mission.scenario.model import Pose, Zone
from dubins_peer import dubins_length

LIMITS = turn_limits(speed_ms=25, bank_rate_max_deg_s=10, min_turn_radius_m=260)
FLEET_LIMITS = turn_limits(speed_ms=25, bank_rate_max_deg_s=10, min_turn_radius_m=200)
A = Pose(0.0, 0.0, math.pi / 4)
B = Pose(2000.0, 2000.0, math.pi / 8)
OBSTACLE = Zone("P1", ((600.0, 600.0), (1200.0, 600.0), (1200.0, 1600.0), (600.0, 1600.0)))
#: the best Dubins path of test case 2 around its obstacle (issue 10; OMPL BIT* 60 s: 2974.0 m)
CASE2_DUBINS_M = 2971.66
#: the route set of the tangent routes alone (no grid, no corner routes), to test them on their own
TANGENT_ONLY = PlannerConfig(grid_points=0, directions=1, corner_routes=False, refine=False)
PAPER_ONLY = PlannerConfig(corner_routes=False, tangent_routes=False, refine=False)
#: a small graph of the paper's routes (T1), whose paths are staircases with much to refine
PAPER_T1 = PlannerConfig(grid_points=8, directions=2, tangent_routes=False, refine=False)


def _dubins(start: Pose, goal: Pose, radius: float) -> float:
    return dubins_length(
        (start.east_m, start.north_m, start.heading_rad),
        (goal.east_m, goal.north_m, goal.heading_rad),
        radius,
    )


def _rect(cx: float, cy: float, w: float, h: float, angle: float, name: str) -> Zone:
    c, s = math.cos(angle), math.sin(angle)
    corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    return Zone(name, tuple((cx + c * x - s * y, cy + s * x + c * y) for x, y in corners))


def _field(seed: int) -> tuple[list[Zone], list[tuple[Pose, Pose]]]:
    """Four rotated rectangles in a 6 x 4 km field and aircraft crossing it west to east."""
    rng = np.random.default_rng(seed)
    zones = [
        _rect(
            float(rng.uniform(1200, 4800)),
            float(rng.uniform(-1400, 1400)),
            float(rng.uniform(300, 900)),
            float(rng.uniform(200, 600)),
            float(rng.uniform(0, math.pi)),
            f"Z{k}",
        )
        for k in range(4)
    ]
    pairs = []
    for _ in range(3):
        start = Pose(0.0, float(rng.uniform(-1800, 1800)), float(rng.uniform(-1.2, 1.2)))
        goal = Pose(6000.0, float(rng.uniform(-1800, 1800)), float(rng.uniform(-1.2, 1.2)))
        pairs.append((start, goal))
    return zones, pairs


def _curvature_and_sharpness(path, step_m: float = 1.0):
    """|kappa| and |dkappa/ds| from the sampled positions alone (Menger curvature of consecutive
    point triples), not from the segments' own curvature numbers."""
    s = np.arange(0.0, path.length_m, step_m)
    xy = path.sample(s).xy
    a, b, c = xy[:-2], xy[1:-1], xy[2:]
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    norms = np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1) * np.linalg.norm(ca, axis=1)
    kappa = 2.0 * cross / norms
    return np.abs(kappa), np.abs(np.diff(kappa)) / step_m


def _assert_flyable(path, limits, zones, margin):
    kappa, sharp = _curvature_and_sharpness(path)
    assert kappa.max() <= limits.kappa_max * 1.001
    assert sharp.max() <= limits.sigma_max * 1.02
    line = shapely.LineString(path.sample_spacing(0.5).xy)
    for grown in grown_zones(zones, margin):
        assert not line.intersects(grown.buffer(-0.01))


def test_arc_centre_by_quadrature_puts_a_tangent_turn_exactly_at_a():
    """The construction of the tangent routes: a line tangent to the circle of radius r_eff around
    A + x_c u_A + r_eff n_A (x_c, r_eff integrated here by quadrature, not by the project) leaves
    the start route by a Procedure 1 turn that starts at A, for any heading change with an arc."""
    kappa, sigma = LIMITS.kappa_max, LIMITS.sigma_max
    ell = kappa / sigma
    x_l = quad(lambda u: math.cos(0.5 * sigma * u * u), 0.0, ell, epsabs=1e-12)[0]
    y_l = quad(lambda u: math.sin(0.5 * sigma * u * u), 0.0, ell, epsabs=1e-12)[0]
    h = 0.5 * sigma * ell * ell
    x_c, r_eff = x_l - math.sin(h) / kappa, y_l + math.cos(h) / kappa
    assert 0.1 < r_eff - 1.0 / kappa < 0.3  # the clothoid shifts the circle out by ~L^2 / 24R
    centre = np.array([x_c, r_eff])  # A at the origin, psi_A = 0, left turn
    for turn_deg in (10.0, 45.0, 90.0, 149.0):
        psi = math.radians(turn_deg)
        u = np.array([math.cos(psi), math.sin(psi)])
        n = np.array([-u[1], u[0]])
        foot = centre - r_eff * n  # the line of heading psi tangent to the circle
        q_t = foot[0] - foot[1] * u[0] / u[1]  # where the line crosses the start route y = 0
        placed = make_turn(0.0, psi, LIMITS).placed_at(q_t, 0.0)
        assert math.hypot(placed[0].east0, placed[0].north0) < 1e-6
        e, n_, _, _ = placed[-1].end
        assert abs(np.dot(np.array([e, n_]) - foot, n)) < 1e-6  # and ends on the tangent line


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_tangent_legs_never_enter_a_grown_zone(seed):
    zones, pairs = _field(seed)
    checker = ZoneChecker.build(zones, 30.0)
    inner = [g.buffer(-0.01) for g in grown_zones(zones, 30.0)]
    start, goal = pairs[0]
    tan = tangent_routes(start, goal, checker, FLEET_LIMITS, math.radians(150), None)
    assert len(tan.pt) > 50
    x_c = arc_centre(FLEET_LIMITS)[0]  # the leg runs from T_out, x_c past the foot, to T_in
    ends = [tan.pt + tan.unit * x_c, tan.pt + tan.unit * (tan.leg_m[:, None] - x_c)]
    legs = shapely.linestrings(np.stack(ends, axis=1))
    for poly in inner:
        assert not shapely.intersects(legs, poly).any()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_tangent_route_paths_are_flyable_and_clear_of_every_grown_zone(seed):
    zones, pairs = _field(seed)
    for start, goal in pairs:
        cfg = replace(TANGENT_ONLY, margin_m=30.0)
        planned = plan_path(start, goal, zones, FLEET_LIMITS, cfg)
        assert any(r.kind == "tangent" for r in planned.routes_used)
        _assert_flyable(planned.path, FLEET_LIMITS, zones, 30.0)
        assert planned.path.length_m >= _dubins(start, goal, 200.0)


def test_case1_is_within_a_thousandth_of_the_dubins_bound():
    bound = _dubins(A, B, 260.0)
    assert bound == pytest.approx(2831.10, abs=0.01)  # OMPL's DubinsStateSpace agrees
    length = plan_path(A, B, [], LIMITS, PlannerConfig()).path.length_m
    assert bound <= length <= 1.001 * bound


def test_case2_is_within_two_thousandths_of_the_best_dubins_path():
    length = plan_path(A, B, [OBSTACLE], LIMITS, PlannerConfig()).path.length_m
    assert 2954.1 <= length <= 1.002 * CASE2_DUBINS_M


def test_free_space_paths_match_their_clothoid_dubins_twin():
    """Without zones the optimum is a Dubins path whose turns are clothoid-arc-clothoid: the Dubins
    path of radius r_eff from A + x_c u_A to B - x_c u_B, plus 2 x_c (shorter by dpsi (r_eff - R)
    per turn). Start and goal turns cost x_c (1 - cos dpsi) over the plain Dubins distance."""
    rng = np.random.default_rng(7)
    kappa, sigma = FLEET_LIMITS.kappa_max, FLEET_LIMITS.sigma_max
    ell = kappa / sigma
    x_l = quad(lambda u: math.cos(0.5 * sigma * u * u), 0.0, ell, epsabs=1e-12)[0]
    y_l = quad(lambda u: math.sin(0.5 * sigma * u * u), 0.0, ell, epsabs=1e-12)[0]
    h = 0.5 * sigma * ell * ell
    x_c, r_eff = x_l - math.sin(h) / kappa, y_l + math.cos(h) / kappa
    for _ in range(6):
        start = Pose(0.0, float(rng.uniform(-2000, 2000)), float(rng.uniform(-1.2, 1.2)))
        goal = Pose(6000.0, float(rng.uniform(-2000, 2000)), float(rng.uniform(-1.2, 1.2)))
        a2 = Pose(
            start.east_m + x_c * math.cos(start.heading_rad),
            start.north_m + x_c * math.sin(start.heading_rad),
            start.heading_rad,
        )
        b2 = Pose(
            goal.east_m - x_c * math.cos(goal.heading_rad),
            goal.north_m - x_c * math.sin(goal.heading_rad),
            goal.heading_rad,
        )
        twin = _dubins(a2, b2, r_eff) + 2.0 * x_c
        length = plan_path(start, goal, [], FLEET_LIMITS, PlannerConfig()).path.length_m
        assert _dubins(start, goal, 200.0) <= length <= twin + 0.05


@pytest.mark.parametrize("base", [PAPER_T1, PlannerConfig(refine=False)], ids=["T1", "tangent"])
def test_refinement_never_lengthens_and_keeps_every_bound(base):
    zones, pairs = _field(1)
    gains = []
    for start, goal in pairs[:1] if base is PAPER_T1 else pairs:  # T1 is slow to plan here
        cfg = replace(base, margin_m=30.0)
        raw = plan_path(start, goal, zones, FLEET_LIMITS, cfg)
        refined = plan_path(start, goal, zones, FLEET_LIMITS, replace(cfg, refine=True))
        assert refined.path.length_m <= raw.path.length_m + 1e-9
        assert refined.graph_length_m == pytest.approx(raw.graph_length_m, abs=1e-6)
        _assert_flyable(refined.path, FLEET_LIMITS, zones, 30.0)
        e, n, psi = refined.path.end_pose
        assert math.hypot(e - goal.east_m, n - goal.north_m) < 1e-6
        assert abs(math.remainder(psi - goal.heading_rad, math.tau)) < 1e-9
        gains.append(raw.path.length_m - refined.path.length_m)
    assert max(gains) > 0.0  # it did move something, so the checks above checked a new path


def test_refinement_straightens_the_papers_staircase():
    """On the paper's routes alone the path is a staircase; the refinement must shorten it."""
    start, goal = Pose(0.0, -1462.5, 1.09), Pose(6000.0, 1055.1, -0.77)
    raw = plan_path(start, goal, [], FLEET_LIMITS, PAPER_ONLY)
    refined = plan_path(start, goal, [], FLEET_LIMITS, replace(PAPER_ONLY, refine=True))
    assert refined.path.length_m < raw.path.length_m - 10.0
    assert refined.refinement_gain_m == pytest.approx(raw.path.length_m - refined.path.length_m)
    _assert_flyable(refined.path, FLEET_LIMITS, [], 0.0)


@pytest.mark.parametrize("cfg", [TANGENT_ONLY, PlannerConfig()], ids=["tangent-only", "default"])
def test_a_tangent_turn_through_a_zone_is_never_flown(cfg):
    """A zone inside the left turn out of A (its straight legs are clear): the direct left turn
    onto the tangent towards B would cross it, so the path must go round another way."""
    start, goal = Pose(0.0, 0.0, 0.0), Pose(0.0, 1500.0, math.pi)
    zone = Zone("Z", ((150.0, 100.0), (300.0, 100.0), (300.0, 250.0), (150.0, 250.0)))
    free = plan_path(start, goal, [], FLEET_LIMITS, cfg)
    line = shapely.LineString(free.path.sample_spacing(0.5).xy)
    assert line.intersects(shapely.Polygon(zone.exterior))  # the free-space path would cross it
    planned = plan_path(start, goal, [zone], FLEET_LIMITS, cfg)
    _assert_flyable(planned.path, FLEET_LIMITS, [zone], 0.0)
    assert planned.path.length_m > free.path.length_m


def test_a_reversal_at_the_start_uses_split_tangent_turns_near_the_dubins_bound():
    """Beyond the 150 deg cap the start turn is split in two on tangent circles; the clothoid
    start costs about 2 x_c (41 m at R = 200 m) over the Dubins distance for a 180 deg turn."""
    start, goal = Pose(0.0, 0.0, math.pi), Pose(3000.0, 0.0, 0.0)
    planned = plan_path(start, goal, [], FLEET_LIMITS, PlannerConfig())
    bound = _dubins(start, goal, 200.0)
    assert bound <= planned.path.length_m <= bound + 60.0
    assert [r.kind for r in planned.routes_used].count("tangent") >= 2
    _assert_flyable(planned.path, FLEET_LIMITS, [], 0.0)


def test_turns_tested_in_groups_get_the_answers_of_one_call_per_group(monkeypatch):
    """The refinement tests the turns of many candidates in one call (``groups``): each group's
    turns must be outlined with the point counts of a call of their own, so that the answers
    are those of one call per group (which the refinement made before, and whose paths
    test_planning_pinned records)."""
    from clotho_mission.geometry.turns import turn_metrics
    from clotho_mission.planning import tangents

    zones, _ = _field(1)
    checker = ZoneChecker.build(zones, 30.0)
    rng = np.random.default_rng(7)
    n = 600
    q = np.column_stack([rng.uniform(800, 5200, n), rng.uniform(-1800, 1800, n)])
    h_in = rng.uniform(-math.pi, math.pi, n)
    h_out = h_in + rng.choice([-1.0, 1.0], n) * rng.uniform(0.05, math.radians(150), n)
    offset, _ = turn_metrics(np.abs(h_out - h_in), FLEET_LIMITS)
    p_in = q - offset[:, None] * np.column_stack([np.cos(h_in), np.sin(h_in)])
    p_out = q + offset[:, None] * np.column_stack([np.cos(h_out), np.sin(h_out)])
    groups = np.repeat(np.arange(n), rng.integers(1, 4, n))[:n]

    outlined: dict[float, int] = {}  # each outlined turn's |delta| -> its number of points
    real = tangents.turn_points

    def recording(delta, limits, n_pts):
        outlined.update({float(d): n_pts for d in delta})
        return real(delta, limits, n_pts)

    monkeypatch.setattr(tangents, "turn_points", recording)
    together = tangents.turns_clear(checker, FLEET_LIMITS, h_in, h_out, q, p_in, p_out, groups)
    points_together, outlined = outlined, {}
    alone = np.empty(n, dtype=bool)
    for g in np.unique(groups):
        m = groups == g
        alone[m] = tangents.turns_clear(
            checker, FLEET_LIMITS, h_in[m], h_out[m], q[m], p_in[m], p_out[m]
        )
    assert len(points_together) > 60 and len(set(points_together.values())) > 3
    assert points_together == outlined
    assert 50 < int((~together).sum()) < n - 50  # both answers are exercised
    assert np.array_equal(together, alone)
