"""`bench --suite peers`: OMPL's answers are collision-free and the table's numbers add up."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from clotho_mission.bench import BenchOptions, run_suites
from clotho_mission.bench.ompl_peer import enters_zones


def test_the_exact_check_catches_a_path_through_a_zone_and_passes_one_along_its_edge():
    zone = shapely.Polygon([(0, 0), (100, 0), (100, 100), (0, 100)])
    through = np.stack([np.linspace(-50, 150, 801), np.full(801, 50.0)], axis=1)
    grazing = np.stack([np.linspace(-50, 150, 801), np.full(801, 100.0)], axis=1)  # on the edge
    corner = np.array([[98.5, -0.5], [100.5, 1.5]])  # a chord that cuts the corner by 0.5 m
    assert enters_zones(through, zone)
    assert not enters_zones(grazing, zone)
    assert enters_zones(corner, zone)
    assert not enters_zones(through, None)


def test_peer_table_ompl_paths_are_clear_and_numbers_are_consistent():
    pytest.importorskip("ompl", reason="the peer suite needs OMPL (pip install ompl)")
    (table,) = run_suites(["peers"], BenchOptions(quick=True, budget_s=1.0, seed=3))["peers"]
    aircraft = [r for r in table.rows if r["id"] != "total"]
    assert {r["case"] for r in aircraft} == {"seed 3", "paper case 1", "paper case 2"}
    for r in aircraft:
        # both answers stay out of the grown zones (checked independently of both planners)
        assert r["clear"] == "yes" and r["ompl_clear"] == "yes", r
        assert r["ratio"] == pytest.approx(r["length_m"] / r["ompl_m"], abs=1e-5)
        assert r["vs_dubins"] == pytest.approx(r["length_m"] / r["dubins_m"], abs=1e-5)
        # the obstacle-free Dubins distance is a lower bound of both (curvature-bounded) paths
        assert r["dubins_m"] <= r["ompl_m"] + 0.01 and r["dubins_m"] <= r["length_m"] + 0.01
        assert 0 < r["ompl_s"] <= 1.0 + 0.5 and r["time_s"] > 0
    # with nothing in the way OMPL finds the Dubins path itself (paper case 1)
    case1 = next(r for r in aircraft if r["case"] == "paper case 1")
    assert case1["ompl_m"] == pytest.approx(case1["dubins_m"], abs=0.01)
    fleet = [r for r in aircraft if r["case"] == "seed 3"]
    (total,) = [r for r in table.rows if r["id"] == "total" and r["case"] == "seed 3"]
    assert total["length_m"] == pytest.approx(sum(r["length_m"] for r in fleet), abs=0.02)
    assert total["ompl_m"] == pytest.approx(sum(r["ompl_m"] for r in fleet), abs=0.02)
    assert total["ratio"] == pytest.approx(total["length_m"] / total["ompl_m"], abs=1e-5)
