"""The start-time tolerance search (timing.tolerance) against a brute-force reference.

The reference below is written from the definition alone, in plain numpy: each flight sampled
every step (clipped at its arrival), the 3-D distance of every sample of a to every sample of b,
so every start-time offset (b later by m - n steps compares a's sample m with b's sample n) is
checked at once; the tolerance is one step short of the smallest failing |offset| (+ tried
before -), the whole search range if none fails, and inf when the altitudes differ by R_safe or
more or the paths' 5 m polylines stay R_safe plus the sampling and chord slack apart. The search
under test prunes with a broad phase, balls over runs of samples and an index band; none of that
may change a single pair.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.timing import tolerance
from clotho_mission.timing.tolerance import start_time_tolerance
from clotho_mission.timing.trajectory import Trajectory, constant_speed, integrate_zoh

R_SAFE = 20.0


@pytest.fixture(params=["default", 1])
def blocks(request, monkeypatch):
    """The search's blocks of ball pairs as shipped, and one pair a block (where it stops early
    matters most): the answer must not depend on them."""
    if request.param != "default":
        monkeypatch.setattr(tolerance, "BALL_PAIRS_PER_BLOCK", request.param)


def _reference(flights, safety, max_offset_s, step_s):
    out = {}
    n_shift = int(round(max_offset_s / step_s))
    for i in range(len(flights)):
        for j in range(i + 1, len(flights)):
            (a, pa, ta, za), (b, pb, tb, zb) = flights[i], flights[j]
            va, vb = float(np.max(np.abs(ta.v_ms))), float(np.max(np.abs(tb.v_ms)))
            dz = abs(za - zb)
            la = shapely.LineString(pa.sample_spacing(5.0).xy)
            lb = shapely.LineString(pb.sample_spacing(5.0).xy)
            slack = 0.5 * (va + vb) * step_s + 2.5
            if dz >= safety or shapely.distance(la, lb) >= safety + slack:
                out[(a, b)] = (math.inf, None)
                continue
            xa = ta.positions(
                pa, np.minimum(np.arange(0, ta.arrival_s + step_s, step_s), ta.arrival_s)
            ).xy
            xb = tb.positions(
                pb, np.minimum(np.arange(0, tb.arrival_s + step_s, step_s), tb.arrival_s)
            ).xy
            dx = xa[:, None, 0] - xb[None, :, 0]
            dy = xa[:, None, 1] - xb[None, :, 1]
            dist = np.sqrt(dx * dx + dy * dy + dz * dz)  # (samples of a, samples of b)
            offset = np.arange(len(xa))[:, None] - np.arange(len(xb))[None, :]
            failing = set(offset[dist < safety + 0.5 * (va + vb) * step_s].tolist())
            tol, crit = n_shift * step_s, None
            for k in range(n_shift + 1):
                hit = next((s for s in ((k, -k) if k else (0,)) if s in failing), None)
                if hit is not None:
                    tol, crit = max(k - 1, 0) * step_s, hit * step_s
                    break
            out[(a, b)] = (tol, crit)
    return out


def _check(flights, max_offset_s, step_s):
    got = {
        (t.a, t.b): (t.tolerance_s, t.critical_offset_s)
        for t in start_time_tolerance(flights, R_SAFE, max_offset_s=max_offset_s, step_s=step_s)
    }
    ref = _reference(flights, R_SAFE, max_offset_s, step_s)
    assert got == ref
    return ref


def _line(e, n, heading, length):
    return Path.from_segments([Segment.line(e, n, heading, length)])


def _varying_speed(length_m, v0, rng):
    """A ZOH trajectory that speeds up and slows down (14-26 m/s) until it covers ``length_m``."""
    dt = 1.0
    u = rng.choice([-0.5, 0.0, 0.5], 400)
    v = v0
    for k in range(len(u)):  # keep the speed in bounds
        if not 14.0 <= v + u[k] * dt <= 26.0:
            u[k] = 0.0
        v += u[k] * dt
    s, v = integrate_zoh(dt, 0.0, v0, u)
    t = np.arange(len(s)) * dt
    j = int(np.nonzero(s >= length_m)[0][0])
    # end exactly at the path's end on the interval that crosses it
    tau = (
        2
        * (length_m - s[j - 1])
        / (v[j - 1] + math.sqrt(v[j - 1] ** 2 + 2 * u[j - 1] * (length_m - s[j - 1])))
    )
    return Trajectory(
        np.append(t[:j], t[j - 1] + tau),
        np.append(s[:j], length_m),
        np.append(v[:j], v[j - 1] + u[j - 1] * tau),
        np.append(u[:j], u[j - 1]),
    )


def _random_fleet(seed, n=9):
    """Lines and arcs in a 1.2 km box at three altitudes, at varying speeds."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        e, no = rng.uniform(0.0, 1200.0, 2)
        h = rng.uniform(-math.pi, math.pi)
        segs = [Segment.line(e, no, h, float(rng.uniform(300.0, 900.0)))]
        end = segs[-1].end
        segs.append(Segment.arc(end[0], end[1], end[2], float(rng.choice([-1, 1]) / 250.0), 300.0))
        p = Path.from_segments(segs)
        traj = _varying_speed(p.length_m, float(rng.uniform(15.0, 25.0)), rng)
        out.append((f"v{k}", p, traj, float(rng.choice([100.0, 108.0, 130.0]))))
    return out


@pytest.mark.parametrize(("seed", "step_s"), [(0, 0.1), (1, 0.05), (5, 0.1), (7, 0.05)])
def test_random_fleets_match_the_brute_force_reference(seed, step_s):
    ref = _check(_random_fleet(seed), max_offset_s=10.0, step_s=step_s)
    finite = [v for v in ref.values() if math.isfinite(v[0])]
    assert any(crit is not None for _, crit in finite)  # some pairs do lose R_safe at some offset
    assert any(math.isinf(v[0]) for v in ref.values())  # and some never come near


def test_hand_made_pairs_match_the_brute_force_reference(blocks):
    v = 20.0
    flights = [
        # crossing at the origin, b 8 s behind a: only offsets near -8 s bring them together
        ("late", _line(-1000.0, 0.0, 0.0, 2000.0), constant_speed(2000.0, v), 100.0),
        (
            "cross8",
            _line(0.0, -1000.0 - 8 * v, math.pi / 2, 1800.0),
            constant_speed(1800.0, v),
            105.0,
        ),
        # crossing the first 15 s behind it: no offset within the 10 s searched
        (
            "cross15",
            _line(300.0, -1000.0 - 15 * v - 300.0, math.pi / 2, 2000.0),
            constant_speed(2000.0, v),
            100.0,
        ),
        # the same line as "late", 100 m behind it: lost when it starts 4-5 s early
        ("trail", _line(-1100.0, 0.0, 0.0, 2000.0), constant_speed(2000.0, v), 110.0),
        # head-on on the same line: they meet whatever the offset (tolerance 0)
        ("headon", _line(1000.0, 0.0, math.pi, 2000.0), constant_speed(2000.0, v), 100.0),
        # 23.5 m beside "late" for 1 km: paths close enough to search, no offset loses R_safe
        ("beside", _line(-500.0, 23.5, 0.0, 1000.0), constant_speed(1000.0, v), 100.0),
        # 24.3 m beside it, just within the 24.5 m the polylines are searched within
        ("edge", _line(-500.0, -24.3, 0.0, 1000.0), constant_speed(1000.0, v), 100.0),
        # far away: inf
        ("far", _line(0.0, 5000.0, 0.0, 1000.0), constant_speed(1000.0, v), 100.0),
    ]
    ref = _check(flights, max_offset_s=10.0, step_s=0.1)
    tol = {k: t for k, (t, _) in ref.items()}
    crit = {k: c for k, (_, c) in ref.items()}
    # the reference itself says what the pairs were built for
    assert 5.0 < tol[("late", "cross8")] < 8.0 and crit[("late", "cross8")] < -5.0
    assert tol[("late", "cross15")] == pytest.approx(10.0) and crit[("late", "cross15")] is None
    assert 3.0 < tol[("late", "trail")] < 5.0
    assert tol[("late", "headon")] == 0.0 and crit[("late", "headon")] == 0.0
    assert tol[("late", "beside")] == pytest.approx(10.0) and crit[("late", "beside")] is None
    assert tol[("late", "edge")] == pytest.approx(10.0) and crit[("late", "edge")] is None
    assert math.isinf(tol[("late", "far")])


def test_a_long_search_range_matches_the_reference():
    # offsets up to 40 s (several times the length of a ball of samples): the pair that crosses
    # 15 s apart is found at its large offset
    v = 20.0
    flights = [
        ("a", _line(-1000.0, 0.0, 0.0, 2000.0), constant_speed(2000.0, v), 100.0),
        (
            "b",
            _line(300.0, -1300.0 - 15 * v, math.pi / 2, 2000.0),
            constant_speed(2000.0, 18.0),
            100.0,
        ),
        ("c", _line(-1000.0, -40.0, 0.1, 2000.0), constant_speed(2000.0, 23.0), 100.0),
    ]
    ref = _check(flights, max_offset_s=40.0, step_s=0.1)
    assert 10.0 < ref[("a", "b")][0] < 40.0


def test_paths_ending_just_short_of_each_other_match_the_reference():
    # b starts on a's line 21.995 m beyond a's goal: within the 22 m limit (R_safe + half a
    # step at 40 m/s) only for a's last sample and b's first, i.e. only with b exactly a's flight
    # time (5 s) late
    flights = [
        ("a", _line(-100.0, 0.0, 0.0, 100.0), constant_speed(100.0, 20.0), 100.0),
        ("b", _line(21.995, 0.0, 0.0, 500.0), constant_speed(500.0, 20.0), 100.0),
        # and c 24.3 m beyond it: its polyline within the 24.5 m searched, no sample within 22 m
        ("c", _line(24.3, 0.0, 0.0, 500.0), constant_speed(500.0, 20.0), 100.0),
    ]
    ref = _check(flights, max_offset_s=10.0, step_s=0.1)
    assert ref[("a", "b")] == (pytest.approx(4.9), pytest.approx(5.0))
    assert ref[("a", "c")] == (pytest.approx(10.0), None)
    _check(flights, max_offset_s=5.0, step_s=0.1)  # the one failing offset is the search's last
    _check(flights, max_offset_s=4.9, step_s=0.1)  # and just beyond it


@pytest.mark.parametrize("seed", [0, 1])
def test_conflicts_at_the_edge_of_the_search_range_match_the_reference(seed, blocks):
    # random close pairs, each searched up to exactly the first offset that loses R_safe and
    # one step less: where the search's band of offsets and its balls of samples end
    rng = np.random.default_rng(seed)
    step = 0.1
    edges = 0
    for _ in range(120):
        flights = []
        for k in range(2):
            e, no = rng.uniform(0.0, 200.0, 2)
            segs = [
                Segment.line(
                    e, no, rng.uniform(-math.pi, math.pi), float(rng.uniform(200.0, 500.0))
                )
            ]
            end = segs[-1].end
            segs.append(
                Segment.arc(end[0], end[1], end[2], float(rng.choice([-1, 1]) / 200.0), 200.0)
            )
            p = Path.from_segments(segs)
            flights.append(
                (
                    f"v{k}",
                    p,
                    constant_speed(p.length_m, float(rng.uniform(14.0, 26.0))),
                    float(rng.uniform(0.0, 19.0)),
                )
            )
        ((_, crit),) = _reference(flights, R_SAFE, 30.0, step).values()
        if crit is None or crit == 0.0:
            continue
        edges += 1
        k = abs(crit) / step
        _check(flights, max_offset_s=k * step, step_s=step)
        _check(flights, max_offset_s=(k - 1) * step, step_s=step)
    assert edges >= 20


def _loop_pair(lag, v=20.0, r=100.0):
    """a flies east along y = 0; b crosses its line northwards ``lag`` s before a, loops round
    (radius r) and crosses back southwards ``lag`` s after a: the mirror image."""
    d = (2 * lag * v + 2 * r - math.pi * r) / 2  # b's time between its crossings: 2 r / v + 2 lag
    y0 = -(50 - lag) * v
    segs = [Segment.line(0.0, y0, math.pi / 2, -y0 + d)]
    end = segs[-1].end
    segs.append(Segment.arc(end[0], end[1], end[2], -1 / r, math.pi * r))
    end = segs[-1].end
    segs.append(Segment.line(end[0], end[1], end[2], d + 500.0))
    b = Path.from_segments(segs)
    return [
        ("a", _line(-1000.0, 0.0, 0.0, 2000.0), constant_speed(2000.0, v), 100.0),
        ("b", b, constant_speed(b.length_m, v), 100.0),
    ]


@pytest.mark.parametrize("lag", [3.0 + 0.013 * k for k in range(4)])
def test_a_tie_between_both_directions_reports_b_late_as_the_reference_does(lag, blocks):
    # the offsets +k and -k fail alike, and +k (b late) is the one reported
    a, b = _loop_pair(lag)
    ab = _check([a, b], max_offset_s=10.0, step_s=0.1)[("a", "b")]
    ba = _check([b, a], max_offset_s=10.0, step_s=0.1)[("b", "a")]
    assert ab == ba and ab[1] is not None and ab[1] > 0  # a tie, both ways round


@pytest.mark.parametrize("fleet", ["random0", "random1", "loops"])
def test_dense_separation_matches_a_fine_brute_force_minimum(fleet):
    # timing.verify.separation (a coarse grid, then its candidates refined 100 times finer, all
    # of a pair's candidates sampled at once) against every pair sampled every 0.4 ms: the
    # minimum distance, when and where. "loops": two pairs that come within R_safe twice, about
    # equally close (several refined candidates, the minimum in the second)
    from clotho_mission.timing.verify import separation

    if fleet == "loops":
        (a, b), (c, d) = _loop_pair(0.4), _loop_pair(0.45, r=90.0)
        c, d = ("c", c[1], c[2], 100.0), ("d", d[1], d[2], 100.0)
        flights = [a, b, c, d]
    else:
        flights = _random_fleet(int(fleet[-1]), n=7)
    got = {(p.a, p.b): p for p in separation(flights, R_SAFE)}
    assert len(got) == len(flights) * (len(flights) - 1) // 2
    for i in range(len(flights)):
        for j in range(i + 1, len(flights)):
            (a, pa, ta, za), (b, pb, tb, zb) = flights[i], flights[j]
            t_lim = min(ta.arrival_s, tb.arrival_s)  # compared while both fly, ends included
            t = np.append(np.arange(0.0, t_lim, 0.0004), t_lim)
            xa, xb = ta.positions(pa, t).xy, tb.positions(pb, t).xy
            d = np.sqrt(np.sum((xa - xb) ** 2, axis=1) + (za - zb) ** 2)
            k = int(np.argmin(d))
            p = got[(a, b)]
            assert p.min_m == pytest.approx(float(d[k]), abs=1e-4)
            if 0.0 < t[k] < t_lim - 1.0:  # an interior minimum
                assert p.t_s == pytest.approx(float(t[k]), abs=0.05)
                mid = 0.5 * (xa[k] + xb[k])
                assert p.place_en_m == pytest.approx((float(mid[0]), float(mid[1])), abs=1.5)
