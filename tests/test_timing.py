"""Time deconfliction (paper section 4): trajectories, conflicts, the speed MILP/MIQP and fallbacks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.errors import DeconflictionError
from clotho_mission.geometry.limits import turn_limits
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.geometry.turns import make_turn
from clotho_mission.scenario.model import AccelLimits, DeconflictionSettings, SpeedLimits
from clotho_mission.timing import (
    TimingVehicle,
    Trajectory,
    constant_speed,
    deconflict,
    reference_plan,
    separation,
)
from clotho_mission.timing.conflicts import PathIndex, find_episodes
from clotho_mission.timing.trajectory import integrate_zoh, truncate_at_arrival

SPEED = SpeedLimits(min_ms=5.0, max_ms=25.0, cruise_ms=18.0)
ACCEL = AccelLimits(min_ms2=-10.0, max_ms2=10.0)
R_SAFE = 20.0


def line(east: float, north: float, heading_deg: float, length: float) -> Path:
    return Path((Segment.line(east, north, math.radians(heading_deg), length),))


def vehicle(
    vid: str, path: Path, altitude: float = 100.0, speed=SPEED, accel=ACCEL
) -> TimingVehicle:
    return TimingVehicle(vid, path, altitude, speed, accel)


def settings(*priority: str, **kw) -> DeconflictionSettings:
    return DeconflictionSettings(safety_distance_m=R_SAFE, priority=priority, **kw)


def dense_min(fleet, timing) -> float:
    items = [
        (v.id, v.path, timing.vehicle(v.id).trajectory, timing.vehicle(v.id).altitude_m)
        for v in fleet
    ]
    return min(p.min_m for p in separation(items, R_SAFE, max_step_s=0.01))


# -- trajectories ------------------------------------------------------------------------------


def test_zoh_trajectory_is_exact_between_knots():
    u = np.array([1.0, -2.0, 0.5, 0.0])
    s, v = integrate_zoh(1.0, 0.0, 10.0, u)
    traj = Trajectory(np.arange(5.0), s, v, np.concatenate([u, [0.0]]))
    t = np.array([0.25, 1.5, 2.75, 3.5])
    ss, vv, aa = traj.state_at(t)
    # closed form of s'' = u piecewise
    assert vv[0] == pytest.approx(10.25)
    assert ss[0] == pytest.approx(10 * 0.25 + 0.5 * 0.25**2)
    assert aa.tolist() == [1.0, -2.0, 0.5, 0.0]
    assert traj.time_at(ss) == pytest.approx(t, abs=1e-9)
    fine = traj.resampled(0.1)
    assert np.max(np.diff(fine.t_s)) <= 0.1 + 1e-12
    assert fine.state_at(t)[0] == pytest.approx(ss, abs=1e-9)


def test_truncate_cuts_at_the_exact_arrival():
    s, v = integrate_zoh(1.0, 0.0, 10.0, np.zeros(20))
    traj = truncate_at_arrival(np.arange(21.0), s, v, np.zeros(21), 95.0)
    assert traj.arrival_s == pytest.approx(9.5)
    assert traj.s_m[-1] == 95.0


def test_simultaneous_reference_uses_the_longest_path_at_cruise():
    ref = reference_plan({"a": 1800.0, "b": 900.0}, {"a": SPEED, "b": SPEED}, "simultaneous")
    assert ref.common_arrival_s == pytest.approx(100.0)
    assert ref.speeds_ms["b"] == pytest.approx(9.0)
    assert ref.arrivals_s["b"] == pytest.approx(100.0)
    cruise = reference_plan({"a": 1800.0, "b": 900.0}, {"a": SPEED, "b": SPEED}, "cruise")
    assert cruise.speeds_ms == {"a": 18.0, "b": 18.0}


def test_no_common_arrival_is_explained():
    ref = reference_plan(
        {"long": 5000.0, "short": 200.0}, {"long": SPEED, "short": SPEED}, "simultaneous"
    )
    assert ref.common_arrival_s is None
    assert ref.speeds_ms["short"] == SPEED.min_ms
    assert any("short: no common arrival time is possible" in n for n in ref.notes)


# -- conflicts ---------------------------------------------------------------------------------


def test_a_path_that_meets_the_circle_twice_gives_two_episodes():
    limits = turn_limits(speed_ms=25.0, bank_rate_max_deg_s=10.0, min_turn_radius_m=260.0)
    # east along y = 0, a U-turn made of two 90 deg turns, back west further north
    t1 = make_turn(0.0, math.pi / 2, limits)
    t2 = make_turn(math.pi / 2, math.pi, limits)
    q1 = (1000.0, 0.0)
    q2 = (1000.0, 800.0)
    segs = [Segment.line(0.0, 0.0, 0.0, q1[0] - t1.offset_m)]
    segs += t1.placed_at(*q1)
    segs += [Segment.line(q1[0], t1.offset_m, math.pi / 2, 800.0 - t1.offset_m - t2.offset_m)]
    segs += t2.placed_at(*q2)
    segs += [Segment.line(q2[0] - t2.offset_m, q2[1], math.pi, 800.0)]
    path_i = Path.from_segments(segs)
    # the other aircraft flies north across both legs at x = 500
    path_j = line(500.0, -200.0, 90.0, 1400.0)
    traj_j = constant_speed(1400.0, 18.0)
    episodes = find_episodes(
        PathIndex.build(path_i),
        "j",
        path_j,
        traj_j,
        radius_m=22.0,
        check_times_s=np.arange(0.0, 80.0, 0.05),
    )
    assert len(episodes) == 2
    first, second = episodes
    assert first.window_s[1] < second.window_s[0]
    # the forbidden intervals sit around x = 500 on each leg and contain the true crossings
    assert first.s_range_m[0] < 500.0 < first.s_range_m[1]
    s_cross = path_i.length_m - 800.0 + (q2[0] - t2.offset_m - 500.0)
    assert second.s_range_m[0] < s_cross < second.s_range_m[1]


# -- deconfliction -----------------------------------------------------------------------------


def crossing_pair():
    # both reach the crossing (0, 0) at t = 1000 / 18 s when flying their references
    return [
        vehicle("lead", line(-1000.0, 0.0, 0.0, 2000.0)),
        vehicle("wing", line(0.0, -1000.0, 90.0, 2000.0)),
    ]


def test_crossing_pair_is_separated_by_a_speed_change_and_tracks_its_reference_after():
    fleet = crossing_pair()
    timing = deconflict(fleet, settings("lead", "wing"))
    lead, wing = timing.vehicle("lead"), timing.vehicle("wing")
    assert lead.status == "reference" and not lead.conflicts
    assert len(wing.conflicts) == 1 and wing.conflicts[0].other == "lead"
    assert wing.conflicts[0].choice in ("ahead", "behind")
    assert dense_min(fleet, timing) >= R_SAFE
    tr = wing.trajectory
    s_ref = lambda t: wing.reference_speed_ms * t  # noqa: E731
    # it had to leave its reference to pass: its speed changes around the conflict...
    assert np.ptp(tr.v_ms) > 0.5
    window_end = wing.conflicts[0].window_s[1]
    # ...and is back on it well before the goal and arrives on time
    late = np.linspace(window_end + 40.0, tr.arrival_s - 1.0, 50)
    assert np.max(np.abs(tr.s_at(late) - s_ref(late))) < 0.5
    early = np.linspace(0.0, 20.0, 20)
    assert np.max(np.abs(tr.s_at(early) - s_ref(early))) < 2.0
    assert wing.arrival_s == pytest.approx(wing.reference_arrival_s, abs=0.5)
    assert timing.min_separation_m >= R_SAFE


def test_speed_and_acceleration_bounds_are_respected():
    tight_v = SpeedLimits(min_ms=16.0, max_ms=20.0, cruise_ms=18.0)
    tight_a = AccelLimits(min_ms2=-0.3, max_ms2=0.2)
    fleet = [
        vehicle("lead", line(-1000.0, 0.0, 0.0, 2000.0), speed=tight_v, accel=tight_a),
        vehicle("wing", line(0.0, -1000.0, 90.0, 2000.0), speed=tight_v, accel=tight_a),
        vehicle("third", line(-700.0, -700.0, 45.0, 2000.0), speed=tight_v, accel=tight_a),
    ]
    timing = deconflict(fleet, settings("lead", "wing", "third"))
    assert dense_min(fleet, timing) >= R_SAFE
    for v in timing.vehicles:
        tr = v.trajectory
        assert tr.v_ms.min() >= tight_v.min_ms - 1e-6 and tr.v_ms.max() <= tight_v.max_ms + 1e-6
        assert tr.a_ms2.min() >= tight_a.min_ms2 - 1e-6 and tr.a_ms2.max() <= tight_a.max_ms2 + 1e-6
        # the profile is eq. (8) itself
        dt = np.diff(tr.t_s)
        assert tr.s_m[1:] == pytest.approx(
            tr.s_m[:-1] + tr.v_ms[:-1] * dt + 0.5 * tr.a_ms2[:-1] * dt**2, abs=1e-6
        )


def head_on_pair(**kw):
    return [
        vehicle("east", line(0.0, 0.0, 0.0, 2000.0), **kw),
        vehicle("west", line(2200.0, 0.0, 180.0, 2200.0), **kw),
    ]


def test_head_on_pair_names_the_pair_time_place_and_fallbacks():
    with pytest.raises(DeconflictionError) as caught:
        deconflict(head_on_pair(), settings("east", "west"))
    text = str(caught.value)
    # the first failure leads: the pair, when and where their references meet
    assert text.startswith("west and east cannot be separated by speed: they meet at t = 64.")
    assert "near E 1048 m, N 0 m" in text
    # then every fallback tried: the given order, the order by path length, no layers offered
    assert "given priority [east, west]: west and east cannot be separated" in text
    assert "priority by path length [west, east]: east and west cannot be separated" in text
    assert "altitude layers: none offered" in text


def test_head_on_pair_is_solved_by_altitude_layers_when_offered():
    fleet = head_on_pair()
    timing = deconflict(fleet, settings("east", "west", altitude_layers_m=(100.0, 130.0)))
    assert timing.strategy == "altitude layers"
    assert [a.strategy for a in timing.attempts] == [
        "given priority",
        "priority by path length",
        "altitude layers",
    ]
    assert [a.ok for a in timing.attempts] == [False, False, True]
    assert sorted(timing.altitudes_m.values()) == [100.0, 130.0]
    assert dense_min(fleet, timing) >= R_SAFE


def test_other_priority_order_is_tried_when_the_given_one_fails():
    # 'rigid' cannot change its speed, so it cannot yield; the given order makes it yield, the
    # order by path length (longest first) lets 'free' yield instead
    fixed = SpeedLimits(min_ms=17.999, max_ms=18.0, cruise_ms=18.0)
    fleet = [
        vehicle("free", line(-1000.0, 0.0, 0.0, 2000.0)),
        vehicle("rigid", line(0.0, -1000.0, 90.0, 2400.0), speed=fixed),
    ]
    timing = deconflict(fleet, settings("free", "rigid", arrival="cruise"))
    assert timing.strategy == "priority by path length"
    assert timing.priority == ("rigid", "free")
    first = timing.attempts[0]
    assert not first.ok and "rigid and free cannot be separated by speed" in first.message
    assert timing.vehicle("rigid").status == "reference"
    assert dense_min(fleet, timing) >= R_SAFE


def test_altitude_separated_pairs_do_not_conflict():
    fleet = crossing_pair()
    fleet[1] = vehicle("wing", fleet[1].path, altitude=125.0)
    timing = deconflict(fleet, settings("lead", "wing"))
    assert timing.vehicle("wing").status == "reference"
    assert not timing.vehicle("wing").conflicts
    assert dense_min(fleet, timing) >= R_SAFE
    # closer in altitude than R_safe: still a conflict, with the smaller horizontal radius
    fleet[1] = vehicle("wing", fleet[1].path, altitude=112.0)
    timing = deconflict(fleet, settings("lead", "wing"))
    assert timing.vehicle("wing").conflicts
    assert dense_min(fleet, timing) >= R_SAFE


# -- time limits -------------------------------------------------------------------------------


def _patch_solve(monkeypatch, reason):
    """Every solve's real result reported as stopped at the time limit with ``reason``."""
    from dataclasses import replace

    from clotho_mission.timing import optimize

    real = optimize.milp.solve
    monkeypatch.setattr(
        optimize.milp,
        "solve",
        lambda *a, **k: replace(real(*a, **k), reason=reason, detail="time limit (test)"),
    )


def test_time_limit_with_a_solution_is_reported_as_such(monkeypatch):
    from ortools.math_opt.python import mathopt

    _patch_solve(monkeypatch, mathopt.TerminationReason.FEASIBLE)
    fleet = crossing_pair()
    timing = deconflict(fleet, settings("lead", "wing"))
    assert timing.vehicle("wing").status == "feasible (time limit)"
    assert dense_min(fleet, timing) >= R_SAFE


def test_time_limit_without_a_solution_is_a_clear_error(monkeypatch):
    from ortools.math_opt.python import mathopt

    _patch_solve(monkeypatch, mathopt.TerminationReason.NO_SOLUTION_FOUND)
    with pytest.raises(DeconflictionError) as caught:
        deconflict(crossing_pair(), settings("lead", "wing", time_limit_s=3.0))
    assert "wing: time limit of 3 s hit before any separated speed profile was found" in str(
        caught.value
    )
