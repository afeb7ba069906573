"""Each aircraft's conflict searches against the aircraft before it in priority order, and the
same searches done ahead by a helper the caller offers (pure: the helper is the caller's).

The search of a pair (i, j) needs only i's path and j's fixed trajectory, so once j's speed
problem is solved every later aircraft's search against j can run. Fleets of at least
:data:`AHEAD_FROM` aircraft are taken in chunks of :data:`CHUNK`: when a chunk starts, a helper
(``spawn``, e.g. a forked child of the ``plan`` command on its idle core) searches every pair of
an aircraft of the *next* chunk with an aircraft solved before this chunk, while this process
solves this chunk (its searches against the aircraft of the last two chunks, and the speed
problems). The helper runs the same function on the same values, so each aircraft gets the same
episodes, in the same order, as the search done here would give: the deconfliction does not
depend on whether a helper ran (``spawn`` None: everything is searched here).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from clotho_mission.geometry.path import Path
from clotho_mission.scenario.model import SpeedLimits
from clotho_mission.timing.conflicts import (
    ConflictEpisode,
    PathIndex,
    check_step_s,
    coarse_track,
    find_episodes,
    horizontal_radius_m,
)
from clotho_mission.timing.helper import Pending, Spawn
from clotho_mission.timing.trajectory import Trajectory

#: fleets of at least this many aircraft search ahead when a helper is offered
AHEAD_FROM = 150
#: aircraft per chunk of the search ahead
CHUNK = 32

#: (aircraft, other) -> that pair's episodes
Found = dict[tuple[str, str], list[ConflictEpisode]]


@dataclass(frozen=True, eq=False)
class PairSearch:
    """What a pair's search needs besides the other's trajectory (one priority order)."""

    paths: dict[str, Path]
    speeds: dict[str, SpeedLimits]
    altitudes_m: dict[str, float]
    indices: dict[str, PathIndex]
    can_meet: dict[str, frozenset[str]]
    safety_m: float
    eps_safe: float
    control_step_s: float
    start_tolerance_s: float
    #: each solved aircraft's coarse track (conflicts.coarse_track), kept for all its pairs
    coarse: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = field(default_factory=dict)

    def episodes(self, vid: str, other: str, traj: Trajectory) -> list[ConflictEpisode]:
        """The episodes of ``other`` (flying ``traj``) over ``vid``'s path; none when their
        paths never come within the safety circle or their altitudes separate them."""
        if other not in self.can_meet[vid]:
            return []  # their paths never come within the safety circle
        safety, dt = self.safety_m, self.control_step_s
        r_h = horizontal_radius_m(safety, self.altitudes_m[vid] - self.altitudes_m[other])
        if r_h is None:
            return []  # altitude separates the pair
        speed = self.speeds[vid]
        horizon = self.paths[vid].length_m / speed.min_ms + 2 * dt
        o_max = float(np.max(traj.v_ms))
        step = check_step_s(self.eps_safe, safety, speed.max_ms, o_max)
        n_sub = max(1, math.ceil(dt / step))
        # with a start tolerance the other may still be on its path that much after arrival
        t_end = min(horizon, traj.arrival_s + self.start_tolerance_s)
        times = np.arange(int(math.ceil(t_end / dt)) * n_sub + 1, dtype=np.float64) * (dt / n_sub)
        if other not in self.coarse:
            self.coarse[other] = coarse_track(self.paths[other], traj)
        return find_episodes(
            self.indices[vid],
            other,
            self.paths[other],
            traj,
            radius_m=r_h + self.eps_safe * safety,
            check_times_s=times,
            time_buffer_s=self.start_tolerance_s,
            coarse=self.coarse[other],
        )


def search_pairs(
    search: PairSearch, vids: Sequence[str], done: Sequence[tuple[str, Trajectory]]
) -> Found:
    """Every pair of an aircraft of ``vids`` with a solved one of ``done``."""
    return {(vid, oid): search.episodes(vid, oid, traj) for vid in vids for oid, traj in done}


class SearchAhead:
    """The searches of one priority order, the next chunk's done ahead by ``spawn`` (module
    docstring). Call :meth:`start` before each aircraft, :meth:`episodes` for its pairs in the
    order of the solved aircraft, and :meth:`close` at the end."""

    def __init__(self, search: PairSearch, order: Sequence[str], spawn: Spawn | None):
        self._search = search
        self._order = tuple(order)
        self._spawn = spawn if len(order) >= AHEAD_FROM else None
        self._found: Found = {}
        self._pending: Pending[Found] | None = None

    def start(self, position: int, done: Sequence[tuple[str, Trajectory]]) -> None:
        """Before the aircraft at ``position`` of the order, with ``done`` solved (every one
        before it): at a chunk's start, take the helper's searches and start the next."""
        if self._spawn is None or position % CHUNK:
            return
        if self._pending is not None:
            self._found.update(self._pending.result())
            self._pending = None
        vids = self._order[position + CHUNK : position + 2 * CHUNK]
        if vids and done:
            search, snapshot = self._search, tuple(done)
            self._pending = self._spawn(lambda: search_pairs(search, vids, snapshot))

    def episodes(self, vid: str, other: str, traj: Trajectory) -> list[ConflictEpisode]:
        found = self._found.pop((vid, other), None)
        return self._search.episodes(vid, other, traj) if found is None else found

    def close(self) -> None:
        if self._pending is not None:
            self._pending.close()
            self._pending = None
