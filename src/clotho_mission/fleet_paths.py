"""The pipeline's first stage, importable on its own: every aircraft's path, planned in parallel.

It imports only what planning needs (numpy, scipy's special functions and sparse graphs, shapely,
the planning package), not the timing, mission and safety stages (OR-Tools, k-d trees, MAVLink,
...), so that a command can start the planning processes first and import the rest while they
plan (:class:`PendingPaths`; the ``plan`` command does: about a second of imports then costs no
wall time). :mod:`clotho_mission.pipeline` re-exports these names.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from types import TracebackType
from typing import Any

from clotho_mission.errors import PlanningError
from clotho_mission.geometry.limits import TurnLimits
from clotho_mission.geometry.wind import WindEN, ground_turn_limits, route_winds, strongest
from clotho_mission.planning import PlannedPath, PlannerConfig, plan_path
from clotho_mission.scenario.model import Scenario

#: plan_paths's job: (vehicle id, start Pose, goal Pose, turn limits)
PathJob = tuple[str, Any, Any, TurnLimits]


def planner_config(scenario: Scenario) -> PlannerConfig:
    return PlannerConfig.from_settings(scenario.planner)


def default_workers(jobs: int) -> int:
    """One planning process per core this process may run on, never more than the jobs."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        cores = os.cpu_count() or 1
    return max(1, min(jobs, cores))


def fleet_winds(scenario: Scenario) -> dict[str, tuple[WindEN, ...]]:
    """Each vehicle's wind along its route (its altitude's bands), by vehicle id."""
    layers = scenario.deconfliction.altitude_layers_m
    return {v.id: route_winds(scenario.wind, v.altitude_m, layers) for v in scenario.vehicles}


def fleet_jobs(scenario: Scenario) -> list[PathJob]:
    """The planning job of every vehicle of ``scenario``, in its order."""
    winds = fleet_winds(scenario)
    jobs = []
    for v in scenario.vehicles:
        ac = v.aircraft
        # in a wind the turns must be flyable at the worst ground speed (geometry.wind)
        limits = ground_turn_limits(
            ac.kappa_max_per_m, ac.sigma_max_per_m2, ac.speed.max_ms, strongest(winds[v.id])
        )
        jobs.append((v.id, v.start, v.goal, limits))
    return jobs


def plan_fleet_paths(
    scenario: Scenario,
    workers: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, PlannedPath]:
    """The shortest flyable path of every vehicle of ``scenario``, by vehicle id (in the
    scenario's order), planned by :func:`plan_paths` with ``workers`` processes."""
    return start_fleet_paths(scenario, workers).result(progress)


def start_fleet_paths(scenario: Scenario, workers: int | None = None) -> PendingPaths:
    """:func:`plan_fleet_paths`, started: the planning processes run while the caller goes on;
    :meth:`PendingPaths.result` waits for the paths."""
    return PendingPaths(fleet_jobs(scenario), scenario.zones, planner_config(scenario), workers)


def plan_paths(
    jobs: Sequence[PathJob],
    zones: Sequence[Any],
    config: PlannerConfig,
    workers: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, PlannedPath]:
    """Plan independent aircraft in parallel: ``planning.plan_path`` for each job, among the same
    ``zones`` with the same ``config``, in a pool of ``workers`` processes (None: one per core,
    :func:`default_workers`; 1: serially in this process). Each aircraft's planning is a pure
    function of its job, so the paths are identical whatever ``workers`` is (the tests check it);
    only ``stage_times_s`` differ. Returns the paths by vehicle id in the order of ``jobs``;
    ``progress(done, total, vehicle_id)`` is called as each finishes. A PlanningError of any
    aircraft is raised (the first one met in job order among those that failed).
    """
    return PendingPaths(jobs, zones, config, workers).result(progress)


class PendingPaths:
    """:func:`plan_paths` started: with several workers the pool's processes are forked and every
    job submitted at once, and :meth:`result` collects them; serially (one worker or one job) the
    planning runs in :meth:`result`. ``started`` is the ``time.perf_counter()`` of the start.

    The pool forks this process when it runs no other thread (fast: nothing is imported again,
    and the children hold only what was imported so far); with threads running (a progress
    display), it uses a fork server, which is safe but pays the imports once. Use it as a context
    manager, or call :meth:`result` (which shuts the pool down), so no process is left behind.
    """

    def __init__(
        self,
        jobs: Sequence[PathJob],
        zones: Sequence[Any],
        config: PlannerConfig,
        workers: int | None = None,
    ):
        total = len(jobs)
        count = default_workers(total) if workers is None else workers
        if count < 1:
            raise ValueError(f"workers must be at least 1, got {count}")
        self.started = time.perf_counter()
        self._jobs = list(jobs)
        self._zones = zones
        self._config = config
        self._pool: ProcessPoolExecutor | None = None
        self._futures: dict[Future[PlannedPath | PlanningError], str] = {}
        self._parallel = count > 1 and total > 1
        if self._parallel:
            context: Any = multiprocessing.get_context("fork")
            if threading.active_count() > 1:
                context = multiprocessing.get_context("forkserver")
                context.set_forkserver_preload(["clotho_mission.fleet_paths"])
            self._pool = ProcessPoolExecutor(max_workers=min(count, total), mp_context=context)
            self._futures = {
                self._pool.submit(_plan_job, zones, config, job): job[0] for job in self._jobs
            }

    def result(
        self, progress: Callable[[int, int, str], None] | None = None
    ) -> dict[str, PlannedPath]:
        """The paths by vehicle id in the order of the jobs (see :func:`plan_paths`)."""
        total = len(self._jobs)
        results: dict[str, PlannedPath | PlanningError] = {}
        try:
            if not self._parallel:
                for k, job in enumerate(self._jobs):
                    results[job[0]] = _plan_job(self._zones, self._config, job)
                    if progress is not None:
                        progress(k + 1, total, job[0])
            else:
                for done, future in enumerate(as_completed(self._futures), start=1):
                    results[self._futures[future]] = future.result()
                    if progress is not None:
                        progress(done, total, self._futures[future])
        finally:
            self.close()
        out: dict[str, PlannedPath] = {}
        for vid, *_ in self._jobs:
            found = results[vid]
            if isinstance(found, PlanningError):
                raise PlanningError(found.vehicle, found.detail)
            out[vid] = found
        return out

    def close(self) -> None:
        """Stop the pool (jobs not started are cancelled); nothing to do once it is stopped."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> PendingPaths:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


def _plan_job(
    zones: Sequence[Any], config: PlannerConfig, job: PathJob
) -> PlannedPath | PlanningError:
    """One aircraft (run in a pool process): its path, or the PlanningError as a value."""
    vid, start, goal, limits = job
    try:
        return plan_path(start, goal, zones, limits, config, vehicle_id=vid)
    except PlanningError as exc:
        return exc
