"""The seeded zone-field fleet generator (issue 10's benchmark fleets)."""

from __future__ import annotations

import dataclasses
import math

import shapely
import yaml

from clotho_mission.planning import grown_zones
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.synthetic.zone_field import (
    ZoneField,
    zone_field_document,
    zone_field_scenario,
)


def test_same_seed_gives_the_same_fleet_and_other_seeds_others():
    assert zone_field_document(7) == zone_field_document(7)
    assert zone_field_scenario(7) == zone_field_scenario(7)
    assert zone_field_document(7)["vehicles"] != zone_field_document(8)["vehicles"]
    assert zone_field_document(7)["no_fly_zones"] != zone_field_document(8)["no_fly_zones"]


def test_the_loader_reads_the_document_to_the_generated_scenario(tmp_path):
    """The scenario built without the loader has the values the loader gives its document."""
    for seed in (0, 3):
        path = tmp_path / f"field{seed}.yaml"
        path.write_text(yaml.safe_dump(zone_field_document(seed), sort_keys=False))
        loaded = load_scenario(path)
        made = zone_field_scenario(seed)
        for f in dataclasses.fields(made):
            if f.name not in ("source", "echo"):
                assert getattr(loaded, f.name) == getattr(made, f.name), f.name


def test_fleet_has_the_issue_setup_and_every_endpoint_is_clear_of_the_grown_zones():
    for seed in range(5):
        s = zone_field_scenario(seed)
        assert len(s.vehicles) == 8 and len(s.zones) == 4
        assert s.planner.grid_points == 16 and s.planner.directions == 6
        assert s.planner.margin_m == 30.0
        assert all(math.isclose(v.aircraft.min_turn_radius_m, 200.0) for v in s.vehicles)
        grown = grown_zones(s.zones, s.planner.margin_m)
        for i, a in enumerate(grown):  # rotated rectangles, apart from each other
            assert shapely.get_num_coordinates(a.exterior) == 5
            for b in grown[i + 1 :]:
                assert a.distance(b) > 100.0
        union = shapely.union_all(grown)
        for v in s.vehicles:
            for p in (v.start, v.goal):
                # room for two full turns before the nearest grown zone
                assert union.distance(shapely.Point(p.east_m, p.north_m)) > 2 * 200.0
            # the aircraft crosses the field: start and goal on opposite sides
            assert (
                math.dist((v.start.east_m, v.start.north_m), (v.goal.east_m, v.goal.north_m))
                >= 4000.0
            )


def test_parameters_change_the_sizes():
    s = zone_field_scenario(1, ZoneField(aircraft=3, zones=6, field_m=6000.0))
    assert len(s.vehicles) == 3 and len(s.zones) == 6
