"""The ``plan`` command's PNG plots, drawn by a forked child process while the pipeline goes on.

The child is forked when the command starts, before the planner is imported, and imports
matplotlib while this process imports the planner (on a 2-core machine the second core is
otherwise idle then; forked after the planning, the child's 0.4-0.5 s of importing matplotlib was
on the command's critical path). paths.png needs only the paths, and distances.png, speeds.png
and accelerations.png only the schedules: the pipeline hands them over as soon as they exist
(``run_pipeline``'s ``on_paths`` and ``on_timing``), turned into plain values here (numpy arrays
and strings: report.plot_data), so that the child needs
no module of the planner (unpickling a Path or a Trajectory would import scipy, shapely and
OR-Tools there). The child returns each PNG's bytes and this process writes them, so the files
are those the same functions draw in this process, byte for byte (the tests compare both ways).

The child is a plain ``os.fork`` with two pipes, not a process pool: a pool holds a thread in
this process, and the later stages' helpers (``clotho_mission.forked``) fork only while no other
thread runs, so with a pool they all ran in this process. The child is forked only while no other
thread runs (at the start, nothing else runs); if it cannot be, the plots are drawn by
:meth:`PlanPlots.finish`, here.

A plot the child could not draw (it raised, or the child died) is drawn again here by
:meth:`PlanPlots.finish`, after a warning on stderr that says what the child reported: so an error
in the drawing is raised here as itself, and no file is silently missing.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import struct
import sys
import threading
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from clotho_mission.planning import PlannedPath
    from clotho_mission.scenario.model import Scenario
    from clotho_mission.timing import FleetTiming

#: the files in the order the command lists them
NAMES = ("paths", "distances", "speeds", "accelerations")

#: the pipes' capacity asked for (bytes; Linux), so that handing the schedules over never waits
#: for the child to finish the plot it is drawing (they pickle to ~0.1 MB for 8 aircraft)
_PIPE_BYTES = 1 << 20
_LENGTH = struct.Struct("<Q")

Jobs = dict[str, tuple[Any, ...]]

#: this process's ends of a running child's pipes: closed in any process forked later (another
#: helper), so that the child sees its jobs pipe close when this process closes it
_PARENT_ENDS: set[int] = set()


def _close_parent_ends() -> None:  # pragma: no cover - runs in a forked process
    for fd in _PARENT_ENDS:
        with contextlib.suppress(OSError):
            os.close(fd)
    _PARENT_ENDS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_parent_ends)


def _render(name: str, args: tuple[Any, ...]) -> bytes:
    """One PNG's bytes (in the child, or here), from plain values."""
    from clotho_mission.report.path_plot import render_drawings_png
    from clotho_mission.report.timing_plots import distance_curves_png, profile_png

    renders: dict[str, Callable[..., bytes]] = {
        "paths": render_drawings_png,
        "distances": distance_curves_png,
        "speeds": lambda curves: profile_png(curves, "speed"),
        "accelerations": lambda curves: profile_png(curves, "acceleration"),
    }
    return renders[name](*args)


def _import_drawing() -> None:  # pragma: no cover - runs in the child
    """What the child draws with, imported before any job comes (matplotlib, 0.4-0.5 s)."""
    import clotho_mission.report.path_plot  # noqa: F401
    import clotho_mission.report.timing_plots  # noqa: F401


class PlanPlots:
    """The four plots of one ``plan`` run, into ``out``: with ``parallel`` the child is forked
    now (it imports matplotlib meanwhile); ``parallel=False`` draws them all in :meth:`finish`,
    in this process (the tests compare the two)."""

    def __init__(self, out: Path, parallel: bool = True):
        self.out = out
        self._child: _PlotChild | None = None
        self._jobs: Jobs = {}
        self._paths: dict[str, PlannedPath] = {}
        if parallel and hasattr(os, "fork") and threading.active_count() == 1:
            self._child = _PlotChild()

    @property
    def handed_over(self) -> frozenset[str]:
        """The plots the child has been given (drawn there, unless it fails)."""
        return frozenset() if self._child is None else frozenset(self._child.sent)

    def on_paths(self, scenario: Scenario, paths: dict[str, PlannedPath]) -> None:
        from clotho_mission.report.plot_data import drawings

        self._paths = paths
        vehicles = [(v.id, paths[v.id].path, paths[v.id].routes_used) for v in scenario.vehicles]
        self._add("paths", (*drawings(vehicles, scenario.zones), scenario.name))

    def on_timing(self, scenario: Scenario, timing: FleetTiming) -> None:
        from clotho_mission.report.plot_data import (
            acceleration_curves,
            mutual_distances,
            speed_curves,
        )

        paths = self._paths
        flights = []
        for v in scenario.vehicles:
            vt = timing.vehicle(v.id)
            if vt.trajectory:
                flights.append((v.id, paths[v.id].path, vt.trajectory, vt.altitude_m))
        safety = scenario.deconfliction.safety_distance_m
        trajectories = {f[0]: f[2] for f in flights}
        self._add("distances", (*mutual_distances(flights), safety))
        self._add("speeds", (speed_curves(trajectories),))
        self._add("accelerations", (acceleration_curves(trajectories),))

    def _add(self, name: str, args: tuple[Any, ...]) -> None:
        self._jobs[name] = args
        if name in ("paths", NAMES[-1]):  # the paths, or all three schedules' plots at once
            self._hand_over()

    def _hand_over(self) -> None:
        """Give the child every job it has not got."""
        if self._child is None:
            return
        new = {name: args for name, args in self._jobs.items() if name not in self._child.sent}
        if new:
            self._child.send(new)

    def finish(self) -> list[Path]:
        """Wait for (or draw) every plot, write the PNGs atomically; their paths in NAMES order."""
        from clotho_mission.formats.atomic import write_bytes_atomic

        self._hand_over()
        drawn: dict[str, bytes] = {}
        try:
            if self._child is not None:
                drawn, failures = self._child.collect()
                for line in failures:
                    print(f"warning: plots: {line}; drawing it here", file=sys.stderr)
            written = []
            for name in NAMES:
                if name not in self._jobs:
                    continue
                data = drawn[name] if name in drawn else _render(name, self._jobs[name])
                target = self.out / f"{name}.png"
                write_bytes_atomic(target, data)
                written.append(target)
        finally:
            self.close()
        return written

    def close(self) -> None:
        """Stop the child, if it still runs (an error elsewhere): nothing it drew is written."""
        if self._child is not None:
            self._child.stop()
            self._child = None


class _PlotChild:
    """A forked process that imports what it draws with, draws the jobs sent to it, then, once
    this process closes the jobs pipe, sends back every PNG (or the traceback that stopped one).

    It writes nothing before the jobs pipe is closed, and this process reads nothing before it
    closes it: neither can wait for the other while both wait."""

    def __init__(self) -> None:
        self.sent: set[str] = set()
        job_read, job_write = os.pipe()
        result_read, result_write = os.pipe()
        for fd in (job_write, result_write):
            with contextlib.suppress(AttributeError, OSError):  # not Linux: the default size
                import fcntl

                fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child
            os.close(job_write)
            os.close(result_read)
            _child_main(job_read, result_write)
        os.close(job_read)
        os.close(result_write)
        _PARENT_ENDS.update((job_write, result_read))
        self.pid: int | None = pid
        self._jobs_fd: int | None = job_write
        self._results_fd: int | None = result_read

    def send(self, jobs: Jobs) -> None:
        assert self._jobs_fd is not None, "the jobs pipe is closed"
        data = pickle.dumps(jobs, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            _write_all(self._jobs_fd, _LENGTH.pack(len(data)) + data)
        except OSError:  # the child died: finish() reports it and draws these here
            return
        self.sent |= set(jobs)

    def collect(self) -> tuple[dict[str, bytes], list[str]]:
        """The PNGs the child drew, and a line for each plot it did not (or for its death)."""
        self._close_jobs()
        assert self._results_fd is not None and self.pid is not None
        _PARENT_ENDS.discard(self._results_fd)
        with os.fdopen(self._results_fd, "rb") as pipe:
            data = pipe.read()
        self._results_fd = None
        _, status = os.waitpid(self.pid, 0)
        self.pid = None
        results: dict[str, tuple[bool, Any]] = {}
        failures: list[str] = []
        try:
            results = pickle.loads(data) if status == 0 else {}
        except Exception as e:  # noqa: BLE001 - reported, and drawn here
            failures.append(f"the helper process's answer did not unpickle ({e})")
        if status != 0:
            failures.append(f"the helper process ended with status {status}")
        drawn: dict[str, bytes] = {}
        for name, (ok, value) in results.items():
            if ok:
                drawn[name] = value
            else:
                last = value.strip().splitlines()[-1] if value.strip() else "?"
                failures.append(f"the helper process could not draw {name}.png ({last})")
        return drawn, failures

    def stop(self) -> None:
        """End the child without its answer (nothing to do once collected)."""
        self._close_jobs()
        if self.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGTERM)
            os.waitpid(self.pid, 0)
            self.pid = None
        if self._results_fd is not None:
            _PARENT_ENDS.discard(self._results_fd)
            os.close(self._results_fd)
            self._results_fd = None

    def _close_jobs(self) -> None:
        if self._jobs_fd is not None:
            _PARENT_ENDS.discard(self._jobs_fd)
            os.close(self._jobs_fd)
            self._jobs_fd = None


def _child_main(job_read: int, result_write: int) -> None:  # pragma: no cover
    """The child: import, draw the jobs as they come until the pipe closes, send every result,
    exit."""
    code = 1
    try:
        results: dict[str, tuple[bool, Any]] = {}
        jobs: Jobs = {}
        try:
            _import_drawing()
        except Exception:  # noqa: BLE001 - each job then reports it, and the parent draws
            pass
        while True:
            for name, args in jobs.items():
                try:
                    results[name] = (True, _render(name, args))
                except Exception:  # noqa: BLE001 - sent back: the parent reports it, draws again
                    results[name] = (False, traceback.format_exc())
            header = _read_exact(job_read, _LENGTH.size)
            if header is None:
                break
            body = _read_exact(job_read, _LENGTH.unpack(header)[0])
            if body is None:
                break
            jobs = pickle.loads(body)
        _write_all(result_write, pickle.dumps(results, protocol=pickle.HIGHEST_PROTOCOL))
        code = 0
    except BaseException:  # noqa: BLE001 - the parent sees the status and draws them itself
        pass
    finally:
        os._exit(code)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _read_exact(fd: int, size: int) -> bytes | None:
    """``size`` bytes from ``fd``, or None if it closes first."""
    parts = []
    while size:
        part = os.read(fd, min(size, 1 << 20))
        if not part:
            return None
        parts.append(part)
        size -= len(part)
    return b"".join(parts)
