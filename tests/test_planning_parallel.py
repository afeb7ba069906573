"""The parallel fleet planner gives the serial planner's paths, and its errors."""

from __future__ import annotations

import dataclasses

import pytest

from clotho_mission.errors import PlanningError
from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.pipeline import plan_fleet_paths, plan_paths, planner_config
from clotho_mission.scenario.model import Zone
from clotho_mission.synthetic.zone_field import ZoneField, zone_field_scenario

#: a small zone field, so the test plans in seconds; the same generator as the benchmark fleets
FIELD = ZoneField(aircraft=4, zones=3, grid_points=8, directions=4)


def _same(a, b):
    assert a.path == b.path  # every segment, bit for bit
    assert a.routes_used == b.routes_used
    assert (a.graph_nodes, a.graph_edges, a.graph_length_m) == (
        b.graph_nodes,
        b.graph_edges,
        b.graph_length_m,
    )


def test_parallel_planner_gives_the_serial_paths():
    scenario = zone_field_scenario(11, FIELD)
    serial = plan_fleet_paths(scenario, workers=1)
    parallel = plan_fleet_paths(scenario, workers=2)
    assert list(parallel) == [v.id for v in scenario.vehicles] == list(serial)
    for vid in serial:
        _same(serial[vid], parallel[vid])


def test_parallel_planner_raises_the_planning_error_of_the_failing_aircraft():
    scenario = zone_field_scenario(11, FIELD)
    jobs = []
    for v in scenario.vehicles:
        jobs.append(
            (
                v.id,
                v.start,
                v.goal,
                TurnLimits(v.aircraft.kappa_max_per_m, v.aircraft.sigma_max_per_m2),
            )
        )
    # a zone on the third aircraft's goal: that aircraft, and only it, cannot be planned
    g = scenario.vehicles[2].goal
    box = Zone(
        "Z",
        tuple(
            (g.east_m + dx, g.north_m + dy)
            for dx, dy in ((-50, -50), (50, -50), (50, 50), (-50, 50))
        ),
    )
    with pytest.raises(PlanningError) as err:
        plan_paths(jobs, (*scenario.zones, box), planner_config(scenario), workers=2)
    assert err.value.vehicle == scenario.vehicles[2].id
    assert "goal point" in str(err.value)


def test_workers_must_be_positive():
    with pytest.raises(ValueError):
        plan_paths([], (), planner_config(zone_field_scenario(1)), workers=0)


def test_bounded_search_returns_the_optimum_of_the_whole_graph_on_zone_fields():
    """The bounded attempts (planner._solve: the tangent routes' path, else Dubins multiples) never
    prune the graph's own optimum."""
    from clotho_mission.planning import plan_path
    from clotho_mission.planning.clearance import ZoneChecker
    from clotho_mission.planning.graph import search_graph
    from clotho_mission.planning.result import Stopwatch

    field = ZoneField(aircraft=4, zones=4, grid_points=8, directions=6)
    scenario = zone_field_scenario(1, field)
    # refinement after the search would shorten the bounded path below the graph's optimum
    cfg = dataclasses.replace(planner_config(scenario), refine=False)
    checker = ZoneChecker.build(scenario.zones, cfg.margin_m)
    for v in scenario.vehicles:
        limits = TurnLimits(v.aircraft.kappa_max_per_m, v.aircraft.sigma_max_per_m2)
        full = search_graph(v.start, v.goal, limits, cfg, checker, Stopwatch(), None)
        bounded = plan_path(v.start, v.goal, scenario.zones, limits, cfg)
        assert full is not None
        assert "bound" in bounded.stage_times_s
        assert bounded.path.length_m == pytest.approx(full.path.length_m, abs=1e-6)
