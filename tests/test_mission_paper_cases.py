"""The missions of the paper's test case 3, flown as commanded: separation and zone clearance.

Run as a script for the figures of any scenario (items, leg deviation, as-commanded vs planned
separation and clearance):

    python tests/test_mission_paper_cases.py missions/paper_case4_10uav.yaml
"""

from __future__ import annotations

import functools
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely

from clotho_mission.geo.frame import EnuFrame
from clotho_mission.mission.as_flown import AsCommanded, as_commanded_trajectory
from clotho_mission.mission.densify import grown_zone_union
from clotho_mission.mission.items import CMD_NAV_WAYPOINT
from clotho_mission.pipeline import PlanRun, run_pipeline
from clotho_mission.safety.separation import closest_approaches
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.scenario.model import Scenario

ROOT = Path(__file__).resolve().parents[1]
#: ArduPlane's navigation period (s), ArduPlane/Plane.cpp SCHED_TASK(navigate, 10 Hz)
T_NAV = 0.1


@functools.cache
def _planned(scenario_path: str) -> tuple[Scenario, PlanRun]:
    scenario = load_scenario(scenario_path)
    return scenario, run_pipeline(scenario, None)


def mission_figures(scenario_path: str | Path) -> dict[str, Any]:
    """Per vehicle: items, waypoints, speed changes, max leg deviation, zone clearance of the
    as-commanded and the planned flight; for the fleet: min pairwise distance of both."""
    scenario, run = _planned(str(scenario_path))
    frame = EnuFrame(scenario.origin)
    zones = grown_zone_union(scenario.zones, 0.0)
    planned: dict[str, AsCommanded] = {}
    commanded: dict[str, AsCommanded] = {}
    rows = {}
    for v in scenario.vehicles:
        mission = run.missions[v.id]
        timed = run.timing.vehicle(v.id)
        traj = timed.trajectory
        t = np.append(np.arange(0.0, traj.t_s[-1], 0.1), traj.t_s[-1])
        p = run.paths[v.id].path.sample(traj.s_at(t))
        planned[v.id] = AsCommanded(t, p.east_m, p.north_m, np.full(len(t), timed.altitude_m))
        commanded[v.id] = as_commanded_trajectory(mission.items, frame, v.aircraft.accel)

        def clearance(track: AsCommanded) -> float:
            if zones is None:
                return math.inf
            xy = np.stack([track.east_m, track.north_m], axis=-1)
            return float(np.min(shapely.distance(shapely.points(xy), zones)))

        rows[v.id] = {
            "items": mission.stats.item_count,
            "waypoints": mission.stats.waypoint_count,
            "speed_changes": mission.stats.speed_change_count,
            "max_leg_deviation_m": mission.stats.max_leg_deviation_m,
            "commanded_zone_clearance_m": clearance(commanded[v.id]),
            "planned_zone_clearance_m": clearance(planned[v.id]),
        }
    return {
        "vehicles": rows,
        "planned_min_distance_m": min(p.min_m for p in closest_approaches(planned)),
        "commanded_min_distance_m": min(p.min_m for p in closest_approaches(commanded)),
        "safety_distance_m": scenario.deconfliction.safety_distance_m,
        "max_items": scenario.mission.max_items,
        "max_deviation_m": scenario.mission.max_deviation_m,
    }


def test_case3_missions_keep_the_fleet_apart_as_commanded():
    figures = mission_figures(ROOT / "missions" / "paper_case3.yaml")
    assert figures["commanded_min_distance_m"] >= figures["safety_distance_m"]
    for row in figures["vehicles"].values():
        assert row["items"] <= figures["max_items"]
        assert row["max_leg_deviation_m"] <= figures["max_deviation_m"]
        assert row["commanded_zone_clearance_m"] >= 0.0


def spacing_shortfalls(scenario_path: str | Path) -> list[str]:
    """Route legs shorter than the stated minimum spacing d_min(v) = 3 v T + r, with v the
    largest planned speed on the leg and r the acceptance radius (param2) of the waypoint it
    leads to; positions from the items themselves."""
    scenario, run = _planned(str(scenario_path))
    frame = EnuFrame(scenario.origin)
    out = []
    for v in scenario.vehicles:
        mission = run.missions[v.id]
        traj = run.timing.vehicle(v.id).trajectory
        stats = mission.stats
        route = [
            mission.items[k]
            for k in range(stats.start_seq, stats.end_seq + 1)
            if mission.items[k].command == CMD_NAV_WAYPOINT
        ]
        lat = np.array([w.lat_deg for w in route])
        lon = np.array([w.lon_deg for w in route])
        e, n, _ = frame.to_enu(lat, lon, np.full(len(route), scenario.origin.alt_m + v.altitude_m))
        legs = np.hypot(np.diff(e), np.diff(n))
        t = np.append(np.arange(0.0, traj.t_s[-1], 0.05), traj.t_s[-1])
        s_t, v_t, _ = traj.state_at(t)
        s_route = np.array(mission.route_s_m)
        for k, leg in enumerate(legs, start=1):
            on_leg = (s_t >= s_route[k - 1] - 1e-6) & (s_t <= s_route[k] + 1e-6)
            speed = float(np.max(v_t[on_leg])) if np.any(on_leg) else float(np.max(v_t))
            need = 3.0 * speed * T_NAV + route[k].param2
            if leg < need:
                out.append(f"{v.id} seq {route[k].seq}: leg {leg:.1f} m < {need:.1f} m at {speed:.1f} m/s")
    return out


@pytest.mark.parametrize(
    "case", ["paper_case1", "paper_case2", "paper_case3", "paper_case4_10uav"]
)
def test_generated_waypoints_keep_the_stated_spacing_at_their_speed(case):
    assert spacing_shortfalls(ROOT / "missions" / f"{case}.yaml") == []


def test_corridor_missions_keep_the_fleet_apart_as_commanded():
    # the 10-aircraft corridor, where speed ramps as micro-legs made ArduPlane loop in SITL
    figures = mission_figures(ROOT / "missions" / "paper_case4_10uav.yaml")
    assert figures["commanded_min_distance_m"] >= figures["safety_distance_m"]
    for row in figures["vehicles"].values():
        assert row["items"] <= figures["max_items"]


if __name__ == "__main__":  # pragma: no cover
    result = mission_figures(sys.argv[1])
    print(
        f"{'vehicle':8} {'items':>5} {'wps':>4} {'spd':>4} {'dev m':>6} {'clr cmd':>8} {'clr plan':>8}"
    )
    for vid, row in result["vehicles"].items():
        print(
            f"{vid:8} {row['items']:5d} {row['waypoints']:4d} {row['speed_changes']:4d} "
            f"{row['max_leg_deviation_m']:6.2f} {row['commanded_zone_clearance_m']:8.2f} "
            f"{row['planned_zone_clearance_m']:8.2f}"
        )
    print(
        f"min pairwise distance: planned {result['planned_min_distance_m']:.2f} m, as commanded "
        f"{result['commanded_min_distance_m']:.2f} m (R_safe {result['safety_distance_m']:g} m)"
    )
