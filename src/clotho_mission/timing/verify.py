"""Independent dense verification of a timed fleet plan (pure: values in, a report out).

Nothing here reuses the optimiser's conflict sets; it re-derives every fact from the paths,
trajectories and limits:
* separation (:mod:`clotho_mission.timing.dense_pairs`): every pair's 3-D distance on a common
  time grid at most 0.05 s apart, finer when the fastest closing speed would move the pair more
  than 1 m between samples; every local minimum that comes within that sampling error of R_safe
  (and each pair's global minimum) is then refined on a grid 100 times finer. Pairs are compared
  while both are on their paths (0 <= t <= the earlier arrival).
* speed and acceleration bounds (ZOH: speed is linear between knots, so knots suffice; in a wind,
  the airspeed the wind triangle needs for the planned ground velocity, every 0.1 s), and the
  trajectory's own consistency with eq. (8) (s_k+1 = s_k + v_k dt + a_k dt^2 / 2, ...), its start
  (t = 0, s = 0) and its end (s = path length).
* flyability from the segments: |kappa| <= kappa_max at both ends of every segment (curvature is
  linear along a segment), |sigma| <= sigma_max (in a wind, both at the worst ground speed:
  :mod:`clotho_mission.geometry.wind`), and continuity of position, heading and
  curvature at every join.
* zone clearance: the path sampled at most 1 m apart must not enter any zone's interior (a zone
  shrunk by 1 cm, so a path along an edge is not flagged).
* start-time tolerance: per pair, the start-time error it survives (timing.tolerance), reported
  always and checked against the scenario's ``deconfliction.start_tolerance_s``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from clotho_mission.geometry.path import Path
from clotho_mission.geometry.wind import airspeed_for_ms, ground_turn_limits
from clotho_mission.scenario.model import Aircraft, Zone
from clotho_mission.timing.dense_pairs import (  # re-exported: the separation check
    ALL_PAIRS_UP_TO,
    PAIR_REACH_FACTOR,
    PairSeparation,
    fleet_separation,
    separation,
)
from clotho_mission.timing.tolerance import PairTolerance, start_time_tolerance
from clotho_mission.timing.trajectory import Trajectory

FloatArray = NDArray[np.float64]

__all__ = [
    "ALL_PAIRS_UP_TO",
    "PAIR_REACH_FACTOR",
    "PairSeparation",
    "VerificationReport",
    "VerifyVehicle",
    "Violation",
    "fleet_separation",
    "separation",
    "verify_fleet",
]

#: start-time tolerance search: offsets up to this (s, or twice the required tolerance), in steps
TOLERANCE_SEARCH_S = 10.0
TOLERANCE_STEP_S = 0.05

#: tolerances of the checks (absolute, SI)
SPEED_TOL_MS = 1e-6
ACCEL_TOL_MS2 = 1e-6
POSITION_TOL_M = 1e-2
HEADING_TOL_RAD = 1e-4
CONSISTENCY_S_TOL_M = 1e-3
CONSISTENCY_V_TOL_MS = 1e-4


@dataclass(frozen=True)
class VerifyVehicle:
    """What verification needs of one vehicle."""

    id: str
    path: Path
    trajectory: Trajectory
    altitude_m: float
    aircraft: Aircraft
    #: the steady wind (east, north m/s) the trajectory (in ground time) is flown in
    wind_en_ms: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class Violation:
    """One failed check. ``vehicles`` is one id or a pair; time and place when they apply."""

    kind: str  # separation | speed | acceleration | trajectory | curvature | sharpness | continuity | zone
    vehicles: tuple[str, ...]
    message: str
    t_s: float | None = None
    place_en_m: tuple[float, float] | None = None


@dataclass(frozen=True)
class VerificationReport:
    violations: tuple[Violation, ...]
    pairs: tuple[PairSeparation, ...]
    safety_distance_m: float
    checks: dict[str, int] = field(default_factory=dict)  # check name -> number of items checked
    #: per pair, the start-time error it survives (see clotho_mission.timing.tolerance)
    tolerances: tuple[PairTolerance, ...] = ()

    @property
    def start_tolerance_s(self) -> float:
        """The start-time error (s, either way) every pair survives; inf with no close pair."""
        return min((p.tolerance_s for p in self.tolerances), default=math.inf)

    @property
    def ok(self) -> bool:
        return not self.violations

    @property
    def min_separation_m(self) -> float:
        return min((p.min_m for p in self.pairs), default=math.inf)

    def matrix(self, ids: Sequence[str]) -> FloatArray:
        """Pairwise minimum distances as a symmetric matrix in ``ids`` order (0 on the diagonal)."""
        pos = {v: i for i, v in enumerate(ids)}
        m = np.zeros((len(ids), len(ids)))
        for p in self.pairs:
            m[pos[p.a], pos[p.b]] = m[pos[p.b], pos[p.a]] = p.min_m
        return m


def verify_fleet(
    vehicles: Sequence[VerifyVehicle],
    zones: Sequence[Zone],
    safety_distance_m: float,
    *,
    max_step_s: float = 0.05,
    start_tolerance_s: float = 0.0,
) -> VerificationReport:
    """Check a timed fleet plan densely and independently of how it was made (module docstring)."""
    violations: list[Violation] = []
    checks: dict[str, int] = {}
    for v in vehicles:
        violations += _check_trajectory(v)
        violations += _check_geometry(v)
    checks["trajectories"] = len(vehicles)
    checks["segments"] = sum(len(v.path.segments) for v in vehicles)
    polygons = [shapely.Polygon(z.exterior, z.holes) for z in zones]
    for v in vehicles:
        violations += _check_zones(v, zones, polygons)
    checks["zones"] = len(zones)
    pairs = fleet_separation(
        [(v.id, v.path, v.trajectory, v.altitude_m) for v in vehicles],
        safety_distance_m,
        max_step_s,
    )
    checks["pairs"] = len(pairs)
    for p in pairs:
        if p.min_m < safety_distance_m - 1e-6:
            violations.append(
                Violation(
                    "separation",
                    (p.a, p.b),
                    f"{p.a} and {p.b} come {p.min_m:.2f} m apart (safety distance "
                    f"{safety_distance_m:g} m) at t = {p.t_s:.2f} s near E {p.place_en_m[0]:.1f} m, "
                    f"N {p.place_en_m[1]:.1f} m",
                    p.t_s,
                    p.place_en_m,
                )
            )
    tolerances = start_time_tolerance(
        [(v.id, v.path, v.trajectory, v.altitude_m) for v in vehicles],
        safety_distance_m,
        max_offset_s=max(TOLERANCE_SEARCH_S, 2.0 * start_tolerance_s),
        step_s=TOLERANCE_STEP_S,
    )
    checks["tolerance"] = len(tolerances)
    for tol in tolerances:
        # the search steps are TOLERANCE_STEP_S: a pair planned for exactly the requested
        # tolerance may come out one step short of it
        if tol.tolerance_s < start_tolerance_s - TOLERANCE_STEP_S - 1e-9:
            late = tol.b if (tol.critical_offset_s or 0.0) > 0 else tol.a
            violations.append(
                Violation(
                    "tolerance",
                    (tol.a, tol.b),
                    f"{tol.a} and {tol.b} keep the safety distance only for start-time errors up "
                    f"to {tol.tolerance_s:.2f} s (required {start_tolerance_s:g} s): with {late} "
                    f"{abs(tol.critical_offset_s or 0.0):.2f} s late they come closer than "
                    f"{safety_distance_m:g} m",
                )
            )
    return VerificationReport(
        tuple(violations), tuple(pairs), safety_distance_m, checks, tuple(tolerances)
    )


def _at(v: VerifyVehicle, t: float) -> tuple[float, float]:
    p = v.trajectory.positions(v.path, [t])
    return (float(p.east_m[0]), float(p.north_m[0]))


def _check_trajectory(v: VerifyVehicle) -> list[Violation]:
    out: list[Violation] = []
    tr, sp, ac = v.trajectory, v.aircraft.speed, v.aircraft.accel
    t, s, vel, a = tr.t_s, tr.s_m, tr.v_ms, tr.a_ms2
    if abs(t[0]) > 1e-9 or abs(s[0]) > POSITION_TOL_M:
        out.append(
            Violation(
                "trajectory",
                (v.id,),
                f"{v.id}: trajectory does not start at t = 0 "
                f"at the start point (t = {t[0]:.3f} s, s = {s[0]:.3f} m)",
                float(t[0]),
            )
        )
    if abs(s[-1] - v.path.length_m) > POSITION_TOL_M:
        out.append(
            Violation(
                "trajectory",
                (v.id,),
                f"{v.id}: trajectory ends at s = {s[-1]:.2f} m, "
                f"path length is {v.path.length_m:.2f} m",
                float(t[-1]),
            )
        )
    dt = np.diff(t)
    s_pred = s[:-1] + vel[:-1] * dt + 0.5 * a[:-1] * dt * dt
    v_pred = vel[:-1] + a[:-1] * dt
    bad = np.nonzero(
        (np.abs(s_pred - s[1:]) > CONSISTENCY_S_TOL_M + 1e-9 * np.abs(s[1:]))
        | (np.abs(v_pred - vel[1:]) > CONSISTENCY_V_TOL_MS)
    )[0]
    if len(bad):
        k = int(bad[0])
        out.append(
            Violation(
                "trajectory",
                (v.id,),
                f"{v.id}: s, v and a disagree with s'' = u "
                f"(eq. 8) at {len(bad)} knot(s), first at t = {t[k + 1]:.2f} s "
                f"(s {s[k + 1]:.3f} m, expected {s_pred[k]:.3f} m)",
                float(t[k + 1]),
                _at(v, float(t[k + 1])),
            )
        )
    speed_check: tuple[str, FloatArray, FloatArray, float, float, float, str] = (
        "speed", t, vel, sp.min_ms, sp.max_ms, SPEED_TOL_MS, "m/s"
    )
    if v.wind_en_ms != (0.0, 0.0):  # the airspeed that flies the ground velocity, densely
        t_dense = tr.times(0.1)
        heading = v.path.sample(tr.s_at(t_dense)).heading_rad
        need = airspeed_for_ms(tr.v_at(t_dense), heading, v.wind_en_ms)
        speed_check = ("airspeed", t_dense, need, sp.min_ms, sp.max_ms, SPEED_TOL_MS, "m/s")
    for kind, t_k, values, lo, hi, tol, unit in (
        speed_check,
        ("acceleration", t, a[:-1], ac.min_ms2, ac.max_ms2, ACCEL_TOL_MS2, "m/s^2"),
    ):
        outside = np.nonzero((values < lo - tol) | (values > hi + tol))[0]
        if len(outside):
            k = int(outside[np.argmax(np.maximum(lo - values[outside], values[outside] - hi))])
            out.append(
                Violation(
                    kind,
                    (v.id,),
                    f"{v.id}: {kind} {values[k]:.3f} {unit} outside "
                    f"[{lo:g}, {hi:g}] at t = {t_k[k]:.2f} s ({len(outside)} knot(s))",
                    float(t_k[k]),
                    _at(v, float(t_k[k])),
                )
            )
    return out


def _check_geometry(v: VerifyVehicle) -> list[Violation]:
    out: list[Violation] = []
    ac = v.aircraft
    ground = ground_turn_limits(
        ac.kappa_max_per_m, ac.sigma_max_per_m2, ac.speed.max_ms, math.hypot(*v.wind_en_ms)
    )
    k_max, s_max = ground.kappa_max, ground.sigma_max
    segs = v.path.segments
    starts = v.path.starts_m
    # the time each segment starts, so geometric violations also say when they are flown
    t_start = v.trajectory.time_at(starts)
    for n, seg in enumerate(segs):
        where = (seg.east0, seg.north0)
        when = float(t_start[n])
        peak = max(abs(seg.kappa0), abs(seg.kappa1))
        if peak > k_max * (1 + 1e-6) + 1e-12:
            out.append(
                Violation(
                    "curvature",
                    (v.id,),
                    f"{v.id}: segment {n} ({seg.kind}) reaches "
                    f"curvature {peak:.6f} 1/m > kappa_max {k_max:.6f} 1/m (radius "
                    f"{1 / peak:.1f} m) at s = {starts[n]:.1f} m (t = {when:.1f} s)",
                    when,
                    where,
                )
            )
        if abs(seg.sigma) > s_max * (1 + 1e-6) + 1e-15:
            out.append(
                Violation(
                    "sharpness",
                    (v.id,),
                    f"{v.id}: segment {n} ({seg.kind}) has "
                    f"sharpness {abs(seg.sigma):.3e} 1/m^2 > sigma_max {s_max:.3e} "
                    f"1/m^2 at s = {starts[n]:.1f} m (t = {when:.1f} s)",
                    when,
                    where,
                )
            )
    for n in range(len(segs) - 1):
        e, no, h, k = segs[n].end
        nxt = segs[n + 1]
        gap = math.hypot(nxt.east0 - e, nxt.north0 - no)
        dh = abs(math.remainder(nxt.heading0 - h, math.tau))
        dk = abs(nxt.kappa0 - k)
        if gap > POSITION_TOL_M or dh > HEADING_TOL_RAD or dk > 1e-6 + 1e-4 * k_max:
            out.append(
                Violation(
                    "continuity",
                    (v.id,),
                    f"{v.id}: join {n}->{n + 1} at s = "
                    f"{starts[n + 1]:.1f} m is not smooth (gap {gap:.3f} m, heading "
                    f"jump {math.degrees(dh):.3f} deg, curvature jump {dk:.2e} 1/m; "
                    f"t = {float(t_start[n + 1]):.1f} s)",
                    float(t_start[n + 1]),
                    (e, no),
                )
            )
    return out


def _check_zones(
    v: VerifyVehicle, zones: Sequence[Zone], polygons: list[shapely.Polygon]
) -> list[Violation]:
    out: list[Violation] = []
    if not zones:
        return out
    samples = v.path.sample_spacing(1.0)
    line = shapely.LineString(samples.xy)
    for zone, poly in zip(zones, polygons, strict=True):
        core = poly.buffer(-0.01)
        if core.is_empty or not line.intersects(core):
            continue
        inside = shapely.contains_xy(core, samples.east_m, samples.north_m)
        if inside.any():
            k = int(np.nonzero(inside)[0][0])
            s_in = float(samples.s_m[k])
            place = (float(samples.east_m[k]), float(samples.north_m[k]))
        else:  # a chord between samples clips the zone: locate the clipped piece
            piece = line.intersection(core)
            pt = piece.representative_point()
            place = (float(pt.x), float(pt.y))
            s_in = float(line.project(pt))
        t_in = float(v.trajectory.time_at([s_in])[0])
        depth = float(shapely.distance(poly.exterior, shapely.Point(place)))
        out.append(
            Violation(
                "zone",
                (v.id,),
                f"{v.id}: path enters zone {zone.id} at s = "
                f"{s_in:.1f} m (t = {t_in:.1f} s, E {place[0]:.1f} m, N "
                f"{place[1]:.1f} m, {depth:.2f} m inside)",
                t_in,
                place,
            )
        )
    return out
