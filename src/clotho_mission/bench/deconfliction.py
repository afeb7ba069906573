"""Deconfliction benchmark: time, delay and conflicts for the paper's Test case 3, the 10-aircraft
case (missions/paper_case4_10uav.yaml) and a seeded synthetic fleet of 30 aircraft around three
zones; plus the solver comparison (L1 MILP with HiGHS or SCIP vs the paper's MIQP with SCIP) on
the paper cases.

Every result is checked densely (timing.verify_fleet) before it is reported.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from clotho_mission.bench import BenchOptions, BenchTable, register
from clotho_mission.errors import ClothoError
from clotho_mission.geometry.limits import TurnLimits, turn_limits
from clotho_mission.geometry.path import Path
from clotho_mission.planning import PlannerConfig, plan_path
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.scenario.model import (
    AccelLimits,
    Aircraft,
    DeconflictionSettings,
    Pose,
    SpeedLimits,
    Zone,
)
from clotho_mission.timing import (
    TimingConfig,
    TimingVehicle,
    VerifyVehicle,
    deconflict,
    verify_fleet,
)

MISSIONS = FsPath(__file__).resolve().parents[3] / "missions"


@dataclass(frozen=True)
class FleetCase:
    name: str
    ids: tuple[str, ...]
    starts: tuple[Pose, ...]
    goals: tuple[Pose, ...]
    altitudes: tuple[float, ...]
    aircraft: tuple[Aircraft, ...]
    zones: tuple[Zone, ...]
    planner: PlannerConfig
    settings: DeconflictionSettings


def scenario_case(file: str) -> FleetCase:
    sc = load_scenario(MISSIONS / file)
    p = sc.planner
    return FleetCase(
        file.removesuffix(".yaml"),
        tuple(v.id for v in sc.vehicles),
        tuple(v.start for v in sc.vehicles),
        tuple(v.goal for v in sc.vehicles),
        tuple(v.altitude_m for v in sc.vehicles),
        tuple(v.aircraft for v in sc.vehicles),
        sc.zones,
        PlannerConfig(p.grid_points, p.directions, p.margin_m, p.corner_routes),
        sc.deconfliction,
    )


def synthetic_case(n: int = 30, seed: int = 7) -> FleetCase:
    """``n`` aircraft crossing a 4 km square with three zones: starts on the west and south
    edges, goals on the opposite edges, headings roughly towards the goal (seeded)."""
    rng = np.random.default_rng(seed)
    zones = (
        Zone("Z1", ((1000.0, 1000.0), (1600.0, 1000.0), (1600.0, 1600.0), (1000.0, 1600.0))),
        Zone("Z2", ((2400.0, 2200.0), (3000.0, 2200.0), (3000.0, 2800.0), (2400.0, 2800.0))),
        Zone("Z3", ((1200.0, 2700.0), (1700.0, 2700.0), (1700.0, 3300.0), (1200.0, 3300.0))),
    )
    limits = turn_limits(speed_ms=25.0, bank_rate_max_deg_s=10.0, min_turn_radius_m=260.0)
    aircraft = Aircraft(
        limits.kappa_max,
        limits.sigma_max,
        260.0,
        math.degrees(math.atan(25.0**2 / (260.0 * 9.80665))),
        10.0,
        SpeedLimits(5.0, 25.0, 18.0),
        AccelLimits(-10.0, 10.0),
    )
    starts, goals = [], []
    slots = rng.permutation(np.linspace(200.0, 3800.0, n))
    for k in range(n):
        along = float(slots[k])
        if k % 2 == 0:  # west -> east
            a, b = (0.0, along), (4000.0, float(rng.uniform(200.0, 3800.0)))
        else:  # south -> north
            a, b = (along, 0.0), (float(rng.uniform(200.0, 3800.0)), 4000.0)
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        starts.append(Pose(a[0], a[1], heading + float(rng.uniform(-0.3, 0.3))))
        goals.append(Pose(b[0], b[1], heading + float(rng.uniform(-0.3, 0.3))))
    ids = tuple(f"s{k + 1:02d}" for k in range(n))
    return FleetCase(
        f"synthetic_{n}",
        ids,
        tuple(starts),
        tuple(goals),
        (100.0,) * n,
        (aircraft,) * n,
        zones,
        PlannerConfig(),
        DeconflictionSettings(safety_distance_m=20.0, priority=ids, time_limit_s=10.0),
    )


def plan_paths(case: FleetCase) -> tuple[dict[str, Path], float]:
    started = time.perf_counter()
    paths = {}
    for vid, a, b, ac in zip(case.ids, case.starts, case.goals, case.aircraft, strict=True):
        limits = TurnLimits(ac.kappa_max_per_m, ac.sigma_max_per_m2)
        paths[vid] = plan_path(a, b, case.zones, limits, case.planner).path
    return paths, time.perf_counter() - started


def run_case(
    case: FleetCase,
    paths: dict[str, Path],
    plan_s: float,
    config: TimingConfig | None = None,
    label: str = "",
) -> dict[str, Any]:
    vehicles = [
        TimingVehicle(vid, paths[vid], alt, ac.speed, ac.accel)
        for vid, alt, ac in zip(case.ids, case.altitudes, case.aircraft, strict=True)
    ]
    cfg = config or TimingConfig()
    row: dict[str, Any] = {
        "case": case.name,
        "solver": label or f"{cfg.objective}/{cfg.solver}",
        "aircraft": len(vehicles),
        "plan_s": round(plan_s, 2),
    }
    started = time.perf_counter()
    try:
        fleet = deconflict(vehicles, case.settings, config=cfg)
    except ClothoError as exc:
        row.update(
            deconflict_s=round(time.perf_counter() - started, 2), ok=False, error=str(exc)[:300]
        )
        return row
    elapsed = time.perf_counter() - started
    report = verify_fleet(
        [
            VerifyVehicle(v.id, paths[v.id], v.trajectory, v.altitude_m, ac)
            for v, ac in zip(fleet.vehicles, case.aircraft, strict=True)
        ],
        case.zones,
        case.settings.safety_distance_m,
    )
    solve = [v.solve_time_s for v in fleet.vehicles]
    row.update(
        deconflict_s=round(elapsed, 2),
        total_s=round(plan_s + elapsed, 2),
        max_solve_s=round(max(solve), 2),
        solve_s={v.id: round(v.solve_time_s, 3) for v in fleet.vehicles},
        conflicts=sum(len(v.conflicts) for v in fleet.vehicles),
        binaries=sum(v.binaries for v in fleet.vehicles),
        total_delay_s=round(sum(abs(v.delay_s) for v in fleet.vehicles), 2),
        max_delay_s=round(max(abs(v.delay_s) for v in fleet.vehicles), 2),
        spread_s=round(fleet.arrival_spread_s, 2),
        arrivals_s={v.id: round(v.arrival_s, 2) for v in fleet.vehicles},
        min_sep_m=round(report.min_separation_m, 2),
        verified=report.ok,
        strategy=fleet.strategy,
        statuses=sorted({v.status for v in fleet.vehicles}),
        ok=report.ok,
    )
    return row


@register(
    "deconfliction",
    "time, delay and conflicts of the fleet deconfliction (case 3, 10 and 30 aircraft)",
)
def run(options: BenchOptions) -> list[BenchTable]:
    cases = [scenario_case("paper_case3.yaml"), scenario_case("paper_case4_10uav.yaml")]
    if not options.quick:
        cases.append(synthetic_case(30))
    rows = []
    planned = {}
    for case in cases:
        paths, plan_s = plan_paths(case)
        planned[case.name] = (case, paths, plan_s)
        best: dict[str, Any] | None = None
        for _ in range(max(1, options.repeat if case.name != "synthetic_30" else 1)):
            row = run_case(case, paths, plan_s)
            if best is None or row.get("deconflict_s", math.inf) < best.get(
                "deconflict_s", math.inf
            ):
                best = row
        assert best is not None
        rows.append(best)
        options.report(f"deconfliction {case.name}: {best.get('deconflict_s')} s")
    columns = (
        "case",
        "aircraft",
        "plan_s",
        "deconflict_s",
        "total_s",
        "max_solve_s",
        "conflicts",
        "binaries",
        "total_delay_s",
        "spread_s",
        "min_sep_m",
        "verified",
        "strategy",
    )
    tables = [
        BenchTable(
            "Deconfliction",
            columns,
            rows,
            notes=[
                "plan_s: paths for every aircraft (planning.plan_path); deconflict_s: timing.deconflict "
                "including conflict detection and the dense check; min_sep_m from timing.verify_fleet",
                "total_delay_s: sum over aircraft of |planned - reference arrival|; spread_s: last minus "
                "first arrival",
            ],
        )
    ]
    if not options.quick:
        solver_rows = []
        for name in ("paper_case3", "paper_case4_10uav"):
            case, paths, plan_s = planned[name]
            for cfg in (
                TimingConfig(objective="l1", solver="highs"),
                TimingConfig(objective="l1", solver="highs", enumerate_binaries=3),
                TimingConfig(objective="l1", solver="scip"),
                TimingConfig(objective="quadratic", solver="scip"),
            ):
                limited = replace(case, settings=replace(case.settings, time_limit_s=20.0))
                label = "l1/highs, LPs for <= 3 binaries" if cfg.enumerate_binaries else ""
                solver_rows.append(run_case(limited, paths, plan_s, cfg, label))
                options.report(f"solver {name} {cfg.objective}/{cfg.solver} done")
        tables.append(
            BenchTable(
                "Deconfliction solvers",
                (
                    "case",
                    "solver",
                    "deconflict_s",
                    "max_solve_s",
                    "total_delay_s",
                    "spread_s",
                    "min_sep_m",
                    "statuses",
                    "ok",
                ),
                solver_rows,
                notes=[
                    "per-aircraft time limit 20 s; 'feasible (time limit)' means the "
                    "solver stopped at the limit with a separated but unproven plan"
                ],
            )
        )
    return tables
