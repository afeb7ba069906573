"""Record the deconfliction stage's inputs and outputs for tests/test_timing_fast.py.

Run from the repository root: ``python tests/data/record_deconfliction.py OUT.json COMMIT``.
The paths are planned once here and stored with the results, so the test replays the
deconfliction on exactly these paths whatever later changes to the planner do. The file
tests/data/deconfliction_652a488.json was written by commit 652a488's code (MathOpt model built
one constraint at a time, every speed problem sent to HiGHS).
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

from clotho_mission.pipeline import fleet_winds, plan_fleet_paths
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.synthetic.zone_field import zone_field_document
from clotho_mission.timing import TimingVehicle, deconflict
from clotho_mission.timing.ground_speed import ground_speed_limits

ROOT = Path(__file__).resolve().parents[2]


def record(scenario_file: Path) -> dict[str, object]:
    sc = load_scenario(scenario_file)
    paths = plan_fleet_paths(sc, 1)
    winds = fleet_winds(sc)
    vehicles = [
        TimingVehicle(
            v.id,
            paths[v.id].path,
            v.altitude_m,
            ground_speed_limits(v.id, paths[v.id].path, v.aircraft.speed, winds[v.id]),
            v.aircraft.accel,
        )
        for v in sc.vehicles
    ]
    fleet = deconflict(vehicles, sc.deconfliction)
    return {
        "settings": asdict(sc.deconfliction),
        "vehicles": [
            {
                "id": v.id,
                "segments": [s.to_dict() for s in v.path.segments],
                "altitude_m": v.altitude_m,
                "speed": asdict(v.speed),
                "accel": asdict(v.accel),
            }
            for v in vehicles
        ],
        "result": {
            "priority": list(fleet.priority),
            "strategy": fleet.strategy,
            "min_separation_m": fleet.min_separation_m,
            "vehicles": {
                v.id: {
                    "arrival_s": v.arrival_s,
                    "status": v.status,
                    "binaries": v.binaries,
                    "trajectory": v.trajectory.to_dict(),
                    "conflicts": [
                        {"other": c.other, "episode": c.episode, "choice": c.choice, "how": c.how}
                        for c in v.conflicts
                    ],
                }
                for v in fleet.vehicles
            },
        },
    }


def main() -> None:
    out, commit = Path(sys.argv[1]), sys.argv[2]
    import yaml

    cases = {
        "paper_case3": ROOT / "missions" / "paper_case3.yaml",
        "paper_case4_10uav": ROOT / "missions" / "paper_case4_10uav.yaml",
    }
    for seed in (1, 3):
        zf = Path("/tmp") / f"zone_field_seed{seed}.yaml"
        zf.write_text(yaml.safe_dump(zone_field_document(seed), sort_keys=False))
        cases[f"zone_field_seed{seed}"] = zf
    data = {"recorded_by": f"commit {commit}", "cases": {k: record(f) for k, f in cases.items()}}
    out.write_text(json.dumps(data, indent=None, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main()
