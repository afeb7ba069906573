"""The ``plan`` command's PNG plots, drawn by a helper process while the pipeline goes on.

paths.png needs only the paths, and distances.png, speeds.png and accelerations.png only the
schedules: the pipeline hands them over as soon as they exist (``run_pipeline``'s ``on_paths`` and
``on_timing``), and one forked helper process draws them (importing matplotlib there) while this
process deconflicts, builds the missions and verifies, which leaves a core free on a 2-core
machine. The helper returns each PNG's bytes and this process writes them, so the files are those
the same functions draw in this process, byte for byte (the tests compare both ways).

The helper is forked only while no other thread runs (forking with threads is unsafe: a progress
display runs one); a job that cannot be handed over then is drawn by :meth:`PlanPlots.finish`,
in the helper if a thread-free moment came, else here.
"""

from __future__ import annotations

import multiprocessing
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from clotho_mission.planning import PlannedPath
    from clotho_mission.scenario.model import Scenario
    from clotho_mission.timing import FleetTiming

#: the files in the order the command lists them
NAMES = ("paths", "distances", "speeds", "accelerations")


def _render(name: str, args: tuple[Any, ...]) -> bytes:
    """One PNG's bytes (in the helper, or here)."""
    if name == "paths":
        from clotho_mission.report.path_plot import render_paths_png

        return render_paths_png(*args)
    from clotho_mission.report import timing_plots

    render: Callable[..., bytes] = getattr(timing_plots, f"{name}_png")
    return render(*args)


class PlanPlots:
    """The four plots of one ``plan`` run, into ``out``. ``parallel=False`` draws them all in
    :meth:`finish`, in this process (as the command did before; the tests compare the two)."""

    def __init__(self, out: Path, scenario: Scenario, parallel: bool = True):
        self.out = out
        self.scenario = scenario
        self.parallel = parallel
        self._pool: ProcessPoolExecutor | None = None
        self._jobs: dict[str, tuple[Any, ...]] = {}
        self._futures: dict[str, Future[bytes]] = {}
        self._paths: dict[str, PlannedPath] = {}

    def on_paths(self, paths: dict[str, PlannedPath]) -> None:
        self._paths = paths
        sc = self.scenario
        vehicles = [(v.id, paths[v.id].path, paths[v.id].routes_used) for v in sc.vehicles]
        self._add("paths", (vehicles, sc.zones, sc.name))

    def on_timing(self, timing: FleetTiming) -> None:
        paths = self._paths
        flights = []
        for v in self.scenario.vehicles:
            vt = timing.vehicle(v.id)
            if vt.trajectory:
                flights.append((v.id, paths[v.id].path, vt.trajectory, vt.altitude_m))
        safety = self.scenario.deconfliction.safety_distance_m
        trajectories = {f[0]: f[2] for f in flights}
        self._add("distances", (flights, safety))
        self._add("speeds", (trajectories,))
        self._add("accelerations", (trajectories,))

    def _add(self, name: str, args: tuple[Any, ...]) -> None:
        self._jobs[name] = args
        self._hand_over()

    def _hand_over(self) -> None:
        """Submit every job not handed over yet, if the helper runs or can be forked now."""
        if not self.parallel:
            return
        if self._pool is None:
            if threading.active_count() > 1:
                return
            sys.stdout.flush()
            sys.stderr.flush()
            context = multiprocessing.get_context("fork")
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=context)
        for name, args in self._jobs.items():
            if name not in self._futures:
                self._futures[name] = self._pool.submit(_render, name, args)

    def finish(self) -> list[Path]:
        """Wait for (or draw) every plot, write the PNGs atomically; their paths in NAMES order."""
        from clotho_mission.formats.atomic import write_bytes_atomic

        self._hand_over()
        written = []
        try:
            for name in NAMES:
                if name not in self._jobs:
                    continue
                future = self._futures.get(name)
                data = future.result() if future is not None else _render(name, self._jobs[name])
                target = self.out / f"{name}.png"
                write_bytes_atomic(target, data)
                written.append(target)
        finally:
            self.close()
        return written

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
