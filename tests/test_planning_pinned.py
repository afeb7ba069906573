"""The planner's speed-ups change no result (issue 10, item 3): every planned path of the peer
benchmark's fleets (zone-field seeds 1-5, 8 aircraft among 4 zones) and of the paper's cases has
the length it had before them, to 1e-6 m.

The lengths in tests/data/planned_lengths_652a488.json were recorded by commit 652a488's code (the
planner before the speed-up), not by the code under test.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from clotho_mission.pipeline import plan_fleet_paths
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.synthetic.zone_field import zone_field_scenario

ROOT = Path(__file__).resolve().parents[1]
PINNED = json.loads((Path(__file__).parent / "data" / "planned_lengths_652a488.json").read_text())
TOL_M = 1e-6
#: bundled cases that are another case with only timing settings changed (the paths are the
#: same scenario's): pinned to that case's recorded lengths
SAME_PATHS = {"paper_case4_10uav_headroom": "paper_case4_10uav"}


def _scenario(name: str):
    if name.startswith("zone_field_"):
        return zone_field_scenario(int(name.rsplit("_", 1)[1]))
    return load_scenario(ROOT / "missions" / f"{name}.yaml")


@pytest.mark.parametrize("name", sorted(PINNED["fleets"]))
def test_planned_lengths_are_those_of_652a488(name):
    expected = PINNED["fleets"][name]
    paths = plan_fleet_paths(_scenario(name))
    assert list(paths) == list(expected)
    for vid, length in expected.items():
        assert abs(paths[vid].path.length_m - length) <= TOL_M, vid


def test_the_pinned_set_covers_the_peer_fleets_and_every_paper_case():
    cases = {p.stem for p in (ROOT / "missions").glob("paper_case*.yaml")}
    assert set(PINNED["fleets"]) | set(SAME_PATHS) == cases | {
        f"zone_field_{s}" for s in range(1, 6)
    }


@pytest.mark.parametrize(("name", "base"), sorted(SAME_PATHS.items()))
def test_a_timing_variant_plans_the_pinned_paths_of_its_base_case(name, base):
    """Its scenario differs from the base only in deconfliction settings, and its paths have the
    base case's recorded lengths."""
    variant, original = _scenario(name), _scenario(base)
    assert variant.vehicles == original.vehicles and variant.zones == original.zones
    assert variant.planner == original.planner
    assert variant.deconfliction != original.deconfliction
    expected = PINNED["fleets"][base]
    paths = plan_fleet_paths(variant)
    assert list(paths) == list(expected)
    for vid, length in expected.items():
        assert abs(paths[vid].path.length_m - length) <= TOL_M, vid
