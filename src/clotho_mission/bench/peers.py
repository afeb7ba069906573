"""Peer benchmark: the project's planner against OMPL's DubinsStateSpace + BIT* (issue 10).

Inputs: seeded zone-field fleets (:mod:`clotho_mission.synthetic.zone_field`: 8 aircraft crossing
4 rotated rectangular zones, R 200 m, margin 30 m, grid_points 16 / directions 6; fleets
``seed .. seed + fleets - 1``) and the paper's test cases 1 and 2 as missions/paper_case1.yaml and
paper_case2.yaml state them (R 260 m, 25 m/s, 10 deg/s, grid_points 16 / directions 6, no margin).

Per aircraft, both planners get the same start and goal poses, the same turn radius and the same
grown zones. OMPL runs BIT* for ``budget_s`` seconds with ``seed`` (see :mod:`.ompl_peer`); both
answers are checked against the grown zones by the same exact test. Printed: both lengths, their
ratio (ours / OMPL), the obstacle-free Dubins distance (a lower bound of both), both planning
times (ours: one aircraft, one process, wall clock).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import shapely

from clotho_mission.bench import BenchOptions, BenchTable, register
from clotho_mission.bench.ompl_peer import (
    CHECK_STEP_M,
    EXTRA_M,
    enters_zones,
    ompl_available,
    plan_ompl,
)
from clotho_mission.bench.planning import paper_cases, paper_limits
from clotho_mission.geometry.dubins import dubins_distance
from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.pipeline import planner_config
from clotho_mission.planning import PlannerConfig, grown_zones, plan_path
from clotho_mission.synthetic.zone_field import ZoneField, zone_field_scenario

#: the paper cases' references (issue 10): case 1's Dubins bound, case 2's best Dubins path
#: around its obstacle
PAPER_REFERENCE_M = {1: 2831.10, 2: 2971.66}
#: goals of issue 10, stated in the table's notes
GOAL_TOTAL_RATIO = 1.000
GOAL_AIRCRAFT_RATIO = 1.005

COLUMNS = (
    "case",
    "id",
    "length_m",
    "ompl_m",
    "ratio",
    "dubins_m",
    "vs_dubins",
    "time_s",
    "ompl_s",
    "clear",
    "ompl_clear",
)
LABELS = {
    "length_m": "ours m",
    "ompl_m": "OMPL m",
    "ratio": "ours/OMPL",
    "dubins_m": "Dubins m",
    "vs_dubins": "ours/Dubins",
    "time_s": "ours s",
    "ompl_s": "OMPL s",
    "clear": "ours clear",
    "ompl_clear": "OMPL clear",
}


@dataclass(frozen=True)
class Job:
    """One aircraft to plan with both planners."""

    case: str
    vehicle_id: str
    start: Any
    goal: Any
    zones: tuple[Any, ...]
    limits: TurnLimits
    config: PlannerConfig


def _fleet_jobs(seed: int, params: ZoneField) -> list[Job]:
    scenario = zone_field_scenario(seed, params)
    cfg = planner_config(scenario)
    return [
        Job(
            f"seed {seed}",
            v.id,
            v.start,
            v.goal,
            scenario.zones,
            TurnLimits(v.aircraft.kappa_max_per_m, v.aircraft.sigma_max_per_m2),
            cfg,
        )
        for v in scenario.vehicles
    ]


def _paper_jobs() -> list[Job]:
    cfg = PlannerConfig(grid_points=16, directions=6, margin_m=0.0)
    return [
        Job(f"paper case {c.number}", "uav1", c.start, c.goal, c.zones, paper_limits(), cfg)
        for c in paper_cases()
    ]


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or not b:
        return None
    return round(a / b, 5)


def run_job(job: Job, budget_s: float, seed: int, peer: bool) -> dict[str, Any]:
    """Both planners on one aircraft: one row of the table."""
    grown_list = grown_zones(job.zones, job.config.margin_m)
    grown = shapely.union_all(grown_list) if grown_list else None
    radius = job.limits.min_turn_radius_m
    t0 = time.perf_counter()
    ours = plan_path(
        job.start, job.goal, job.zones, job.limits, job.config, vehicle_id=job.vehicle_id
    )
    ours_s = time.perf_counter() - t0
    s, g = job.start, job.goal
    dubins = float(
        dubins_distance(
            s.east_m, s.north_m, s.heading_rad, g.east_m, g.north_m, g.heading_rad, radius
        )
    )
    length = ours.path.length_m
    row: dict[str, Any] = {
        "case": job.case,
        "id": job.vehicle_id,
        "length_m": round(length, 2),
        "dubins_m": round(dubins, 2),
        "vs_dubins": _ratio(length, dubins),
        "time_s": round(ours_s, 3),
        "clear": _yes(not enters_zones(ours.path.sample_spacing(CHECK_STEP_M).xy, grown)),
        "ompl_m": None,
        "ompl_s": None,
        "ompl_clear": None,
        "ompl_exact": None,
        "ratio": None,
        "stages_s": {k: round(v, 4) for k, v in ours.stage_times_s.items()},
    }
    if peer:
        other = plan_ompl(job.start, job.goal, grown, radius, budget_s, seed)
        row.update(
            ompl_m=round(other.length_m, 2),
            ompl_s=round(other.time_s, 3),
            ompl_exact=other.exact,
            ompl_clear=_yes(other.exact and not enters_zones(other.xy, grown)),
            ratio=_ratio(length, other.length_m),
        )
    return row


def total_row(case: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The sums of a group of rows (lengths and times), with the ratios of the sums."""

    def total(key: str) -> float | None:
        values = [r[key] for r in rows]
        return None if any(v is None for v in values) else round(sum(values), 2)

    out: dict[str, Any] = {
        "case": case,
        "id": "total",
        "length_m": total("length_m"),
        "ompl_m": total("ompl_m"),
        "dubins_m": total("dubins_m"),
        "time_s": total("time_s"),
        "ompl_s": total("ompl_s"),
        "clear": _yes(all(r["clear"] == "yes" for r in rows)),
        "ompl_clear": None
        if rows[0]["ompl_clear"] is None
        else _yes(all(r["ompl_clear"] == "yes" for r in rows)),
    }
    out["ratio"] = _ratio(out["length_m"], out["ompl_m"])
    out["vs_dubins"] = _ratio(out["length_m"], out["dubins_m"])
    return out


@register("peers", "the planner against OMPL DubinsStateSpace + BIT* on seeded zone fields")
def run(options: BenchOptions) -> list[BenchTable]:
    peer = ompl_available()
    budget = min(options.budget_s, 1.0) if options.quick else options.budget_s
    fleets = 1 if options.quick else options.fleets
    params = ZoneField(aircraft=2) if options.quick else ZoneField()
    rows: list[dict[str, Any]] = []
    fleet_rows: list[dict[str, Any]] = []
    groups = [_fleet_jobs(options.seed + k, params) for k in range(fleets)]
    for jobs in [*groups, _paper_jobs()]:
        group: list[dict[str, Any]] = []
        for job in jobs:
            row = run_job(job, budget, options.seed, peer)
            options.report(
                f"{job.case} {job.vehicle_id}: ours {row['length_m']} m, OMPL {row['ompl_m']} m"
            )
            group.append(row)
        rows += group
        if jobs[0].case.startswith("paper"):
            for job, row in zip(jobs, group, strict=True):
                ref = PAPER_REFERENCE_M[int(job.case.split()[-1])]
                row["reference_m"], row["vs_reference"] = ref, _ratio(row["length_m"], ref)
        else:
            rows.append(total_row(jobs[0].case, group))
            fleet_rows += group
    notes = []
    if fleet_rows:
        rows.append(total_row(f"{fleets} fleets", fleet_rows))
    if peer:
        ratios = [(r["ratio"], r["case"], r["id"]) for r in fleet_rows]
        worst = max(ratios)
        above = sum(1 for r in ratios if r[0] > GOAL_AIRCRAFT_RATIO)
        notes += [
            f"OMPL DubinsStateSpace (turn radius R) + BIT*, {budget:g} s per aircraft, seed "
            f"{options.seed}; it plans clear of the grown zones grown by {EXTRA_M:g} m more, "
            f"motions checked every {2 * EXTRA_M:g} m",
            f"both paths checked against the grown zones: samples {CHECK_STEP_M / 2:g}-"
            f"{CHECK_STEP_M:g} m apart may not enter them by more than 1 mm (clear)",
            f"goals (issue 10): total ratio <= {GOAL_TOTAL_RATIO:.3f}, no aircraft above "
            f"{GOAL_AIRCRAFT_RATIO}; here {above} of {len(ratios)} aircraft above, the worst "
            f"{worst[0]} ({worst[1]} {worst[2]})",
        ]
    else:
        notes.append("OMPL is not installed (pip install 'clotho-mission[bench]'): no peer columns")
    notes += [
        "Dubins m: the obstacle-free Dubins distance, a lower bound of both paths; a clothoid "
        "turn is a few metres longer than the Dubins arc it replaces",
        "paper case references: case 1 Dubins bound "
        f"{PAPER_REFERENCE_M[1]} m, case 2 best Dubins path around the obstacle "
        f"{PAPER_REFERENCE_M[2]} m",
        *(
            f"{r['case']}: ours / reference = {r['vs_reference']}"
            for r in rows
            if "vs_reference" in r
        ),
        "ours s: plan_path wall time for one aircraft in one process (stages in --json)",
    ]
    return [
        BenchTable(
            title="Peers: the project's planner against OMPL BIT* (DubinsStateSpace)",
            columns=COLUMNS,
            rows=rows,
            notes=notes,
            labels=LABELS,
        )
    ]
