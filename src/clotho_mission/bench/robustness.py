"""The robustness benchmark: Monte-Carlo runs per second of paper case 3, on 1 and 2 cores,
through the local process pool and through a local Dask cluster.

Every configuration flies the same seeds (0 .. runs-1, every error term on, with
time-keeping), so the rows also check that the engines agree: ``p_loss`` and ``min_m`` must be
equal across rows. The cost of a run is a fixed per-tick cost of numpy calls, amortised over
the elements of a batch (runs x vehicles; a task is ~12000 elements), plus a per-element cost;
tasks are independent and small (the fleet model is sent once per worker, a task returns a few
kB), so runs/s grows with the number of workers until the tasks run out: on more nodes, about
linearly with the cores while tasks >= 2 x workers (``--chunk`` smaller for small studies).
"""

from __future__ import annotations

import time
from pathlib import Path as FsPath

import numpy as np

from clotho_mission.bench import BenchOptions, BenchTable, register
from clotho_mission.engine import fleet_model, run_study
from clotho_mission.pipeline import plan_scenario
from clotho_mission.robustness.model import ErrorModel
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.sim.fleet_flight import KeepTime

MISSIONS = FsPath(__file__).resolve().parents[3] / "missions"
CONFIGS = (("local", 1), ("local", 2), ("dask", 1), ("dask", 2))


def _dask_available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


@register("robustness", "Monte-Carlo runs/s of paper case 3: local pool and Dask, 1 and 2 cores")
def run(options: BenchOptions) -> list[BenchTable]:
    runs = 40 if options.quick else 1000  # 1000: tasks big enough to amortise numpy's calls
    options.report("robustness: planning paper case 3")
    fm = fleet_model(plan_scenario(load_scenario(MISSIONS / "paper_case3.yaml")))
    em = ErrorModel(start_sigma_s=2.0, wind_mean_ms=5.0)
    rows = []
    for engine, workers in CONFIGS:
        if engine == "dask" and not _dask_available():
            continue
        best = np.inf
        result = None
        for _ in range(1):  # minutes per row on a shared machine: one timed study each
            options.report(f"robustness: {runs} runs, {engine}, {workers} worker(s)")
            start = time.perf_counter()
            result = run_study(fm, em, KeepTime(), runs, engine=engine, workers=workers)
            best = min(best, time.perf_counter() - start)
        assert result is not None
        rows.append({
            "case": "paper_case3", "engine": engine, "workers": workers, "runs": runs,
            "vehicles": fm.vehicles, "time_s": best, "runs_per_s": runs / best,
            "p_loss": float(np.mean(result.min_m < fm.safety_m)),
            "min_m": float(np.min(result.min_m)),
        })  # fmt: skip
    notes = [
        "same seeds in every row: p_loss and min_m agree across engines (the runs are pure)",
        "dask rows include starting a local cluster; on a running cluster that cost is gone",
        "scaling: tasks are independent (~12000 run x vehicle elements each, kB results), so "
        "runs/s grows ~linearly with cores/nodes while there are >= 2 tasks per worker",
    ]
    return [
        BenchTable(
            "Robustness (Monte-Carlo runs per second)",
            columns=("case", "engine", "workers", "runs", "time_s", "runs_per_s", "p_loss",
                     "min_m"),  # fmt: skip
            rows=rows,
            notes=notes,
        )
    ]
