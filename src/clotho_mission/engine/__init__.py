"""Where the robustness runs are flown: local processes by default, a Dask cluster when asked.

The work is cut into tasks of consecutive seeds (:func:`tasks`); a task is the pure
:func:`clotho_mission.robustness.flight.simulate` of its seeds, so any engine gives the same
numbers for the same seeds (each run's draws depend on its seed alone), and the results are
joined in seed order whatever order the tasks finish in.

- ``local``: a :class:`concurrent.futures.ProcessPoolExecutor` of ``workers`` processes (the
  machine's cores by default); one worker flies the tasks in this process.
- ``dask``: `Dask distributed <https://distributed.dask.org>`_ on an existing scheduler
  (``address="tcp://host:8786"``; every worker needs clotho-mission installed), or, without an
  address, on a local cluster of ``workers`` single-threaded worker processes (what CI runs).
  The fleet model is scattered to every worker once; tasks are submitted as they are.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from clotho_mission.errors import ClothoError
from clotho_mission.formats.fleet_plan import FleetPlan
from clotho_mission.robustness.fleet import FleetModel, compile_fleet
from clotho_mission.robustness.flight import RunResults, simulate
from clotho_mission.robustness.model import ErrorModel
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.fleet_flight import FlightSpec, KeepTime

ENGINES = ("local", "dask")
#: elements (runs x vehicles) per task: large enough that numpy's per-call cost is amortised
#: (measured on paper case 3: 900 elements 103 runs/cpu-s, 3600 162, 9000 190-220)
ELEMENTS_PER_TASK = 12000
#: ArduPlane SITL's plane.parm tuning (as the closed-loop tests fly)
SITL_TUNING: dict[str, Any] = dict(
    l1_period_s=15.0, roll_limit_deg=65.0, wp_radius_m=50.0, loiter_radius_m=80.0
)


class EngineError(ClothoError):
    """The engine asked for cannot run (not installed, no scheduler at the address)."""


def fleet_model(plan: FleetPlan, file: str = "fleet plan") -> FleetModel:
    """The robustness model of a fleet plan read from ``fleet_plan.json``: its missions, paths
    and schedules; the airframe flies the plan's airspeed range with SITL's tuning."""
    from clotho_mission.errors import FormatError

    specs = []
    for k, v in enumerate(plan.vehicles):
        if v.mission is None or v.trajectory is None:
            raise FormatError.single(
                file, f"vehicles[{k}]", "expected a trajectory and a mission (plan it with `plan`)"
            )
        specs.append(FlightSpec.of(v))
    lo, hi = specs[0].tas_min_ms, specs[0].tas_max_ms
    airframe = Airframe(airspeed_min_ms=lo, airspeed_max_ms=hi, **SITL_TUNING)
    return compile_fleet(
        specs, plan.frame, airframe, plan.deconfliction.safety_distance_m, plan.origin.alt_m
    )


@dataclass(frozen=True)
class Task:
    """Fly ``seeds`` (consecutive) of one study."""

    seeds: tuple[int, int]  # [first, stop)
    em: ErrorModel
    keep: KeepTime | None


def tasks(
    first_seed: int, runs: int, vehicles: int, em: ErrorModel, keep: KeepTime | None,
    workers: int, chunk: int | None = None,
) -> list[Task]:  # fmt: skip
    """Seeds ``first_seed .. first_seed + runs - 1`` cut into tasks: ``chunk`` runs each, by
    default ~ELEMENTS_PER_TASK elements, and with several workers at least two tasks each."""
    if runs < 1:
        raise ValueError("runs must be >= 1")
    if chunk is None:
        share = runs if workers <= 1 else math.ceil(runs / (2 * workers))
        chunk = max(1, min(ELEMENTS_PER_TASK // vehicles, share))
    return [
        Task((a, min(a + chunk, first_seed + runs)), em, keep)
        for a in range(first_seed, first_seed + runs, chunk)
    ]


def run_task(fm: FleetModel, task: Task) -> RunResults:
    """One task, anywhere (a pure function of its arguments)."""
    return simulate(fm, task.em, np.arange(*task.seeds), task.keep)


def _local(fm: FleetModel, work: Sequence[Task], workers: int, done: Callable[[int], None]) -> list[RunResults]:  # noqa: E501
    if workers <= 1:
        out = []
        for t in work:
            out.append(run_task(fm, t))
            done(t.seeds[1] - t.seeds[0])
        return out
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_task, fm, t) for t in work]
        results = []
        for t, f in zip(work, futures, strict=True):
            results.append(f.result())
            done(t.seeds[1] - t.seeds[0])
        return results


def _dask(
    fm: FleetModel, work: Sequence[Task], workers: int, address: str | None,
    done: Callable[[int], None],
) -> list[RunResults]:  # fmt: skip
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - dask is a dev extra
        raise EngineError("--engine dask needs `pip install 'dask[distributed]'`") from exc
    cluster: Any = None
    try:
        if address:
            client = Client(address, timeout="10s")
        else:
            cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            client = Client(cluster)
    except OSError as exc:
        raise EngineError(f"no Dask scheduler at {address}: {exc}") from exc
    try:
        shared = client.scatter(fm, broadcast=True)
        futures = [client.submit(run_task, shared, t, pure=False) for t in work]
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[RunResults | None] = [None] * len(futures)
        for f in as_completed(futures):
            i = index[f.key]
            results[i] = f.result()
            done(work[i].seeds[1] - work[i].seeds[0])
        return [r for r in results if r is not None]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_study(
    fm: FleetModel,
    em: ErrorModel,
    keep: KeepTime | None,
    runs: int,
    *,
    first_seed: int = 0,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> RunResults:
    """Fly ``runs`` runs (seeds ``first_seed`` onwards) on ``engine``; results in seed order."""
    if engine not in ENGINES:
        raise EngineError(f"unknown engine {engine!r}: expected one of {', '.join(ENGINES)}")
    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    work = tasks(first_seed, runs, fm.vehicles, em, keep, n_workers, chunk)
    done = progress or (lambda n: None)
    if engine == "local":
        parts = _local(fm, work, n_workers, done)
    else:
        parts = _dask(fm, work, n_workers, address, done)
    return RunResults.concatenate(parts)
