"""The conflict search of large fleets, made faster, finds what it found before, bit for bit, on
a seeded corridor fleet: trains of aircraft trailing on shared lanes and crossing corridors.

* Rows of the start-time sweep settled from the table alone
  (:func:`clotho_mission.timing.circle_sets.sweep_rows`, the trailing pairs' rows) give the
  episodes that settling every circle one by one gives: every conflict search of a whole
  deconfliction is repeated with the sweep rows off and compared.
* The searches done ahead by a forked helper (:mod:`clotho_mission.timing.pair_search`) give the
  deconfliction that searching everything in this process gives; the dense check's pairs split
  with one (:mod:`clotho_mission.timing.dense_pairs`) are the same list.
"""

from __future__ import annotations

import numpy as np
import pytest

from clotho_mission.forked import Forked
from clotho_mission.pipeline import fleet_winds, plan_fleet_paths
from clotho_mission.synthetic.corridors import corridor_fleet
from clotho_mission.timing import TimingVehicle, conflicts, deconflict, dense_pairs, pair_search
from clotho_mission.timing.ground_speed import ground_speed_limits
from test_conflicts_certified import _same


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

    monkeypatch.setattr(pair_search, "find_episodes", both)
    timing = deconflict(vehicles, settings)
    assert timing.min_separation_m >= settings.safety_distance_m - 1e-6
    assert seen["calls"] > 100 and seen["episodes"] > 100
    # the sweep rows did the work: most circles were never settled one by one
    assert seen["one_by_one"] < 0.5 * seen["centres"]


def test_searches_done_ahead_by_a_forked_helper_give_the_same_deconfliction(monkeypatch, fleet):
    vehicles, settings = fleet
    monkeypatch.setattr(pair_search, "AHEAD_FROM", 20)
    monkeypatch.setattr(pair_search, "CHUNK", 8)
    alone = deconflict(vehicles, settings)
    helpers = []
    searched_here = [0]
    episodes = pair_search.PairSearch.episodes

    def counted(self, vid, other, traj):
        searched_here[0] += 1
        return episodes(self, vid, other, traj)

    def spawn(fn):
        helpers.append(Forked(True, fn))
        assert helpers[-1].forked  # a child runs it
        return helpers[-1]

    monkeypatch.setattr(pair_search.PairSearch, "episodes", counted)
    ahead = deconflict(vehicles, settings, spawn=spawn)
    # the helpers ran (forked: what they searched was not searched here), all collected
    assert len(helpers) >= 4 and not any(h.forked for h in helpers)
    pairs = len(vehicles) * (len(vehicles) - 1) // 2
    assert searched_here[0] < 0.7 * pairs
    assert ahead.min_separation_m == alone.min_separation_m
    assert ahead.priority == alone.priority
    for a, b in zip(alone.vehicles, ahead.vehicles, strict=True):
        assert a.id == b.id and a.status == b.status
        for f in ("t_s", "s_m", "v_ms", "a_ms2"):
            assert np.array_equal(getattr(a.trajectory, f), getattr(b.trajectory, f)), f
        assert a.conflicts == b.conflicts
    assert sum(len(v.conflicts) for v in alone.vehicles) > 50


def test_dense_check_split_with_a_forked_helper_lists_the_same_pairs(monkeypatch, fleet):
    """The dense check's later blocks of pairs checked by a forked child: the same list, in the
    same order, with the same figures, as checking every block here."""
    vehicles, settings = fleet
    timing = deconflict(vehicles, settings)
    items = [(v.id, v.path, timing.vehicle(v.id).trajectory, v.altitude_m) for v in vehicles]
    monkeypatch.setattr(dense_pairs, "_REFINE_BLOCK", 40)
    alone = dense_pairs.fleet_separation(items, settings.safety_distance_m)
    helpers = []

    def spawn(fn):
        helpers.append(Forked(True, fn))
        assert helpers[-1].forked  # a child runs it
        return helpers[-1]

    split = dense_pairs.fleet_separation(items, settings.safety_distance_m, spawn=spawn)
    assert len(alone) >= dense_pairs.SPLIT_FROM_BLOCKS * 40 and len(helpers) >= 1
    assert split == alone  # PairSeparation values: ids, distance, time and place, all exact
    assert min(p.min_m for p in alone) == timing.min_separation_m
