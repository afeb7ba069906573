"""Fleet deconfliction in priority order (paper section 4), with the fallbacks an operator tries.

Each aircraft, in priority order, keeps its path and solves its speed problem against the fixed
trajectories of every higher-priority aircraft (:mod:`clotho_mission.timing.optimize`). When one
cannot be separated, the pair, time and place are named, and then, in order:
1. other priority orders: by path length (longest first), then by reference arrival time
   (latest first); orders equal to one already tried are skipped;
2. when the scenario offers ``altitude_layers_m``: every vehicle is put on a layer from a greedy
   colouring (networkx) of the graph of pairs that could not be separated, and the fleet is
   deconflicted again (new failing pairs are added to the graph, a few rounds at most).
The first that separates everyone is returned, with every attempt reported. A plan is only
returned after the dense check (:func:`clotho_mission.timing.verify.separation`) confirms it;
otherwise :class:`~clotho_mission.errors.DeconflictionError` names what failed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from clotho_mission.errors import DeconflictionError
from clotho_mission.geometry.path import Path
from clotho_mission.scenario.model import AccelLimits, DeconflictionSettings, SpeedLimits
from clotho_mission.timing.conflicts import ConflictEpisode, PathIndex
from clotho_mission.timing.helper import Spawn
from clotho_mission.timing.optimize import (
    Choice,
    SolveFailure,
    SpeedProblem,
    SpeedSolution,
    TimingConfig,
    solve_speed_profile,
)
from clotho_mission.timing.pair_search import PairSearch, SearchAhead
from clotho_mission.timing.pairs import near_pairs, neighbours
from clotho_mission.timing.reference import ReferencePlan, reference_plan
from clotho_mission.timing.trajectory import Trajectory
from clotho_mission.timing.verify import fleet_separation

#: progress(done, total, vehicle_id): called after each aircraft's solve
Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class TimingVehicle:
    """One aircraft as the timing stage sees it: id, path, cruise altitude and limits."""

    id: str
    path: Path
    altitude_m: float
    speed: SpeedLimits
    accel: AccelLimits


@dataclass(frozen=True)
class ConflictDecision:
    """One conflict the solver resolved: against whom, when, where and how.

    ``delay_s`` is the planned minus the reference time at which this aircraft passes the middle
    of the forbidden arc-length interval (positive: it passes later, behind; negative: earlier).
    """

    other: str
    episode: int
    window_s: tuple[float, float]
    s_range_m: tuple[float, float]
    place_en_m: tuple[float, float]
    choice: Choice
    how: str  # binary | forced | reference side (see optimize.EpisodeDecision)
    delay_s: float


@dataclass(frozen=True)
class VehicleTiming:
    id: str
    trajectory: Trajectory
    altitude_m: float
    length_m: float
    reference_speed_ms: float
    reference_arrival_s: float
    arrival_s: float
    status: str
    solve_time_s: float
    binaries: int
    conflicts: tuple[ConflictDecision, ...]

    @property
    def delay_s(self) -> float:
        return self.arrival_s - self.reference_arrival_s


@dataclass(frozen=True)
class Attempt:
    """One try of the fleet: which strategy, the order used, and what happened."""

    strategy: str
    priority: tuple[str, ...]
    ok: bool
    message: str
    altitudes_m: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class FleetTiming:
    """The deconflicted fleet: per-vehicle timing in input order and how it was reached."""

    vehicles: tuple[VehicleTiming, ...]
    priority: tuple[str, ...]
    strategy: str
    attempts: tuple[Attempt, ...]
    reference: ReferencePlan
    min_separation_m: float
    total_time_s: float
    notes: tuple[str, ...] = ()
    #: the ground speed kept free at each end of every band (m/s; DeconflictionSettings)
    speed_headroom_ms: float = 0.0

    def vehicle(self, vehicle_id: str) -> VehicleTiming:
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise KeyError(vehicle_id)

    @property
    def trajectories(self) -> dict[str, Trajectory]:
        return {v.id: v.trajectory for v in self.vehicles}

    @property
    def altitudes_m(self) -> dict[str, float]:
        return {v.id: v.altitude_m for v in self.vehicles}

    @property
    def arrival_spread_s(self) -> float:
        arrivals = [v.arrival_s for v in self.vehicles]
        return max(arrivals) - min(arrivals)


def headroom_band(speed: SpeedLimits, headroom_ms: float) -> SpeedLimits | None:
    """The speeds a schedule may use when ``headroom_ms`` of each end of ``speed`` is kept for
    the time-keeper (cruise clipped into the band); None when nothing is left."""
    if headroom_ms <= 0:
        return speed
    lo, hi = speed.min_ms + headroom_ms, speed.max_ms - headroom_ms
    if lo >= hi:
        return None
    return SpeedLimits(lo, hi, min(max(speed.cruise_ms, lo), hi))


def _with_headroom(vehicles: Sequence[TimingVehicle], headroom_ms: float) -> list[TimingVehicle]:
    out = []
    for v in vehicles:
        band = headroom_band(v.speed, headroom_ms)
        if band is None:
            raise ValueError(
                f"{v.id}: a speed headroom of {headroom_ms:g} m/s leaves nothing of "
                f"{v.speed.min_ms:g}..{v.speed.max_ms:g} m/s"
            )
        out.append(v if band is v.speed else replace(v, speed=band))
    return out


class _Unseparated(Exception):
    def __init__(self, vehicle: str, others: tuple[str, ...], message: str):
        self.vehicle = vehicle
        self.others = others
        super().__init__(message)


def deconflict(
    vehicles: Sequence[TimingVehicle],
    settings: DeconflictionSettings,
    progress: Progress | None = None,
    config: TimingConfig | None = None,
    spawn: Spawn | None = None,
) -> FleetTiming:
    """Time-deconflict ``vehicles`` (eqs. 9-15 per aircraft, in priority order), with fallbacks.

    ``spawn``: a helper that searches the conflicts of large fleets ahead
    (:mod:`clotho_mission.timing.pair_search`) and checks half the pairs of the dense check
    (:mod:`clotho_mission.timing.dense_pairs`); the result is the same with or without it.

    Raises :class:`DeconflictionError` naming the pair, time and place when nothing separates the
    fleet, and listing every fallback tried.
    """
    cfg = config or TimingConfig()
    started = time.perf_counter()
    headroom_ms = settings.speed_headroom_ms or 0.0
    vehicles = _with_headroom(vehicles, headroom_ms)
    by_id = {v.id: v for v in vehicles}
    if len(by_id) != len(vehicles):
        raise ValueError("vehicle ids must be unique")
    lengths = {v.id: v.path.length_m for v in vehicles}
    ref = reference_plan(lengths, {v.id: v.speed for v in vehicles}, settings.arrival)
    given = tuple(i for i in settings.priority if i in by_id)
    given += tuple(v.id for v in vehicles if v.id not in given)
    orders: list[tuple[str, tuple[str, ...]]] = [("given priority", given)]
    by_length = tuple(sorted(given, key=lambda i: -lengths[i]))
    by_arrival = tuple(sorted(given, key=lambda i: -ref.arrivals_s[i]))
    for name, order in (
        ("priority by path length", by_length),
        ("priority by reference arrival", by_arrival),
    ):
        if all(order != o for _, o in orders):
            orders.append((name, order))
    altitudes = {v.id: v.altitude_m for v in vehicles}
    indices = {v.id: PathIndex.build(v.path, cfg.path_spacing_m) for v in vehicles}
    # only aircraft whose paths come within the inflated safety circle can have an episode
    # (timing.pairs): each solve couples only those; the others cannot meet whatever the timing
    reach = settings.safety_distance_m * (1.0 + cfg.eps_safe)
    ids = [v.id for v in vehicles]
    meet_cache: dict[tuple[float, ...], dict[str, frozenset[str]]] = {}

    def can_meet(alts: dict[str, float]) -> dict[str, frozenset[str]]:
        key = tuple(alts[i] for i in ids)
        if key not in meet_cache:
            pairs = near_pairs([by_id[i].path for i in ids], key, reach)
            near = neighbours(pairs, len(ids))
            meet_cache[key] = {ids[k]: frozenset(ids[j] for j in near[k]) for k in range(len(ids))}
        return meet_cache[key]

    attempts: list[Attempt] = []
    failed_pairs: set[tuple[str, str]] = set()
    first_failure: _Unseparated | None = None

    def run(strategy: str, order: tuple[str, ...], alts: dict[str, float]) -> FleetTiming | None:
        nonlocal first_failure
        try:
            timed = _run_order(
                by_id, order, alts, ref, settings, cfg, indices, progress, can_meet(alts), spawn
            )
        except _Unseparated as exc:
            first_failure = first_failure or exc
            for other in exc.others:
                failed_pairs.add(tuple(sorted((exc.vehicle, other))))  # type: ignore[arg-type]
            attempts.append(Attempt(strategy, order, False, str(exc), dict(alts)))
            return None
        # independent dense check of the result before anything is called separated
        sep = fleet_separation(
            [(v.id, by_id[v.id].path, v.trajectory, v.altitude_m) for v in timed],
            settings.safety_distance_m,
            spawn=spawn,
        )
        bad = [p for p in sep if p.min_m < settings.safety_distance_m - 1e-6]
        if bad:
            worst = min(bad, key=lambda p: p.min_m)
            msg = (
                f"dense check: {worst.a} and {worst.b} come {worst.min_m:.2f} m apart at "
                f"t = {worst.t_s:.2f} s near E {worst.place_en_m[0]:.0f} m, N "
                f"{worst.place_en_m[1]:.0f} m"
            )
            attempts.append(Attempt(strategy, order, False, msg, dict(alts)))
            for p in bad:
                failed_pairs.add(tuple(sorted((p.a, p.b))))  # type: ignore[arg-type]
            return None
        attempts.append(Attempt(strategy, order, True, "separated", dict(alts)))
        min_sep = min((p.min_m for p in sep), default=math.inf)
        in_input_order = tuple(next(t for t in timed if t.id == v.id) for v in vehicles)
        return FleetTiming(
            in_input_order,
            order,
            strategy,
            tuple(attempts),
            ref,
            min_sep,
            time.perf_counter() - started,
            ref.notes,
            headroom_ms,
        )

    for name, order in orders:
        result = run(name, order, altitudes)
        if result is not None:
            return result
    layers = tuple(settings.altitude_layers_m)
    if layers:
        import networkx as nx  # only this fallback colours the conflict graph (0.2 s to import)

        for _ in range(4):
            graph = nx.Graph()
            graph.add_nodes_from(given)
            graph.add_edges_from(failed_pairs)
            colours = nx.greedy_color(graph, strategy="largest_first")
            if max(colours.values(), default=0) >= len(layers):
                attempts.append(
                    Attempt(
                        "altitude layers",
                        given,
                        False,
                        f"the conflict graph needs {max(colours.values()) + 1} "
                        f"layers, only {len(layers)} given",
                        {},
                    )
                )
                break
            alts = {i: float(layers[colours[i]]) for i in given}
            before = len(failed_pairs)
            result = run("altitude layers", given, alts)
            if result is not None:
                return result
            if len(failed_pairs) == before:
                break
    assert first_failure is not None or attempts
    tried = "; ".join(f"{a.strategy} [{', '.join(a.priority)}]: {a.message}" for a in attempts)
    headline = str(first_failure) if first_failure is not None else attempts[0].message
    if not layers:
        tried += "; altitude layers: none offered (deconfliction.altitude_layers)"
    raise DeconflictionError(f"{headline}. Tried: {tried}")


def _run_order(
    by_id: dict[str, TimingVehicle],
    order: tuple[str, ...],
    altitudes: dict[str, float],
    ref: ReferencePlan,
    settings: DeconflictionSettings,
    cfg: TimingConfig,
    indices: dict[str, PathIndex],
    progress: Progress | None,
    can_meet: dict[str, frozenset[str]],
    spawn: Spawn | None,
) -> list[VehicleTiming]:
    done: list[VehicleTiming] = []
    search = PairSearch(
        {i: v.path for i, v in by_id.items()},
        {i: v.speed for i, v in by_id.items()},
        altitudes,
        indices,
        can_meet,
        settings.safety_distance_m,
        cfg.eps_safe,
        cfg.control_step_s,
        settings.start_tolerance_s,
    )
    ahead = SearchAhead(search, order, spawn)
    solved: list[tuple[str, Trajectory]] = []
    try:
        for count, vid in enumerate(order, start=1):
            me = by_id[vid]
            ahead.start(count - 1, solved)
            episodes: list[ConflictEpisode] = []
            for oid, traj in solved:
                episodes += ahead.episodes(vid, oid, traj)
            problem = SpeedProblem(
                vid, me.path.length_m, ref.speeds_ms[vid], me.speed, me.accel, tuple(episodes)
            )
            try:
                sol = solve_speed_profile(problem, cfg, settings.time_limit_s)
            except SolveFailure as exc:
                raise _diagnose(problem, exc, cfg, settings, me.path) from exc
            done.append(_timing(me, altitudes[vid], ref, sol))
            solved.append((vid, sol.trajectory))
            if progress is not None:
                progress(count, len(order), vid)
    finally:
        ahead.close()
    return done


def _place(path: Path, s_m: float) -> tuple[float, float]:
    p = path.sample([s_m])
    return (float(p.east_m[0]), float(p.north_m[0]))


def _describe(vid: str, ep: ConflictEpisode, path: Path, v_ref: float) -> str:
    """The pair, and when and where the reference flights meet inside the episode."""
    mid = 0.5 * (ep.s1_m + ep.s2_m)
    k = int(np.argmin(np.abs(mid - v_ref * ep.t_s)))
    e, n = _place(path, float(mid[k]))
    return (
        f"{vid} and {ep.other} cannot be separated by speed: they meet at t = "
        f"{ep.t_s[k]:.1f} s near E {e:.0f} m, N {n:.0f} m (s = {mid[k]:.0f} m along {vid}'s "
        f"path; the encounter lasts from t = {ep.window_s[0]:.1f} to {ep.window_s[1]:.1f} s)"
    )


def _diagnose(
    problem: SpeedProblem,
    exc: SolveFailure,
    cfg: TimingConfig,
    settings: DeconflictionSettings,
    path: Path,
) -> _Unseparated:
    """Name the pair, time and place behind an unsolvable speed problem."""
    vid = problem.vehicle_id
    if exc.reason == "time limit":
        others = tuple(sorted({e.other for e in problem.episodes}))
        return _Unseparated(vid, others, str(exc))
    if exc.episode is not None:
        return _Unseparated(
            vid, (exc.episode.other,), _describe(vid, exc.episode, path, problem.reference_speed_ms)
        )
    # find the single episode (or else the single other aircraft) that alone makes it infeasible
    budget = max(settings.time_limit_s, 1.0)
    for ep in problem.episodes:
        alone = SpeedProblem(
            vid, problem.length_m, problem.reference_speed_ms, problem.speed, problem.accel, (ep,)
        )
        try:
            solve_speed_profile(alone, cfg, budget)
        except SolveFailure:
            return _Unseparated(
                vid, (ep.other,), _describe(vid, ep, path, problem.reference_speed_ms)
            )
    others = tuple(dict.fromkeys(e.other for e in problem.episodes))
    for other in others:
        eps = tuple(e for e in problem.episodes if e.other == other)
        alone = SpeedProblem(
            vid, problem.length_m, problem.reference_speed_ms, problem.speed, problem.accel, eps
        )
        try:
            solve_speed_profile(alone, cfg, budget)
        except SolveFailure:
            first = eps[0]
            return _Unseparated(
                vid,
                (other,),
                _describe(vid, first, path, problem.reference_speed_ms).replace(
                    "cannot be separated by speed",
                    f"cannot be separated by speed in their {len(eps)} encounters, the first",
                ),
            )
    return _Unseparated(
        vid,
        others,
        f"{vid} cannot pass all of {', '.join(others)} with speed "
        "changes alone (each alone is possible, together they are not)",
    )


def _timing(
    me: TimingVehicle, altitude: float, ref: ReferencePlan, sol: SpeedSolution
) -> VehicleTiming:
    v_ref = ref.speeds_ms[me.id]
    decisions = []
    for d in sol.decisions:
        ep = d.episode
        mid = len(ep.t_s) // 2
        s_mid = 0.5 * (float(ep.s1_m[mid]) + float(ep.s2_m[mid]))
        t_plan = float(sol.trajectory.time_at([s_mid])[0])
        decisions.append(
            ConflictDecision(
                ep.other,
                ep.index,
                ep.window_s,
                ep.s_range_m,
                _place(me.path, s_mid),
                d.choice,
                d.how,
                t_plan - s_mid / v_ref,
            )
        )
    return VehicleTiming(
        me.id,
        sol.trajectory,
        altitude,
        me.path.length_m,
        v_ref,
        me.path.length_m / v_ref,
        sol.trajectory.arrival_s,
        sol.status,
        sol.solve_time_s,
        sol.binaries,
        tuple(decisions),
    )
