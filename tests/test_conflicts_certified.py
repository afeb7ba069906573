"""The certified circle search of :mod:`clotho_mission.timing.conflicts` finds exactly what the
pair search it replaced finds.

The pair search (``CERTIFY_STEP_M = None``) compares every circle centre with every sample of i's
path through the k-d tree; it is the reference here. The certified search tabulates the other's
path, settles most circles from the table and compares only the samples near each circle's edge
with the centre. On straight, curved, trailing, grazing, tangent and looping encounters, with
and without the start-time sweep, the episodes must be the same arrays, bit for bit; so must
whole deconflictions of a small fleet with trailing aircraft. The one-run linking of rows must
give the union-find's episodes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.scenario.model import AccelLimits, DeconflictionSettings, SpeedLimits
from clotho_mission.timing import TimingVehicle, conflicts, deconflict
from clotho_mission.timing.conflicts import PathIndex, find_episodes
from clotho_mission.timing.trajectory import constant_speed

RADIUS_M = 22.0


def _line(e: float, n: float, h: float, length: float) -> Path:
    return Path.from_segments([Segment.line(e, n, h, length)])


def _me() -> Path:
    """i's path: a straight run, a 300 m turn, and a straight run again."""
    segs = [Segment.line(0.0, 0.0, 0.0, 1500.0)]
    segs.append(Segment.arc(*segs[-1].end[:3], 1.0 / 300.0, 400.0))
    segs.append(Segment.line(*segs[-1].end[:3], 1200.0))
    return Path.from_segments(segs)


def _others(seed: int) -> list[Path]:
    rng = np.random.default_rng(seed)
    out = [
        _line(400.0, 0.0, 0.0, 1500.0),  # trailing on the same line
        _line(-300.0, 0.7, 0.002, 1700.0),  # trailing, slightly tilted
        _line(0.0, RADIUS_M - 0.8, 0.0, 1400.0),  # parallel, just inside the radius
        _line(0.0, RADIUS_M + 0.2, 0.0, 1400.0),  # parallel, grazing just outside
        _line(700.0, -800.0, math.pi / 2, 1600.0),  # a square crossing
        _line(200.0, -60.0, 0.06, 1500.0),  # a shallow crossing
    ]
    # a circle that crosses i's path twice (two runs per check time)
    out.append(Path.from_segments([Segment.arc(900.0, -15.0, 0.0, 1.0 / 30.0, 2 * math.pi * 30.0)]))
    for _ in range(6):  # lines and arcs in the box, crossing, touching and missing
        e, n = rng.uniform(-200.0, 1800.0), rng.uniform(-400.0, 900.0)
        segs = [Segment.line(e, n, float(rng.uniform(-math.pi, math.pi)), 600.0)]
        k = float(rng.choice([-1.0, 1.0])) / float(rng.uniform(40.0, 400.0))
        segs.append(Segment.arc(*segs[-1].end[:3], k, 500.0))
        out.append(Path.from_segments(segs))
    return out


def _episodes(monkeypatch, step_m, index, other, buffer_s):
    monkeypatch.setattr(conflicts, "CERTIFY_STEP_M", step_m)  # None: the pair search
    traj = constant_speed(other.length_m, 17.0)
    times = np.arange(0.0, 260.0, 0.08)
    return find_episodes(
        index, "o", other, traj, radius_m=RADIUS_M, check_times_s=times, time_buffer_s=buffer_s
    )


def _same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert (x.other, x.index) == (y.other, y.index)
        for f in ("t_s", "s1_m", "s2_m"):
            assert np.array_equal(getattr(x, f), getattr(y, f)), f


class _Counts:
    """How many circle centres the search saw, how many it settled one by one
    (``_centre_sets``) and how many of those it left to the pair search."""

    def __init__(self, monkeypatch):
        self.centres = self.one_by_one = self.unsettled = 0
        circle_runs, centre_sets = conflicts._circle_runs, conflicts._centre_sets

        def runs(index, other_path, sigma, k, radius_m):
            self.centres += len(sigma)
            return circle_runs(index, other_path, sigma, k, radius_m)

        def sets(samples_xy, tab, sel, xy, radius_m):
            first, last, ok = centre_sets(samples_xy, tab, sel, xy, radius_m)
            self.one_by_one += len(sel)
            self.unsettled += int((~ok).sum())
            return first, last, ok

        monkeypatch.setattr(conflicts, "_circle_runs", runs)
        monkeypatch.setattr(conflicts, "_centre_sets", sets)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("buffer_s", [0.0, 2.0])
@pytest.mark.parametrize("sweep", [True, False], ids=["sweep-rows", "circle-by-circle"])
def test_certified_search_finds_the_episodes_of_the_pair_search(monkeypatch, seed, buffer_s, sweep):
    index = PathIndex.build(_me(), 0.5)
    found = 0
    for number, other in enumerate(_others(seed)):
        want = _episodes(monkeypatch, None, index, other, buffer_s)
        found += len(want)
        for step_m in (2.0, 4.0, 8.0):
            with monkeypatch.context() as m:
                m.setattr(conflicts, "SWEEP_ROWS", sweep)
                counts = _Counts(m)
                got = _episodes(m, step_m, index, other, buffer_s)
            _same(want, got)
            # the certified search settles nearly every circle of a trailing encounter itself
            # (else this would compare the pair search with itself)
            if number in (0, 1):
                assert counts.centres > 500
                assert counts.unsettled < 0.15 * counts.centres
                if sweep and buffer_s > 0:
                    # and most rows of the sweep from the table alone, without a circle's test
                    assert counts.one_by_one < 0.3 * counts.centres
    assert found >= 8


@pytest.mark.parametrize(
    "other",
    [
        _line(400.0, 0.0, 0.0, 1500.0),  # trailing on the same line
        _line(0.0, RADIUS_M - 0.5, 0.0, 1400.0),  # parallel, grazing: no sample 1 m inside
        _line(0.0, RADIUS_M - 3.0, 0.0, 1400.0),  # parallel, nearly tangent: a wide band
    ],
    ids=["trailing", "grazing", "tangent"],
)
@pytest.mark.parametrize("buffer_s", [0.0, 2.0])
def test_certified_search_settles_round_speeds_and_grazing_circles(monkeypatch, other, buffer_s):
    """At 18 m/s every 0.25 s a quarter of the centres sit on odd arc lengths (halfway between
    table points on the multiples of 2 m), and a circle grazing i's path has no inner run: the
    search must still settle nearly all of them, and find what the pair search finds."""
    index = PathIndex.build(_me(), 0.5)
    traj = constant_speed(other.length_m, 18.0)
    times = np.arange(0.0, 120.0, 0.25)

    def episodes(m, step_m):
        m.setattr(conflicts, "CERTIFY_STEP_M", step_m)
        return find_episodes(
            index, "o", other, traj, radius_m=RADIUS_M, check_times_s=times,
            time_buffer_s=buffer_s,
        )  # fmt: skip

    want = episodes(monkeypatch, None)
    for sweep in (True, False):
        with monkeypatch.context() as m:
            m.setattr(conflicts, "SWEEP_ROWS", sweep)
            counts = _Counts(m)
            got = episodes(m, 2.0)
        assert len(want) >= 1 and counts.centres > 200
        _same(want, got)
        assert counts.unsettled < 0.02 * counts.centres


def test_sweep_rows_allow_for_gaps_at_the_joins_of_the_others_path(monkeypatch):
    """A path whose pieces do not meet (its second piece starts 6 m back along the lane): a
    centre just past the join is farther from its table point than their arc lengths say, and
    can reach past the row's last circle; the rows near it must still be what the pair search
    finds."""
    index = PathIndex.build(_me(), 0.5)
    first = Segment.line(400.0, 0.0, 0.0, 600.0)
    jumped = Path.from_segments([first, Segment.line(994.0, 0.0, 0.0, 800.0)])
    assert conflicts.circle_sets.join_gaps_m(jumped) == pytest.approx(6.0)
    for buffer_s in (2.0, 0.7):
        want = _episodes(monkeypatch, None, index, jumped, buffer_s)
        got = _episodes(monkeypatch, 2.0, index, jumped, buffer_s)
        assert len(want) >= 1
        _same(want, got)


def test_one_run_rows_link_as_the_union_find_links():
    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(1, 40))
        hit_index = np.cumsum(rng.choice([1, 1, 1, 2], size=n))
        lo = np.cumsum(rng.uniform(-3.0, 3.0, size=n)) + 100.0
        lo = np.round(lo * 2.0) / 2.0  # on a 0.5 m grid: exact ties happen
        hi = lo + np.round(rng.uniform(0.0, 6.0, size=n) * 2.0) / 2.0
        t = hit_index * 0.08
        rows = np.arange(n)
        fast = conflicts._link_runs("o", t, hit_index, rows, lo, hi)
        ref = conflicts._link_union_find("o", t, hit_index, rows, lo, hi)
        _same(ref, fast)


def _fleet() -> list[TimingVehicle]:
    """Trains of three on two lanes (each aircraft faster than the one ahead), a crossing lane."""
    speed = SpeedLimits(10.5, 25.0, 18.0)
    accel = AccelLimits(-0.35, 0.9)
    out = []
    for lane, north in enumerate((0.0, 250.0)):
        for car in range(3):
            back = car * 500.0 + 37.0 * lane
            segs = [Segment.line(-back, north + 3.0 * car, 0.004 * (car - 1), 2600.0 + back)]
            segs.append(Segment.arc(*segs[-1].end[:3], 1.0 / 400.0, 200.0))
            out.append(
                TimingVehicle(f"L{lane}{car}", Path.from_segments(segs), 100.0, speed, accel)
            )
    for car in range(3):
        out.append(
            TimingVehicle(
                f"X{car}", _line(1200.0, -700.0 - 600.0 * car, math.pi / 2, 1700.0), 100.0,
                speed, accel,
            )
        )  # fmt: skip
    return out


def test_deconfliction_with_the_certified_search_is_the_pair_searchs(monkeypatch):
    assert conflicts.CERTIFY_STEP_M is not None
    vehicles = _fleet()
    settings = DeconflictionSettings(
        safety_distance_m=20.0, priority=tuple(v.id for v in vehicles), arrival="cruise"
    )
    got = deconflict(vehicles, settings)  # the default: the certified search
    monkeypatch.setattr(conflicts, "CERTIFY_STEP_M", None)
    want = deconflict(vehicles, settings)
    assert sum(len(v.conflicts) for v in want.vehicles) >= 6
    assert got.min_separation_m == want.min_separation_m
    for a, b in zip(want.vehicles, got.vehicles, strict=True):
        assert np.array_equal(a.trajectory.t_s, b.trajectory.t_s)
        assert np.array_equal(a.trajectory.s_m, b.trajectory.s_m)
        assert a.conflicts == b.conflicts
