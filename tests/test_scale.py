"""Scale: the seeded corridor fleets, and the spatial-index checks against all-pairs ones.

Every indexed search here (timing.pairs, timing.verify.separation with a reach, the start-time
tolerance's broad phase, safety.search, placement's broad phase) must find exactly what the check
over every pair finds; the references are the all-pairs code paths or brute force written here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import yaml

from clotho_mission.geometry.limits import turn_limits
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.proximity import separation_m
from clotho_mission.geometry.segments import Segment
from clotho_mission.safety.footprint import annulus
from clotho_mission.safety.occupancy import Occupancy, TimedPhase, Volume
from clotho_mission.safety.search import search_approaches
from clotho_mission.safety.separation import (
    losses,
    per_phase_minimum,
    whole_flight_separation,
)
from clotho_mission.scenario.loader import load_scenario
from clotho_mission.synthetic.corridors import CorridorLayout, aircraft_limits, corridor_fleet
from clotho_mission.timing.pairs import near_pairs
from clotho_mission.timing.tolerance import start_time_tolerance
from clotho_mission.timing.trajectory import constant_speed
from clotho_mission.timing.verify import separation


def test_same_seed_gives_the_same_fleet_and_another_seed_another():
    a, b, c = corridor_fleet(300, seed=4), corridor_fleet(300, seed=4), corridor_fleet(300, seed=5)
    assert a.vehicles == b.vehicles and a.zones == b.zones
    assert a.vehicles != c.vehicles
    assert len(a.vehicles) == 300 and len({v.id for v in a.vehicles}) == 300


@pytest.mark.parametrize("n", [100, 1000])
def test_corridor_fleet_is_a_scenario_the_loader_reads_back(tmp_path, n):
    sc = corridor_fleet(n, seed=2)
    target = tmp_path / "fleet.yaml"
    target.write_text(yaml.safe_dump(sc.echo, sort_keys=False))
    back = load_scenario(target)
    assert back.vehicles == sc.vehicles
    assert back.zones == sc.zones
    assert back.deconfliction == sc.deconfliction


def test_corridor_fleet_starts_and_goals_are_clear_and_spread():
    sc = corridor_fleet(1000, seed=3)
    starts = np.array([(v.start.east_m, v.start.north_m, v.altitude_m) for v in sc.vehicles])
    # no two aircraft start within two loiter diameters at the same altitude
    for alt in np.unique(starts[:, 2]):
        xy = starts[starts[:, 2] == alt][:, :2]
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert d.min() > 200.0
    zones = shapely.union_all([shapely.Polygon(z.exterior) for z in sc.zones])
    for v in sc.vehicles:
        for p in (v.start, v.goal):
            assert not zones.contains(shapely.Point(p.east_m, p.north_m))
    assert len({v.altitude_m for v in sc.vehicles}) == CorridorLayout().layers


def test_corridor_aircraft_limits_match_the_geometry_stage():
    lay = CorridorLayout()
    mine = aircraft_limits(lay)
    ref = turn_limits(
        speed_ms=lay.speed.max_ms,
        bank_rate_max_deg_s=lay.bank_rate_max_deg_s,
        min_turn_radius_m=lay.min_turn_radius_m,
    )
    assert mine.kappa_max_per_m == pytest.approx(ref.kappa_max, rel=1e-12)
    assert mine.sigma_max_per_m2 == pytest.approx(ref.sigma_max, rel=1e-12)


def _random_paths(rng: np.random.Generator, n: int, box_m: float = 1500.0) -> list[Path]:
    """Straight lines and arcs in a box: paths that cross, touch and miss."""
    out = []
    for _ in range(n):
        e, no = rng.uniform(0.0, box_m, 2)
        h = rng.uniform(-math.pi, math.pi)
        segs = [Segment.line(e, no, h, float(rng.uniform(200.0, 900.0)))]
        end = segs[-1].end
        segs.append(Segment.arc(end[0], end[1], end[2], float(rng.choice([-1, 1]) / 300.0), 300.0))
        out.append(Path.from_segments(segs))
    return out


def _min_distance(a: Path, b: Path, dz: float) -> float:
    """3-D distance of two paths at constant altitudes: shapely's exact polyline distance on
    0.5 m samples (within millimetres of the curves)."""
    la = shapely.LineString(a.sample_spacing(0.5).xy)
    lb = shapely.LineString(b.sample_spacing(0.5).xy)
    return math.hypot(float(shapely.distance(la, lb)), dz)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_near_pairs_keeps_every_pair_of_paths_within_reach(seed):
    rng = np.random.default_rng(seed)
    paths = _random_paths(rng, 25)
    alts = rng.choice([100.0, 110.0, 150.0], len(paths))
    reach = 30.0
    found = near_pairs(paths, list(alts), reach)
    for i in range(len(paths)):
        for j in range(i + 1, len(paths)):
            d = _min_distance(paths[i], paths[j], alts[i] - alts[j])
            if d <= reach:
                assert (i, j) in found, (i, j, d)
            if (i, j) in found:
                # kept only when two pieces (35 m of path, radius <= 20 m) come within reach
                assert d <= reach + 2 * 20.0 + 1e-6


def _random_fleet(seed: int, n: int = 20):
    rng = np.random.default_rng(seed)
    paths = _random_paths(rng, n, box_m=1000.0)
    items = []
    for k, p in enumerate(paths):
        traj = constant_speed(p.length_m, float(rng.uniform(14.0, 24.0)))
        items.append((f"v{k}", p, traj, float(rng.choice([100.0, 112.0, 140.0]))))
    return items


@pytest.mark.parametrize("seed", [3, 4])
def test_indexed_separation_finds_the_pairs_the_all_pairs_check_finds(seed):
    items = _random_fleet(seed)
    every = separation(items, 20.0)
    for reach in (20.0, 60.0, 200.0):
        indexed = separation(items, 20.0, reach_m=reach)
        within = [p for p in every if p.min_m <= reach]
        got = {(p.a, p.b): p for p in indexed}
        for p in within:  # the same pairs, bit for bit
            assert got[(p.a, p.b)] == p
        # nothing listed that the all-pairs check does not list alike
        all_by = {(p.a, p.b): p for p in every}
        assert all(all_by[k] == p for k, p in got.items())
    assert any(p.min_m < 60.0 for p in every)  # the fleets do have close pairs


def _tolerance_all_pairs(items, safety, max_offset_s, step_s):
    """The start-time tolerance by brute force: every pair, every shift, every sample."""
    out = {}
    for i in range(len(items)):
        for j in range(i + 1, len(items)):
            (a, pa, ta, za), (b, pb, tb, zb) = items[i], items[j]
            dz = abs(za - zb)
            xa = ta.positions(
                pa, np.minimum(np.arange(0, ta.arrival_s + step_s, step_s), ta.arrival_s)
            ).xy
            xb = tb.positions(
                pb, np.minimum(np.arange(0, tb.arrival_s + step_s, step_s), tb.arrival_s)
            ).xy
            va, vb = float(np.max(ta.v_ms)), float(np.max(tb.v_ms))
            limit = safety + 0.5 * (va + vb) * step_s
            tol, crit = max_offset_s, None
            n_shift = int(round(max_offset_s / step_s))
            if (
                dz >= safety
                or _min_distance(pa, pb, 0.0) >= safety + 0.5 * (va + vb) * step_s + 2.5
            ):
                out[(a, b)] = (math.inf, None)
                continue
            for k in range(n_shift + 1):
                hit = None
                for shift in (k, -k) if k else (0,):
                    if shift >= 0:
                        u, w = xa[shift:], xb[: max(len(xa) - shift, 0)]
                    else:
                        u, w = xa[: max(len(xb) + shift, 0)], xb[-shift:]
                    m = min(len(u), len(w))
                    if m and separation_m(u[:m], w[:m], dz, 0.0).min() < limit:
                        hit = shift
                        break
                if hit is not None:
                    tol, crit = max(k - 1, 0) * step_s, hit * step_s
                    break
            out[(a, b)] = (tol, crit)
    return out


def test_tolerance_broad_phase_changes_no_pair():
    items = _random_fleet(5, n=14)
    got = {
        (t.a, t.b): (t.tolerance_s, t.critical_offset_s)
        for t in start_time_tolerance(items, 20.0, max_offset_s=6.0, step_s=0.1)
    }
    ref = _tolerance_all_pairs(items, 20.0, 6.0, 0.1)
    assert got.keys() == ref.keys()
    finite = [k for k in ref if math.isfinite(ref[k][0])]
    assert finite  # some pairs do come close
    for k in ref:
        assert got[k][0] == pytest.approx(ref[k][0], abs=1e-9), k
        assert (
            got[k][1] == pytest.approx(ref[k][1], abs=1e-9)
            if ref[k][1] is not None
            else got[k][1] is None
        )


def _random_occupancies(seed: int, n: int = 14) -> list[Occupancy]:
    """Aircraft on straight tracks (route, a run-in with 3 alternatives before t = 0), holds and
    end loiters as annuli, some takeoffs (advisory), at a few altitudes: everything in 2 km."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        vid = f"a{k}"
        e0, n0 = rng.uniform(0, 2000, 2)
        h = rng.uniform(-math.pi, math.pi)
        v = rng.uniform(15, 24)
        up = float(rng.choice([100.0, 110.0, 135.0]))
        arrival = float(rng.uniform(60, 120))
        t = np.arange(0.0, arrival, 0.1)
        route = TimedPhase(
            vid, "route", t,
            (e0 + v * t * math.cos(h))[None, :], (n0 + v * t * math.sin(h))[None, :],
            np.full((1, len(t)), up), np.ones((1, len(t)), dtype=bool),
        )  # fmt: skip
        tr = np.arange(-30.0, 0.05, 0.1)
        offs = np.array([-40.0, 0.0, 40.0])[:, None]
        runin = TimedPhase(
            vid, "run-in", tr,
            e0 + v * tr[None, :] * math.cos(h) - offs * math.sin(h),
            n0 + v * tr[None, :] * math.sin(h) + offs * math.cos(h) * (tr[None, :] / -30.0),
            np.full((3, len(tr)), up + 10.0), rng.random((3, len(tr))) > 0.1,
        )  # fmt: skip
        hold_c = (e0 - 400 * math.cos(h), n0 - 400 * math.sin(h))
        end_c = (e0 + v * arrival * math.cos(h) + 80, n0 + v * arrival * math.sin(h))
        volumes = [
            Volume(vid, "hold", (annulus(*hold_c, 80.0, 16.0),), up + 5, up + 15, -math.inf, -30.0),
            Volume(
                vid, "end loiter", (annulus(*end_c, 80.0, 16.0),), up - 5, up + 5, arrival, math.inf
            ),
        ]
        if k % 4 == 0:
            volumes.append(
                Volume(
                    vid,
                    "takeoff",
                    (annulus(*hold_c, 0.0, 100.0),),
                    0.0,
                    up + 10,
                    -math.inf,
                    -30.0,
                    True,
                )
            )
        out.append(Occupancy(vid, (runin, route), tuple(volumes)))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_indexed_whole_flight_search_finds_what_every_pair_finds(seed):
    occ = _random_occupancies(seed)
    every = whole_flight_separation(occ)
    found = search_approaches(occ, 20.0)
    assert per_phase_minimum(found) == per_phase_minimum(every)
    assert losses(found, 20.0) == losses(every, 20.0)
    advice = [a for a in every if a.advisory and a.min_m < 20.0]
    assert [a for a in found if a.advisory and a.min_m < 20.0] == advice
    non_adv = min(a.min_m for a in every if not a.advisory)
    assert min(a.min_m for a in found if not a.advisory) == non_adv
    # every approach found is one the all-pairs check lists, in the same order
    pos = {(a.a, a.phase_a, a.b, a.phase_b): k for k, a in enumerate(every)}
    keys = [pos[(a.a, a.phase_a, a.b, a.phase_b)] for a in found]
    assert keys == sorted(keys)
    assert all(every[k] == a for k, a in zip(keys, found, strict=True))


def test_random_occupancies_have_losses_and_advice_to_find():
    """The fleets above are not trivially separated (else the comparison proves little)."""
    every = [a for s in range(4) for a in whole_flight_separation(_random_occupancies(s))]
    assert losses(every, 20.0)
    assert any(a.advisory and a.min_m < 20.0 for a in every)


def test_scale_suite_reports_every_stage_and_a_separated_fleet():
    from clotho_mission.bench import BenchOptions, run_suites

    (table, growth) = run_suites(["scale"], BenchOptions(repeat=1, sizes=(8, 16)))["scale"]
    assert [r["aircraft"] for r in table.rows] == [8, 16]
    for row in table.rows:
        assert row["verified"] and row["violations"] == 0
        assert row["min_sep_m"] >= 20.0 and row["whole_flight_min_m"] >= 20.0
        assert all(row[f"{s}_s"] > 0 for s in ("planning", "deconfliction", "verification", "write"))
        assert row["files"] == 2 * row["aircraft"] + 2  # fleet_plan.json, fleet.geojson, 2 each
        # CPU per stage (what an idle machine takes): the stages' sum is within the whole run's
        stage_cpu = [row[f"{s}_cpu_s"] for s in ("planning", "deconfliction", "missions",
                                                  "verification", "write")]  # fmt: skip
        assert all(c > 0 for c in stage_cpu) and sum(stage_cpu) <= row["cpu_s"] + 0.05
        assert row["peak_mib"] > 0
    stages = {r["stage"] for r in growth.rows}
    assert stages >= {"planning", "deconfliction", "write", "total", "deconfliction_cpu", "cpu"}
    assert all(r["exponent"] is not None for r in growth.rows)


@pytest.mark.parametrize("buffer_s", [0.0, 2.0])
def test_conflict_episodes_cover_exactly_the_times_a_brute_force_finds(buffer_s):
    """find_episodes (a coarse pass, then the k-d tree) against every circle centre and every
    path sample compared directly: the same check times are hit, and each hit time's samples
    inside a circle lie inside that time's forbidden interval."""
    from clotho_mission.timing.conflicts import PathIndex, find_episodes

    rng = np.random.default_rng(11)
    paths = _random_paths(rng, 12, box_m=800.0)
    me = paths[0]
    index = PathIndex.build(me, 0.5)
    times = np.arange(0.0, 120.0, 0.09)
    radius = 22.0
    checked = 0
    for other in paths[1:]:
        traj = constant_speed(other.length_m, 17.0)
        eps = find_episodes(
            index, "o", other, traj, radius_m=radius, check_times_s=times, time_buffer_s=buffer_s
        )
        t0, t1 = traj.t_s[0] - buffer_s, traj.t_s[-1] + buffer_s
        t = times[(times >= t0) & (times <= t1)]
        offs = np.linspace(-buffer_s, buffer_s, 15) if buffer_s else np.zeros(1)
        when = np.clip(t[:, None] + offs[None, :], traj.t_s[0], traj.t_s[-1])
        xy = traj.positions(other, when.ravel()).xy.reshape(len(t), len(offs), 2)
        d = np.linalg.norm(xy[:, :, None, :] - index.xy[None, None, ::4, :], axis=3)
        inside = (d < radius - 0.3).any(axis=1)  # (T, samples/4), clear of the rounding edge
        got: dict[float, tuple[float, float]] = {}
        for e in eps:  # one time may be in two episodes (two pieces of the path)
            for x, s1, s2 in zip(e.t_s, e.s1_m, e.s2_m, strict=True):
                lo, hi = got.get(round(float(x), 6), (math.inf, -math.inf))
                got[round(float(x), 6)] = (min(lo, s1), max(hi, s2))
        for k in np.nonzero(inside.any(axis=1))[0]:
            key = round(float(t[k]), 6)
            assert key in got, (key,)
            s_in = index.s_m[::4][inside[k]]
            assert got[key][0] <= s_in.min() and s_in.max() <= got[key][1]
            checked += 1
        far = (d > radius + 1.5).all(axis=(1, 2))  # samples are 2 m apart here
        assert not any(round(float(x), 6) in got for x in t[far])
    assert checked > 50
