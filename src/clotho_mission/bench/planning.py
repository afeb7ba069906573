"""Planning benchmark: the paper's sensitivity grid T1..T12 (Table 2) on Test cases 1 and 2.

The inputs are the paper's Tables 1 and 3 (built here, in the ENU frame): A = (0, 0) with
psi_A = pi/4, B = (2000, 2000) with psi_B = pi/8, R_min = 260 m; the aircraft flies 25 m/s with a
10 deg/s roll rate (the paper does not state them; they set only the clothoid sharpness). Test case 2
adds the obstacle (600, 600), (1200, 600), (1200, 1600), (600, 1600).

Reference lengths: 2831.10 m is the Dubins lower bound of case 1 (same endpoints, 260 m; OMPL's
DubinsStateSpace agrees); 2954.1 m is the shortest straight-line path around the obstacle
(A -> (1200, 600) -> B), a lower bound for any path of case 2. The paper reports, relative to
T1: case 1 T5 and T9 4.19 % shorter; case 2 T5 13 %, T9 15 % shorter.

Each configuration runs with the paper's route set, + corner routes, + tangent routes, + the
refinement (ROUTE_SETS; --quick: the last only); the timing is the best of ``repeat`` runs, by stage.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Any

from clotho_mission.bench import BenchOptions, BenchTable, register
from clotho_mission.geometry.limits import TurnLimits, turn_limits
from clotho_mission.planning import PlannerConfig, plan_path
from clotho_mission.report.path_plot import plot_paths
from clotho_mission.scenario.model import Pose, Zone

#: the paper's Table 2: configuration -> (m grid points, n directions)
CONFIGS: dict[str, tuple[int, int]] = {
    f"T{i + 1}": (m, n)
    for i, (m, n) in enumerate((m, n) for m in (8, 16, 32) for n in (2, 4, 6, 12))
}
#: the paper's findings: (case, configuration) -> % shorter than T1
PAPER_GAIN_PCT = {(1, "T5"): 4.19, (1, "T9"): 4.19, (2, "T5"): 13.0, (2, "T9"): 15.0}
STAGE_COLUMNS = ("bound", "turns", "crossings", "clearance", "tangents", "graph", "search", "refine")
#: the route sets compared: the paper's, + corner routes, + tangent routes, + the refinement
ROUTE_SETS: dict[str, dict[str, bool]] = {
    "paper": {"corner_routes": False, "tangent_routes": False, "refine": False},
    "corner": {"corner_routes": True, "tangent_routes": False, "refine": False},
    "tangent": {"corner_routes": True, "tangent_routes": True, "refine": False},
    "tangent+refine": {"corner_routes": True, "tangent_routes": True, "refine": True},
}
BEST_ROUTE_SET = "tangent+refine"


@dataclass(frozen=True)
class Case:
    number: int
    start: Pose
    goal: Pose
    zones: tuple[Zone, ...]
    bound_m: float
    bound_name: str


def paper_cases() -> list[Case]:
    start = Pose(0.0, 0.0, math.pi / 4)
    goal = Pose(2000.0, 2000.0, math.pi / 8)
    obstacle = Zone("P1", ((600.0, 600.0), (1200.0, 600.0), (1200.0, 1600.0), (600.0, 1600.0)))
    return [
        Case(1, start, goal, (), 2831.10, "Dubins lower bound"),
        Case(2, start, goal, (obstacle,), 2954.1, "straight-line path around the obstacle"),
    ]


def paper_limits() -> TurnLimits:
    return turn_limits(speed_ms=25.0, bank_rate_max_deg_s=10.0, min_turn_radius_m=260.0)


#: configurations drawn in the figures (the paper's Figs 3 and 5 show T1, T5, T9)
FIGURE_CONFIGS = ("T1", "T5", "T9", "T12")


def _run(
    case: Case, limits: TurnLimits, cfg: PlannerConfig, repeat: int
) -> tuple[dict[str, Any], Any]:
    best: tuple[float, Any] | None = None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        planned = plan_path(case.start, case.goal, case.zones, limits, cfg)
        total = time.perf_counter() - t0
        if best is None or total < best[0]:
            best = (total, planned)
    assert best is not None
    total, planned = best
    stages = planned.stage_times_s
    row: dict[str, Any] = {
        "length_m": round(planned.path.length_m, 2),
        "refine_gain_m": round(planned.refinement_gain_m, 2),
        "ratio": round(planned.path.length_m / case.bound_m, 4),
        "routes": planned.routes,
        "full_nodes": 2 + 2 * planned.full_turns,
        "nodes": planned.graph_nodes,
        "edges": planned.graph_edges,
        "time_s": round(total, 4),
    }
    for name in STAGE_COLUMNS:
        row[f"t_{name}_s"] = round(stages.get(name, 0.0), 4)
    row["stages_s"] = {k: round(v, 5) for k, v in stages.items()}
    return row, planned


@register("planning", "paper sensitivity grid T1..T12 on Test cases 1 and 2")
def run(options: BenchOptions) -> list[BenchTable]:
    limits = paper_limits()
    names = ["T1", "T5", "T9", "T12"] if options.quick else list(CONFIGS)
    variants = (BEST_ROUTE_SET,) if options.quick else tuple(ROUTE_SETS)
    tables = []
    summary_rows = []
    for case in paper_cases():
        rows: list[dict[str, Any]] = []
        t1_length: dict[str, float] = {}
        drawn: list[tuple[str, Any, Any]] = []
        for corner in variants:
            for name in names:
                m, n = CONFIGS[name]
                cfg = PlannerConfig(grid_points=m, directions=n, **ROUTE_SETS[corner])
                row: dict[str, Any] = {"config": name, "m": m, "n": n, "route_set": corner}
                result, planned = _run(case, limits, cfg, options.repeat)
                row.update(result)
                if corner == BEST_ROUTE_SET and name in FIGURE_CONFIGS:
                    drawn.append((f"{name} (m={m}, n={n})", planned.path, planned.routes_used))
                if name == "T1":
                    t1_length[corner] = row["length_m"]
                row["gain_vs_t1_pct"] = round(
                    100.0 * (1.0 - row["length_m"] / t1_length[corner]), 2
                )
                paper = PAPER_GAIN_PCT.get((case.number, name))
                row["paper_gain_vs_t1_pct"] = paper
                rows.append(row)
                options.report(f"case {case.number} {name} {corner}: {row['length_m']} m")
        if options.plots_dir is not None:
            target = os.path.join(options.plots_dir, f"planning_case{case.number}.png")
            plot_paths(target, drawn, case.zones, f"Test case {case.number}: optimum paths")
            options.report(f"wrote {target}")
        best = min(rows, key=lambda r: r["length_m"])
        summary_rows.append(
            {
                "case": case.number,
                "best_config": best["config"],
                "route_set": best["route_set"],
                "best_length_m": best["length_m"],
                "bound_m": case.bound_m,
                "bound": case.bound_name,
                "ratio": best["ratio"],
            }
        )
        tables.append(
            BenchTable(
                title=f"Planning, test case {case.number} (ratio to the {case.bound_name}, "
                f"{case.bound_m} m)",
                columns=(
                    "config",
                    "m",
                    "n",
                    "route_set",
                    "length_m",
                    "refine_gain_m",
                    "ratio",
                    "gain_vs_t1_pct",
                    "paper_gain_vs_t1_pct",
                    "routes",
                    "full_nodes",
                    "nodes",
                    "edges",
                    "time_s",
                    *(f"t_{s}_s" for s in STAGE_COLUMNS),
                ),
                rows=rows,
                labels={
                    "route_set": "routes",
                    "refine_gain_m": "refined m",
                    "gain_vs_t1_pct": "vs T1 %",
                    "paper_gain_vs_t1_pct": "paper %",
                    "length_m": "length m",
                    "full_nodes": "nodes (full)",
                    "nodes": "searched",
                    "edges": "edges",
                    "time_s": "time s",
                    **{f"t_{s}_s": s for s in STAGE_COLUMNS},
                },
                notes=[
                    "gain_vs_t1_pct: how much shorter than T1 with the same route set",
                    "nodes (full): T_in/T_out nodes of the whole graph (2 per turn, plus A, B); "
                    "searched / edges: the graph actually searched after the exact bound pruning",
                    "time_s: best of the repeats, wall clock, one aircraft; t_bound_s is the coarse "
                    "graph whose path bounds (prunes) the search of large graphs",
                ],
            )
        )
    tables.append(
        BenchTable(
            title="Planning, best paths",
            columns=("case", "best_config", "route_set", "best_length_m", "bound_m", "ratio"),
            rows=summary_rows,
        )
    )
    return tables
