"""The whole-flight check under both models at once equals each model checked on its own.

``check_whole_flights`` flies every vehicle's run-in legs for both models in one batch and
remembers them (safety/runin.py); nothing of that may change a report. Each reference here is
checked alone, from a cold memo, as the two separate calls did before.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from clotho_mission.safety.fleet import Flight, check_whole_flight, check_whole_flights
from clotho_mission.safety.occupancy import RUNIN_PHASES, runin_key
from clotho_mission.safety.runin import clear_memo, runin_legs

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def case3():
    from clotho_mission.pipeline import run_pipeline
    from clotho_mission.scenario.loader import load_scenario

    scenario = load_scenario(ROOT / "missions" / "paper_case3.yaml")
    run = run_pipeline(scenario, workers=1)
    flights = [
        Flight(
            v.id,
            run.missions[v.id].items,
            run.paths[v.id].path,
            run.timing.vehicle(v.id).trajectory,
            run.timing.vehicle(v.id).altitude_m,
            v.aircraft,
            autopilot=run.missions[v.id].autopilot,
            site_temperature_c=scenario.site.temperature_c,
        )
        for v in scenario.vehicles
    ]
    return flights, run.plan.frame, scenario.deconfliction.safety_distance_m


def test_both_models_checked_together_equal_each_model_checked_alone(case3):
    flights, frame, safety = case3
    clear_memo()
    together = check_whole_flights(flights, frame, safety, ("planned", "commanded"))
    alone = []
    for model in ("planned", "commanded"):
        clear_memo()
        alone.append(check_whole_flight(flights, frame, safety, model))
    assert [r.model for r in together] == ["planned", "commanded"]
    for shared, single in zip(together, alone):
        assert shared.model == single.model
        # every pair of phases: the same closest approach, time and place, exactly
        assert shared.approaches == single.approaches
        assert shared.per_phase == single.per_phase
        assert shared.to_dict() == single.to_dict()
    # the check covers holds and run-ins here, so the shared legs were exercised
    assert {"hold/hold", "run-in/run-in"} <= set(together[0].per_phase)


def test_a_fleet_of_run_ins_flown_in_one_batch_equals_each_flown_alone():
    holds = [
        ((-700.0, 1900.0, 100.0, 240.0), (-300.0, 1500.0), 21.0),
        ((4600.0, 3700.0, 130.0, -240.0), (4100.0, 3300.0), 19.5),
        ((0.0, -400.0, 100.0, 320.0), (900.0, -300.0), 24.0),
        ((2700.0, 5300.0, 160.0, -120.0), (2690.0, 4700.0), 17.0),
    ]
    keys = [runin_key(h, a, v) for h, a, v in holds]
    clear_memo()
    batch = runin_legs(keys)
    for key, together in zip(keys, batch):
        clear_memo()
        (single,) = runin_legs([key])
        assert together.east_m.shape == single.east_m.shape == (RUNIN_PHASES, len(single.t_s))
        for a, b in zip(together, single):
            np.testing.assert_array_equal(a, b)
        # each leg ends passing its own A at t = 0
        assert np.all(np.isfinite(single.pass_s))
        assert math.isclose(float(single.t_s[-1]), 0.0)
    clear_memo()


def test_a_batch_of_more_new_legs_than_the_memo_holds_is_answered_whole(monkeypatch):
    """A fleet of 300 holds asks for more new legs at once than the memo keeps: each key still
    gets its own legs (the memo's first entries are pushed out while the batch is stored)."""
    import clotho_mission.safety.runin as runin

    monkeypatch.setattr(runin, "MEMO_SIZE", 2)
    holds = [
        ((-700.0 + 90.0 * k, 1900.0, 100.0, 240.0), (-300.0 + 90.0 * k, 1500.0), 21.0)
        for k in range(5)
    ]
    keys = [runin_key(h, a, v) for h, a, v in holds]
    clear_memo()
    batch = runin_legs(keys + keys[:1])
    assert len(batch) == 6
    for key, together in zip(keys + keys[:1], batch):
        clear_memo()
        (single,) = runin_legs([key])
        for a, b in zip(together, single):
            np.testing.assert_array_equal(a, b)
    clear_memo()


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_placement_comparison_within_the_cutoff_finds_every_loss_exactly(seed):
    """pair_separation with binned bounds compares only the instants of bins that come within the
    cutoff: every approach closer than it must be the one the full comparison finds (distance,
    instant and place), and nothing closer may be missed."""
    from clotho_mission.safety.bounds import BoundsCache
    from clotho_mission.safety.separation import losses, pair_separation
    from test_scale import _random_occupancies

    occ = _random_occupancies(seed)
    cache = BoundsCache()
    found = 0
    for i, oa in enumerate(occ):
        for ob in occ[i + 1 :]:
            full = losses(pair_separation(oa, ob), 20.0)
            cut = losses(pair_separation(oa, ob, cutoff_m=20.0, bounds=cache), 20.0)
            assert cut == full
            found += len(full)
    assert found  # the fleet has losses to find
