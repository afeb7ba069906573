"""A fleet plan as arrays for the vectorised robustness flights (pure).

Every vehicle's mission is compiled once (:func:`clotho_mission.sim.executor.compile_missions`);
its planned path (as the time-keeping's polyline, :class:`clotho_mission.control.progress.
PathTrack`) and its schedule (the ZOH trajectory knots) are laid side by side in single arrays,
each vehicle's part shifted by its own offset, so that one ``searchsorted`` serves every
element of a batch (run x vehicle) at once: no Python loop over vehicles in the flight.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from clotho_mission.control.progress import PathTrack
from clotho_mission.mission.airspeed import eas_to_tas
from clotho_mission.mission.items import CMD_DO_CHANGE_SPEED
from clotho_mission.sim.airframe import Airframe
from clotho_mission.sim.executor import CompiledMissions, ToEnu, compile_missions
from clotho_mission.sim.fleet_flight import FlightSpec, start_item, start_tas_ms

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_GAP = 1.0e4  # m and s between two vehicles' parts of the side-by-side arrays


@dataclass(frozen=True)
class IsaEasToTas:
    """ArduPlane's EAS to TAS at ``home_amsl_m`` plus the altitude above home (ISA), from a
    table every 5 m (-500 .. 5000 m above home; the factor is smooth: interpolation error
    below 1e-7), because the executor asks every tick."""

    home_amsl_m: float

    @cached_property
    def _table(self) -> tuple[FloatArray, FloatArray]:
        up = np.arange(-500.0, 5000.0 + 1.0, 5.0)
        return up, np.asarray(eas_to_tas(np.ones_like(up), self.home_amsl_m + up), dtype=float)

    def __call__(self, eas_ms: object, up_m: object) -> object:
        up, factor = self._table
        return np.asarray(eas_ms, dtype=float) * np.interp(
            np.asarray(up_m, dtype=float), up, factor
        )


@dataclass(frozen=True, eq=False)
class FleetModel:
    """What a batch of runs needs of the plan; arrays indexed by vehicle unless noted."""

    ids: tuple[str, ...]
    missions: CompiledMissions
    airframe: Airframe
    eas_to_tas: IsaEasToTas
    safety_m: float
    tas_range_ms: tuple[float, float]
    start_e_m: FloatArray
    start_n_m: FloatArray
    start_psi_rad: FloatArray
    start_tas_ms: FloatArray
    start_item: IntArray
    up_m: FloatArray
    end_e_m: FloatArray
    end_n_m: FloatArray
    end_psi_rad: FloatArray
    length_m: FloatArray
    planned_arrival_s: FloatArray
    speed_items_before: IntArray  # (vehicles, items + 1): DO_CHANGE_SPEED items before seq k
    # the paths, side by side: samples (S,), each vehicle's pieces [lo, hi], its offset
    track_s: FloatArray
    track_e: FloatArray
    track_n: FloatArray
    track_lo: IntArray
    track_hi: IntArray
    track_offset: FloatArray
    # per piece k (from sample k to k + 1; the last entry pads): east, north and s increments
    # and the squared length floored at 1e-12, as the projection computes them
    piece_de: FloatArray
    piece_dn: FloatArray
    piece_ds: FloatArray
    piece_len2: FloatArray
    # (east, north, de, dn, len2) of every piece, padded at the end by the widest window a
    # projection can meet (copies of the last), for the projection to read windows as rows
    piece_padded: FloatArray
    back_m: float
    ahead_m: float
    # the schedules, side by side: knots (K,), each vehicle's knots [lo, hi], its time offset
    knot_t: FloatArray
    knot_s: FloatArray
    knot_v: FloatArray
    knot_a: FloatArray
    knot_lo: IntArray
    knot_hi: IntArray
    knot_offset: FloatArray
    # the missions' speed stretches as issued (the time-keeping's feed-forward), side by side on
    # the knots' time offsets: issue times (F,), speeds, each vehicle's [lo, hi]; ``ff_has``
    # False: the vehicle has none and feeds the trajectory's speed forward
    ff_t: FloatArray
    ff_v: FloatArray
    ff_lo: IntArray
    ff_hi: IntArray
    ff_has: NDArray[np.bool_]

    @property
    def vehicles(self) -> int:
        return len(self.ids)

    @property
    def pairs(self) -> tuple[IntArray, IntArray]:
        """(i, j) of every pair i < j, in row order."""
        i, j = np.triu_indices(self.vehicles, k=1)
        return i.astype(np.int64), j.astype(np.int64)

    def pair_names(self) -> list[str]:
        i, j = self.pairs
        return [f"{self.ids[a]}-{self.ids[b]}" for a, b in zip(i, j, strict=True)]


def compile_fleet(
    specs: Sequence[FlightSpec],
    frame: ToEnu,
    airframe: Airframe,
    safety_m: float,
    home_amsl_m: float,
    *,
    step_m: float = 5.0,
    back_m: float = 20.0,
    ahead_m: float = 40.0,
) -> FleetModel:
    """The arrays for ``specs``. The progress estimate's polyline has ``step_m`` pieces (chord
    error ``kappa step^2 / 8``: 0.012 m for 5 m at a 260 m radius) and its window is ``back_m``
    behind and ``ahead_m`` ahead of the last estimate (an update every 0.5 s moves it about
    10 m); narrower than the time-keeper's defaults because the window's width is the cost."""
    if len(specs) < 2:
        raise ValueError("robustness: a fleet needs at least two vehicles")
    lo, hi = specs[0].tas_min_ms, specs[0].tas_max_ms
    if any((s.tas_min_ms, s.tas_max_ms) != (lo, hi) for s in specs):
        raise ValueError("robustness: time-keeping needs one airspeed range for the fleet")
    cm = compile_missions([s.items for s in specs], frame)
    speed = (cm.command == CMD_DO_CHANGE_SPEED).astype(np.int64)
    before = np.concatenate([np.zeros((len(specs), 1), np.int64), np.cumsum(speed, 1)], axis=1)

    ts, te, tn, tlo, thi, toff = [], [], [], [], [], []
    base, count = 0.0, 0
    for s in specs:
        tr = PathTrack.from_path(s.path, step_m=step_m)
        ts.append(tr.s_m + base)
        te.append(tr.east_m)
        tn.append(tr.north_m)
        tlo.append(count)
        thi.append(count + len(tr.s_m) - 2)  # last piece
        toff.append(base)
        count += len(tr.s_m)
        base += tr.length_m + _GAP
    kt, ks, kv, ka, klo, khi, koff = [], [], [], [], [], [], []
    base, count = 0.0, 0
    for s in specs:
        tj = s.trajectory
        kt.append(tj.t_s + base)
        ks.append(tj.s_m)
        kv.append(tj.v_ms)
        ka.append(tj.a_ms2)
        klo.append(count)
        khi.append(count + len(tj.t_s) - 1)
        koff.append(base)
        count += len(tj.t_s)
        base += tj.arrival_s + _GAP

    ft, fv, flo, fhi = [], [], [], []
    count = 0
    for s, off in zip(specs, koff, strict=True):
        sched = s.speed_schedule
        times = [0.0] if sched is None else list(sched.issue_t_s)
        ft.append(np.asarray(times) + off)
        fv.append(np.full(1, np.nan) if sched is None else np.asarray(sched.ground_ms))
        flo.append(count)
        fhi.append(count + len(times) - 1)
        count += len(times)

    track_s, track_e, track_n = np.concatenate(ts), np.concatenate(te), np.concatenate(tn)
    de = np.append(track_e[1:] - track_e[:-1], 0.0)
    dn = np.append(track_n[1:] - track_n[:-1], 0.0)
    len2 = np.maximum(de * de + dn * dn, 1e-12)
    starts = [start_item(s.items)[0] for s in specs]
    to_tas = IsaEasToTas(home_amsl_m)
    pose0 = np.array([s.path.start_pose for s in specs])
    pose1 = np.array([s.path.end_pose for s in specs])
    return FleetModel(
        ids=tuple(s.id for s in specs),
        missions=cm,
        airframe=airframe,
        eas_to_tas=to_tas,
        safety_m=float(safety_m),
        tas_range_ms=(lo, hi),
        start_e_m=pose0[:, 0],
        start_n_m=pose0[:, 1],
        start_psi_rad=pose0[:, 2],
        start_tas_ms=np.array([start_tas_ms(s, to_tas) for s in specs]),
        start_item=np.array(starts, dtype=np.int64),
        up_m=np.array([s.altitude_m for s in specs], dtype=float),
        end_e_m=pose1[:, 0],
        end_n_m=pose1[:, 1],
        end_psi_rad=pose1[:, 2],
        length_m=np.array([s.path.length_m for s in specs]),
        planned_arrival_s=np.array([s.trajectory.arrival_s for s in specs]),
        speed_items_before=before,
        track_s=track_s,
        track_e=track_e,
        track_n=track_n,
        track_lo=np.array(tlo, dtype=np.int64),
        track_hi=np.array(thi, dtype=np.int64),
        track_offset=np.array(toff),
        piece_de=de,
        piece_dn=dn,
        piece_ds=np.append(track_s[1:] - track_s[:-1], 0.0),
        piece_len2=len2,
        piece_padded=_padded((track_e, track_n, de, dn, len2), _window(track_s, back_m + ahead_m)),
        back_m=back_m,
        ahead_m=ahead_m,
        knot_t=np.concatenate(kt),
        knot_s=np.concatenate(ks),
        knot_v=np.concatenate(kv),
        knot_a=np.concatenate(ka),
        knot_lo=np.array(klo, dtype=np.int64),
        knot_hi=np.array(khi, dtype=np.int64),
        knot_offset=np.array(koff),
        ff_t=np.concatenate(ft),
        ff_v=np.concatenate(fv),
        ff_lo=np.array(flo, dtype=np.int64),
        ff_hi=np.array(fhi, dtype=np.int64),
        ff_has=np.array([s.speed_schedule is not None for s in specs]),
    )


@dataclass(frozen=True, eq=False)
class Projection:
    """Per element: arc length along its vehicle's path, distance from it, the unit tangent."""

    s_m: FloatArray
    offset_m: FloatArray
    tangent_e: FloatArray
    tangent_n: FloatArray


def _window(track_s: FloatArray, span_m: float) -> int:
    """The most pieces a window of ``span_m`` touches: from the piece holding its start to the
    one holding its end (a sample on either end counts)."""
    last = np.searchsorted(track_s, track_s + span_m, side="right")
    return int(np.max(last - np.arange(len(track_s)))) + 2


def _padded(values: tuple[FloatArray, ...], width: int) -> FloatArray:
    return np.stack([np.concatenate([v, np.full(width, v[-1])]) for v in values])


#: elements per block of the projection: its (elements, window) arrays stay in the cache
#: (numpy's temporaries of a few 100 kB cost several times more per element than of 100 kB)
PROJECT_BLOCK = 1024


def project(
    fm: FleetModel, vehicle: IntArray, east: FloatArray, north: FloatArray, s_prev: FloatArray
) -> Projection:
    """:func:`clotho_mission.control.progress.estimate` for elements of several vehicles at
    once: each position is projected onto its own vehicle's path near ``s_prev`` (the nearest
    piece of the window ``[s_prev - back_m, s_prev + ahead_m]``; the first of equals). Each
    element's result is its own (blocks of PROJECT_BLOCK elements change no bit)."""
    n = len(east)
    if n <= PROJECT_BLOCK:
        return _project_block(fm, vehicle, east, north, s_prev)
    parts = [
        _project_block(fm, vehicle[a:b], east[a:b], north[a:b], s_prev[a:b])
        for a in range(0, n, PROJECT_BLOCK)
        for b in (min(a + PROJECT_BLOCK, n),)
    ]
    return Projection(
        *(
            np.concatenate([getattr(p, f) for p in parts])
            for f in ("s_m", "offset_m", "tangent_e", "tangent_n")
        )
    )


def _project_block(
    fm: FleetModel, vehicle: IntArray, east: FloatArray, north: FloatArray, s_prev: FloatArray
) -> Projection:
    off = fm.track_offset[vehicle]
    lo, hi = fm.track_lo[vehicle], fm.track_hi[vehicle]
    first = np.searchsorted(fm.track_s, s_prev + off - fm.back_m, side="right") - 1
    first = np.clip(first, lo, hi)
    last = np.clip(np.searchsorted(fm.track_s, s_prev + off + fm.ahead_m, side="left"), lo, hi)
    span = last - first
    width = int(np.max(span)) + 1
    if width <= fm.piece_padded.shape[1] - len(fm.track_s):
        # the `width` pieces from `first`, as rows (past `last`: another vehicle's or the
        # padding, masked below)
        ax, ay, dx, dy, length2 = (
            np.take(np.lib.stride_tricks.sliding_window_view(v, width), first, axis=0)
            for v in fm.piece_padded
        )
    else:
        k = np.minimum(first[:, None] + np.arange(width)[None, :], hi[:, None])
        dx, dy, length2 = fm.piece_de[k], fm.piece_dn[k], fm.piece_len2[k]
        ax, ay = fm.track_e[k], fm.track_n[k]
    ex, ny = east[:, None] - ax, north[:, None] - ay
    u = ex * dx
    u += ny * dy
    u /= length2
    np.clip(u, 0.0, 1.0, out=u)
    ex -= u * dx
    ny -= u * dy
    ex *= ex
    ny *= ny
    ex += ny
    dist2 = ex
    dist2[np.arange(width)[None, :] > span[:, None]] = np.inf
    best = np.argmin(dist2, axis=1)
    rows = np.arange(len(east))
    kb = first + best
    ub = u[rows, best]
    s = fm.track_s[kb] + ub * fm.piece_ds[kb] - off
    length = np.sqrt(fm.piece_len2[kb])
    return Projection(
        s_m=s,
        offset_m=np.sqrt(dist2[rows, best]),
        tangent_e=fm.piece_de[kb] / length,
        tangent_n=fm.piece_dn[kb] / length,
    )


def heading_at(fm: FleetModel, vehicle: IntArray, s_m: FloatArray) -> FloatArray:
    """The heading (ENU rad) of each element's vehicle's path at ``s_m`` (clipped to it): the
    piece's, as :meth:`clotho_mission.control.progress.PathTrack.heading_at`."""
    lo, hi = fm.track_lo[vehicle], fm.track_hi[vehicle]
    k = np.clip(np.searchsorted(fm.track_s, s_m + fm.track_offset[vehicle], side="right") - 1, lo, hi)
    return np.asarray(np.arctan2(fm.piece_dn[k], fm.piece_de[k]), dtype=float)


def schedule(
    fm: FleetModel, vehicle: IntArray, t_s: float | FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(s, v) of each element's vehicle's planned trajectory at time ``t_s`` (one for all, or
    one per element; clipped to its span, exact under ZOH as
    :meth:`clotho_mission.timing.trajectory.Trajectory.state_at`)."""
    lo, hi = fm.knot_lo[vehicle], fm.knot_hi[vehicle]
    t = np.clip(t_s + fm.knot_offset[vehicle], fm.knot_t[lo], fm.knot_t[hi])
    k = np.clip(np.searchsorted(fm.knot_t, t, side="right") - 1, lo, hi - 1)
    tau = t - fm.knot_t[k]
    a = fm.knot_a[k]
    return fm.knot_s[k] + fm.knot_v[k] * tau + 0.5 * a * tau * tau, fm.knot_v[k] + a * tau


def feed_forward(
    fm: FleetModel, vehicle: IntArray, t_s: float | FloatArray, v_planned_ms: FloatArray
) -> FloatArray:
    """The speed each element's time-keeping feeds forward at schedule time ``t_s``: its
    mission's stretch in force as issued (control.keeper.ScheduleKeeper.feed_forward_ms), or
    ``v_planned_ms`` (the trajectory's, from :func:`schedule`) where the mission has none."""
    t = np.asarray(t_s, dtype=float) + fm.knot_offset[vehicle]
    k = np.searchsorted(fm.ff_t, t, side="right") - 1
    k = np.clip(k, fm.ff_lo[vehicle], fm.ff_hi[vehicle])
    return np.where(fm.ff_has[vehicle], fm.ff_v[k], v_planned_ms)
