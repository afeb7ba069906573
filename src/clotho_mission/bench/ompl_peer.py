"""The benchmark's peer planner: OMPL's DubinsStateSpace with BIT*, and an exact clearance check.

OMPL (``pip install ompl``, the ``bench`` extra) plans the shortest curvature-bounded path (Dubins:
arcs of the minimum turn radius and straight lines) between the same poses, in the same grown
zones, with a fixed time budget and seed. Each solve runs in a fresh child process (forked, so
nothing is imported twice): OMPL's random generator can be seeded only before its first use in a
process, and the child's exit keeps the bindings' shutdown noise off the terminal.

How OMPL is kept out of the zones: its state validity checker rejects states inside the zones
grown by a further :data:`EXTRA_M`, and motions are checked at states at most ``2 EXTRA_M`` apart
along the curve, so no point of an accepted motion can enter the zones themselves (any point of
it lies within ``EXTRA_M`` of a checked state). Every path, OMPL's and ours, is then checked by
:func:`enters_zones` against the same grown zones, independently of how it was planned.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from importlib.util import find_spec
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

#: OMPL plans clear of the grown zones grown by this much more (m); see the module docstring
EXTRA_M = 0.5
#: spacing of the samples of a path for the exact clearance check (m)
CHECK_STEP_M = 0.5
#: a path "enters" a zone when it goes deeper than this inside it (m); chords of CHECK_STEP_M on
#: a 200 m turn radius stray under 0.2 mm from the curve, so this is the check's resolution
PENETRATION_TOL_M = 1e-3


def ompl_available() -> bool:
    """True when the ``ompl`` Python bindings are installed (without importing them here)."""
    return find_spec("ompl") is not None


@dataclass(frozen=True)
class PeerPath:
    """OMPL's answer for one aircraft: length (m), solve time (s), the path sampled (n, 2)."""

    length_m: float
    time_s: float
    exact: bool  # OMPL reached the goal pose (not an approximate solution)
    xy: NDArray[np.float64]


def enters_zones(xy: NDArray[np.float64], grown: Any) -> bool:
    """True when the polyline ``xy`` (samples at most CHECK_STEP_M apart along a path) goes more
    than PENETRATION_TOL_M deep into ``grown`` (a shapely geometry; None: no zones)."""
    if grown is None or len(xy) < 2:
        return False
    core = shapely.buffer(grown, -PENETRATION_TOL_M, join_style="mitre")
    return bool(shapely.intersects(shapely.linestrings(xy), core))


def plan_ompl(
    start: Any,
    goal: Any,
    grown: Any,
    radius_m: float,
    budget_s: float,
    seed: int,
) -> PeerPath:
    """BIT* on OMPL's DubinsStateSpace from ``start`` to ``goal`` (Poses), clear of ``grown``
    (shapely geometry of the grown zones, or None), within ``budget_s`` seconds of wall time."""
    return _in_child(_plan_child, start, goal, grown, radius_m, budget_s, seed)  # type: ignore[no-any-return]


def _in_child(function: Any, *args: Any) -> Any:
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        return pool.submit(function, *args).result()


def _quiet() -> None:
    """Send the child's stderr to /dev/null (the bindings report leaks at exit)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)


def _pose_state(space: Any, pose: Any) -> Any:
    state = space.allocState()
    state.setXY(float(pose.east_m), float(pose.north_m))
    state.setYaw(float(pose.heading_rad))
    return state


def _plan_child(
    start: Any, goal: Any, grown: Any, radius_m: float, budget_s: float, seed: int
) -> PeerPath:
    _quiet()
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.RNG.setSeed(int(seed))
    ou.setLogLevel(ou.LOG_ERROR)
    space = ob.DubinsStateSpace(radius_m)
    points = [(start.east_m, start.north_m), (goal.east_m, goal.north_m)]
    if grown is not None:
        x0, y0, x1, y1 = shapely.bounds(grown)
        points += [(x0, y0), (x1, y1)]
    xs, ys = zip(*points, strict=True)
    room = 4.0 * radius_m
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, min(xs) - room)
    bounds.setHigh(0, max(xs) + room)
    bounds.setLow(1, min(ys) - room)
    bounds.setHigh(1, max(ys) + room)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    keep_out = None
    if grown is not None:
        keep_out = shapely.buffer(grown, EXTRA_M, join_style="mitre")
        shapely.prepare(keep_out)
        bx0, by0, bx1, by1 = shapely.bounds(keep_out)

    def valid(state: Any) -> bool:
        if keep_out is None:
            return True
        x, y = state.getX(), state.getY()
        if x < bx0 or x > bx1 or y < by0 or y > by1:
            return True
        return not bool(shapely.intersects_xy(keep_out, x, y))

    setup.setStateValidityChecker(valid)
    info = setup.getSpaceInformation()
    # motions checked at states at most 2 EXTRA_M apart (a fraction of the space's extent)
    info.setStateValidityCheckingResolution(2.0 * EXTRA_M / space.getMaximumExtent())
    setup.setStartAndGoalStates(_pose_state(space, start), _pose_state(space, goal))
    setup.setOptimizationObjective(ob.PathLengthOptimizationObjective(info))
    setup.setPlanner(og.BITstar(info))
    t0 = time.perf_counter()
    solved = setup.solve(float(budget_s))
    elapsed = time.perf_counter() - t0
    if not solved:
        return PeerPath(math.inf, elapsed, False, np.zeros((0, 2)))
    path = setup.getSolutionPath()
    length = float(path.length())
    path.interpolate(int(math.ceil(2.0 * length / CHECK_STEP_M)) + 1)
    xy = np.array([(s.getX(), s.getY()) for s in path.getStates()], dtype=float)
    return PeerPath(length, elapsed, bool(setup.haveExactSolutionPath()), xy)
