"""Missions built finer where only the as-commanded flight loses separation (safety.finer_missions).

Two aircraft cross at right angles (the deconfliction slows one), a third flies far away. Their
missions are first built coarse (``mission.max_deviation`` 12 m, ``speed_step`` 2 m/s), so that
the items, flown as commanded (TECS's speed response, the legs as chords), stray metres from the
plan. The check distance is chosen between the commanded and the planned closest approach, so the
loss is the commanded model's alone: the two models are independent (the planned clothoid
trajectory against the items flown through the autopilot's speed response), and the refinement
must bring the commanded flight back to the check distance with finer items, touching nothing else.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.build import build_mission
from clotho_mission.pipeline import run_pipeline
from clotho_mission.safety.finer_missions import (
    commanded_only_losses,
    finer_settings,
    refine_commanded_losses,
)
from clotho_mission.safety.fleet import Flight, check_whole_flights
from clotho_mission.scenario.loader import load_scenario
from scenario_doc import scenario_doc

VEHICLES = [
    {"id": "uav1", "start": {"east": 0, "north": -1500}, "start_heading": 0,
     "goal": {"east": 0, "north": 1500}, "goal_heading": 0, "altitude": 100},
    {"id": "uav2", "start": {"east": -1500, "north": 0}, "start_heading": 90,
     "goal": {"east": 1500, "north": 0}, "goal_heading": 90, "altitude": 100},
    {"id": "uav3", "start": {"east": 5000, "north": -1500}, "start_heading": 0,
     "goal": {"east": 5000, "north": 1500}, "goal_heading": 0, "altitude": 100},
]  # fmt: skip


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    doc = scenario_doc(
        vehicles=VEHICLES,
        no_fly_zones=[],
        mission={"max_deviation": 12, "speed_step": 2.0, "start": "immediate", "end": "loiter"},
    )
    path = Path(tmp_path_factory.mktemp("finer")) / "crossing.yaml"
    path.write_text(yaml.safe_dump(doc))
    scenario = load_scenario(path)
    run = run_pipeline(scenario, workers=1)
    frame = EnuFrame(scenario.origin)

    def build(vid, level):
        s = finer_settings(scenario.mission_for(vid), level)
        vt = run.timing.vehicle(vid)
        return build_mission(
            vid, run.paths[vid].path, vt.trajectory, vt.altitude_m, s, frame, scenario.zones,
            scenario.vehicle(vid).aircraft,
        )  # fmt: skip

    def check_at(distance_m):
        def check(missions):
            flights = [
                Flight(
                    v.id,
                    missions[v.id].items,
                    run.paths[v.id].path,
                    run.timing.vehicle(v.id).trajectory,
                    run.timing.vehicle(v.id).altitude_m,
                    v.aircraft,
                )
                for v in scenario.vehicles
            ]
            return check_whole_flights(flights, frame, distance_m)

        return check

    return run, build, check_at


def _min(reports, model):
    return next(w.min_m for w in reports if w.model == model)


def test_a_commanded_only_loss_is_removed_by_finer_missions_of_that_pair_alone(crossing):
    run, build, check_at = crossing
    check = check_at(45.0)
    first = check(run.missions)
    # the premise: the plan keeps 45 m, the coarse items do not
    assert _min(first, "planned") >= 45.0 > _min(first, "commanded")
    assert {frozenset(x[:2]) for x in commanded_only_losses(first)} == {frozenset(("uav1", "uav2"))}

    done = refine_commanded_losses(run.missions, first, build, check)

    assert commanded_only_losses(done.whole_flight) == []
    assert _min(done.whole_flight, "commanded") >= 45.0
    assert _min(done.whole_flight, "planned") == _min(first, "planned")  # the plan is the plan
    assert set(done.levels) == {"uav1", "uav2"} and all(v >= 1 for v in done.levels.values())
    for vid in ("uav1", "uav2"):
        tol = done.missions[vid].stats.deviation_tolerance_m
        assert tol == pytest.approx(12.0 / 2 ** done.levels[vid])
    # uav1 flies straight at cruise (the same items at any tolerance); uav2 yields, and finer
    # speed stretches follow its slow-down more closely
    assert done.missions["uav2"].items != run.missions["uav2"].items
    assert done.missions["uav3"] is run.missions["uav3"]  # no loss: its mission bit for bit
    assert any("uav1/uav2" in n and "finer" in n for n in done.notes)


def test_a_loss_the_plan_itself_has_is_not_the_missions_to_mend(crossing):
    run, build, check_at = crossing
    check = check_at(50.0)  # above the planned closest approach
    first = check(run.missions)
    assert _min(first, "planned") < 50.0
    done = refine_commanded_losses(run.missions, first, build, check)
    assert done.levels == {} and done.notes == ()
    assert all(done.missions[v] is run.missions[v] for v in run.missions)
    assert done.whole_flight is first


def test_refinement_stops_at_its_last_level_and_leaves_the_loss_for_the_verification(crossing):
    run, build, check_at = crossing
    check = check_at(47.5)  # just under the plan's 47.6 m: the speed response alone loses more
    first = check(run.missions)
    assert _min(first, "planned") >= 47.5
    done = refine_commanded_losses(run.missions, first, build, check, max_level=2)
    assert done.levels == {"uav1": 2, "uav2": 2}
    assert commanded_only_losses(done.whole_flight) != []  # reported, not hidden
