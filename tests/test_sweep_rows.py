"""Rows of the start-time sweep settled from the table alone
(:func:`clotho_mission.timing.circle_sets.sweep_rows`) give the episodes that settling every
circle one by one gives, bit for bit, on a seeded corridor fleet: trains of aircraft trailing on
shared lanes (the rows this settles) and crossing corridors (the rows it leaves to the circles).
Every conflict search of a whole deconfliction is repeated with the sweep rows off and compared.
"""

from __future__ import annotations

import numpy as np
import pytest

from clotho_mission.pipeline import fleet_winds, plan_fleet_paths
from clotho_mission.synthetic.corridors import corridor_fleet
from clotho_mission.timing import TimingVehicle, conflicts, deconflict
from clotho_mission.timing.ground_speed import ground_speed_limits

# the module (the package's name deconflict is its function)
deconflict_module = __import__("clotho_mission.timing.deconflict", fromlist=["find_episodes"])


def _same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert (x.other, x.index) == (y.other, y.index)
        for f in ("t_s", "s1_m", "s2_m"):
            assert np.array_equal(getattr(x, f), getattr(y, f)), f


@pytest.fixture(scope="module")
def fleet():
    scenario = corridor_fleet(60, seed=5)
    paths = plan_fleet_paths(scenario, workers=1)
    winds = fleet_winds(scenario)
    vehicles = [
        TimingVehicle(
            v.id, paths[v.id].path, v.altitude_m,
            ground_speed_limits(v.id, paths[v.id].path, v.aircraft.speed, winds[v.id]),
            v.aircraft.accel,
        )
        for v in scenario.vehicles
    ]  # fmt: skip
    return vehicles, scenario.deconfliction


def test_sweep_rows_give_every_episode_of_a_corridor_fleet_bit_for_bit(monkeypatch, fleet):
    vehicles, settings = fleet
    assert settings.start_tolerance_s > 0  # the sweep: several circles per check time
    find = conflicts.find_episodes
    seen = {"calls": 0, "episodes": 0, "centres": 0, "one_by_one": 0}
    centre_sets, circle_runs = conflicts._centre_sets, conflicts._circle_runs

    def counted(samples_xy, tab, sel, xy, radius_m):
        seen["one_by_one"] += len(sel)
        return centre_sets(samples_xy, tab, sel, xy, radius_m)

    def runs(index, other_path, sigma, k, radius_m):
        seen["centres"] += len(sigma)
        return circle_runs(index, other_path, sigma, k, radius_m)

    def both(*args, **kwargs):
        with monkeypatch.context() as m:
            m.setattr(conflicts, "_centre_sets", counted)
            m.setattr(conflicts, "_circle_runs", runs)
            got = find(*args, **kwargs)
        with monkeypatch.context() as m:
            m.setattr(conflicts, "SWEEP_ROWS", False)
            want = find(*args, **kwargs)
        _same(want, got)
        seen["calls"] += 1
        seen["episodes"] += len(want)
        return got

    monkeypatch.setattr(deconflict_module, "find_episodes", both)
    timing = deconflict(vehicles, settings)
    assert timing.min_separation_m >= settings.safety_distance_m - 1e-6
    assert seen["calls"] > 100 and seen["episodes"] > 100
    # the sweep rows did the work: most circles were never settled one by one
    assert seen["one_by_one"] < 0.5 * seen["centres"]
