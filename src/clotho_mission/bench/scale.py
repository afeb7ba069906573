"""Scale benchmark: the whole ``plan`` pipeline on seeded corridor fleets of 100, 300, 1000 aircraft.

For each size N: a corridor fleet (:func:`clotho_mission.synthetic.corridors.corridor_fleet`,
seed 1), the pipeline (planning, deconfliction, placement + missions, verification of every
phase) and writing its files (fleet_plan.json, one .plan and .waypoints per aircraft,
fleet.geojson) into a temporary directory. Reported per N: wall time and CPU time per stage
(``PlanRun.stage_cpu_s``; on a shared machine wall time also counts other people's work: CPU time
is what an idle machine would take for the serial stages), peak resident memory, the closest pair, the total delay
and how many pairs the spatial index coupled. Then, per stage, the exponent b of a least-squares
fit time ~ a N^b over the sizes run.

Sizes run in increasing order in one process, so the peak memory of a size includes what the
smaller ones left behind (at most their own peak).
"""

from __future__ import annotations

import math
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from clotho_mission.bench import BenchOptions, BenchTable, register
from clotho_mission.formats.fleet_plan import write_fleet_plan
from clotho_mission.formats.outputs import write_outputs
from clotho_mission.pipeline import cpu_s, run_pipeline
from clotho_mission.synthetic.corridors import corridor_fleet

SIZES = (100, 300, 1000)
QUICK_SIZES = (12,)
SEED = 1
STAGES = ("planning", "deconfliction", "missions", "verification", "write")


def _peak_mib() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # Linux reports KiB, macOS bytes
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def run_size(n: int, seed: int = SEED, report: Any = None) -> dict[str, Any]:
    """One size: the pipeline and the files, timed; the row of the table."""
    scenario = corridor_fleet(n, seed=seed)
    cpu0, wall0 = cpu_s(), time.perf_counter()

    def progress(stage: str, done: int, total: int, message: str) -> None:
        if report is not None and total and done in (total // 2, total):
            report(f"scale {n}: {stage} {done}/{total}")

    run = run_pipeline(scenario, progress)
    stages = dict(run.stage_times_s)
    stage_cpu = dict(run.stage_cpu_s)
    started, cpu_started = time.perf_counter(), cpu_s()
    with tempfile.TemporaryDirectory(prefix="clotho-scale-") as out:
        write_fleet_plan(Path(out) / "fleet_plan.json", run.plan)
        files = 1
        if run.ok:
            files += len(write_outputs(out, run.plan, source="scale bench"))
        size_mib = sum(p.stat().st_size for p in Path(out).iterdir()) / 2**20
    stages["write"] = time.perf_counter() - started
    stage_cpu["write"] = cpu_s() - cpu_started
    wall = time.perf_counter() - wall0
    cpu = cpu_s() - cpu0
    timing = run.timing
    whole = [w.min_m for w in run.whole_flight]
    conflicts = sum(len(v.conflicts) for v in timing.vehicles)
    return {
        "aircraft": n,
        "zones": len(scenario.zones),
        **{f"{s}_s": round(stages.get(s, 0.0), 2) for s in STAGES},
        **{f"{s}_cpu_s": round(stage_cpu.get(s, 0.0), 2) for s in STAGES},
        "total_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "peak_mib": round(_peak_mib(), 1),
        "min_sep_m": _finite(round(run.verification.min_separation_m, 2)),
        "whole_flight_min_m": _finite(round(min(whole), 2)) if whole else None,
        "total_delay_s": round(sum(abs(v.delay_s) for v in timing.vehicles), 2),
        "max_delay_s": round(max(abs(v.delay_s) for v in timing.vehicles), 2),
        "conflicts": conflicts,
        "binaries": sum(v.binaries for v in timing.vehicles),
        "pairs_listed": len(run.verification.pairs),
        "files": files,
        "files_mib": round(size_mib, 1),
        "verified": run.ok,
        "violations": len(run.plan.verification),
        "placement_notes": len(run.placement_notes),
    }


def growth_exponents(rows: list[dict[str, Any]]) -> dict[str, float | None]:
    """Per stage, b of the least-squares fit log t = log a + b log N (None with < 2 sizes)."""
    out: dict[str, float | None] = {}
    sizes = np.array([r["aircraft"] for r in rows], dtype=float)
    keys = [f"{s}_s" for s in STAGES] + [f"{s}_cpu_s" for s in STAGES] + ["total_s", "cpu_s"]
    for key in keys:
        if not all(key in r for r in rows):
            continue
        t = np.array([max(r[key], 1e-3) for r in rows], dtype=float)
        if len(rows) < 2 or len(set(sizes.tolist())) < 2:
            out[key] = None
            continue
        b, _ = np.polyfit(np.log(sizes), np.log(t), 1)
        out[key] = round(float(b), 2)
    return out


@register("scale", "the whole plan pipeline on seeded corridor fleets of 100, 300, 1000 aircraft")
def run(options: BenchOptions) -> list[BenchTable]:
    default = QUICK_SIZES if options.quick else SIZES
    sizes = tuple(sorted(options.sizes)) if options.sizes else default
    rows = []
    for n in sizes:
        row = run_size(n, report=options.report)
        rows.append(row)
        options.report(
            f"scale {n}: {row['total_s']} s wall, {row['cpu_s']} s CPU, {row['peak_mib']} MiB"
        )
    growth = growth_exponents(rows)
    columns = (
        "aircraft",
        *(f"{s}_s" for s in STAGES),
        "total_s",
        *(f"{s}_cpu_s" for s in STAGES),
        "cpu_s",
        "peak_mib",
        "min_sep_m",
        "whole_flight_min_m",
        "total_delay_s",
        "conflicts",
        "verified",
    )
    labels = {
        "planning_s": "plan s",
        "deconfliction_s": "deconf s",
        "missions_s": "place+missions s",
        "verification_s": "verify s",
        "write_s": "write s",
        "total_s": "wall s",
        "planning_cpu_s": "plan CPU s",
        "deconfliction_cpu_s": "deconf CPU s",
        "missions_cpu_s": "place+missions CPU s",
        "verification_cpu_s": "verify CPU s",
        "write_cpu_s": "write CPU s",
        "cpu_s": "CPU s",
        "peak_mib": "peak MiB",
        "min_sep_m": "min sep m",
        "whole_flight_min_m": "whole-flight m",
        "total_delay_s": "delay s",
    }
    growth_rows = [
        {"stage": key.removesuffix("_s"), "exponent": b, "seconds": [r[key] for r in rows]}
        for key, b in growth.items()
    ]
    return [
        BenchTable(
            "Scale: the plan pipeline on corridor fleets",
            columns,
            rows,
            notes=[
                f"seeded corridor fleets (synthetic.corridors, seed {SEED}); wall s per stage; "
                "CPU s: user + system of this process and its children over the whole run; "
                "per stage likewise (the planning pool's workers included): on a loaded machine "
                "the CPU columns, not the wall ones, are what an idle machine would take for "
                "the serial stages",
                "min sep: the dense route check's closest pair (3-D); whole-flight: the closest "
                "non-advisory approach over every phase (planned and commanded)",
                "peak MiB: the process's peak resident set so far (sizes run smallest first)",
            ],
            labels=labels,
        ),
        BenchTable(
            "Scale: growth with N (time ~ N^exponent, least squares over the sizes; *_cpu: of the "
            "stage's CPU seconds)",
            ("stage", "exponent", "seconds"),
            growth_rows,
        ),
    ]


def _finite(x: float) -> float | None:
    return None if not math.isfinite(x) else x
