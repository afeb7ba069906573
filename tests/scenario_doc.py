"""The one small valid scenario document the scenario tests start from (and break, or extend).

Two aircraft from the west side to the north-east, past one square zone P1 between them and
their goals; every position in ENU metres from the paper's origin.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

#: the zone P1 of the base document: 600 x 1000 m, clear of every start and goal
SQUARE = [
    {"east": 600, "north": 600},
    {"east": 1200, "north": 600},
    {"east": 1200, "north": 1600},
    {"east": 600, "north": 1600},
]


def scenario_doc(**changes: Any) -> dict[str, Any]:
    """A fresh valid scenario document; ``changes`` replace (or add) top-level sections."""
    doc: dict[str, Any] = {
        "version": 1,
        "name": "test",
        "origin": {"lat": 41.1155, "lon": 14.1781, "alt": 50},
        "aircraft": {
            "min_turn_radius": 260,
            "bank_rate_max_deg_s": 10,
            "speed": {"min": 5, "max": 25, "cruise": 18},
            "accel": {"min": -10, "max": 10},
        },
        "planner": {"grid_points": 16, "directions": 6, "margin": 0},
        "deconfliction": {"safety_distance": 20},
        "vehicles": [
            {
                "id": "uav1",
                "start": {"east": 0, "north": 0},
                "start_heading": 45,
                "goal": {"east": 2000, "north": 2000},
                "goal_heading": 67.5,
                "altitude": 100,
            },
            {
                "id": "uav2",
                "start": {"east": 0, "north": 300},
                "start_heading": 45,
                "goal": {"east": 2000, "north": 1800},
                "goal_heading": 67.5,
                "altitude": 100,
            },
        ],
        "no_fly_zones": [{"id": "P1", "polygon": copy.deepcopy(SQUARE)}],
    }
    doc.update(copy.deepcopy(changes))
    return doc


def write_doc(tmp_path: Path, doc: Any, name: str = "case.yaml") -> Path:
    """``doc`` as a YAML file in ``tmp_path`` (keys in the order given)."""
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path
