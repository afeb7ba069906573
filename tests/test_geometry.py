"""Turn primitives (Procedure 1) and path primitives: the geometry every flight path is built from."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from clotho_mission.geometry.limits import G0, TurnLimits, bank_from_kappa, turn_limits
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.geometry.turns import make_turn, wrap_angle

# The paper's aircraft: R = 260 m at 25 m/s, roll rate 10 deg/s (our choice, the paper gives none).
LIMITS = turn_limits(speed_ms=25.0, bank_rate_max_deg_s=10.0, min_turn_radius_m=260.0)
# l = 0 exactly when the heading change equals kappa^2 / sigma.
BALANCED_TURN = LIMITS.kappa_max**2 / LIMITS.sigma_max

TURNS_DEG = [0.5, 3.0, math.degrees(BALANCED_TURN), 20.0, 45.0, 90.0, 135.0, 170.0, 179.0]
HEADINGS = [0.0, 0.7, -2.4, math.pi]


def _cases():
    for turn in TURNS_DEG:
        for sign in (1.0, -1.0):
            for h in HEADINGS:
                yield h, h + sign * math.radians(turn)


CASES = list(_cases())


def _distance_to_line(points, heading):
    """Signed distance of points from the line through the origin with the given heading."""
    return -points[..., 0] * math.sin(heading) + points[..., 1] * math.cos(heading)


def _dense(turn, n=4001):
    path = Path(turn.segments)
    return path, path.sample(np.linspace(0.0, path.length_m, n))


def test_sharpness_is_per_metre_of_arc():
    # sigma = g phi_dot sec^2(phi) / v^3 (the paper's eq. 4 divided once more by v)
    bank = bank_from_kappa(1 / 260.0, 25.0)
    expected = G0 * math.radians(10.0) / math.cos(bank) ** 2 / 25.0**3
    assert LIMITS.sigma_max == pytest.approx(expected, rel=1e-12)
    assert LIMITS.kappa_max == pytest.approx(1 / 260.0, rel=1e-12)


def test_bank_angle_form_matches_eq3():
    limits = turn_limits(speed_ms=20.0, bank_rate_max_deg_s=15.0, bank_max_deg=30.0)
    assert limits.kappa_max == pytest.approx(G0 * math.tan(math.radians(30)) / 400.0, rel=1e-12)


@pytest.mark.parametrize(("h_in", "h_out"), CASES)
def test_turn_is_tangent_to_both_routes(h_in, h_out):
    turn = make_turn(h_in, h_out, LIMITS)
    path = Path(turn.segments)
    start_e, start_n, start_h = path.start_pose
    end_e, end_n, end_h = path.end_pose
    scale = max(1.0, turn.offset_m)
    # entry on the incoming route through Q, exit on the outgoing one, headings along them
    assert abs(_distance_to_line(np.array([start_e, start_n]), h_in)) < 1e-9 * scale
    assert abs(_distance_to_line(np.array([end_e, end_n]), h_out)) < 1e-9 * scale
    assert np.hypot(start_e - turn.entry[0], start_n - turn.entry[1]) < 1e-9 * scale
    assert np.hypot(end_e - turn.exit[0], end_n - turn.exit[1]) < 1e-9 * scale
    assert wrap_angle(start_h - h_in) == pytest.approx(0.0, abs=1e-12)
    # the heading change is exact
    assert wrap_angle(end_h - start_h) == pytest.approx(wrap_angle(h_out - h_in), abs=1e-9)
    # T_in lies before Q on the incoming route, T_out after Q on the outgoing one
    assert np.dot(turn.entry, [math.cos(h_in), math.sin(h_in)]) < 0
    assert np.dot(turn.exit, [math.cos(h_out), math.sin(h_out)]) > 0


@pytest.mark.parametrize(("h_in", "h_out"), CASES)
def test_turn_respects_curvature_and_sharpness_and_is_continuous(h_in, h_out):
    turn = make_turn(h_in, h_out, LIMITS)
    _, samples = _dense(turn)
    kappa = samples.curvature_per_m
    assert np.max(np.abs(kappa)) <= LIMITS.kappa_max * (1 + 1e-12)
    ds = np.diff(samples.s_m)
    assert np.max(np.abs(np.diff(kappa) / ds)) <= LIMITS.sigma_max * (1 + 1e-9)
    for seg in turn.segments:
        assert abs(seg.sigma) <= LIMITS.sigma_max * (1 + 1e-12)
    # curvature starts and ends at zero and is continuous across every junction
    assert turn.segments[0].kappa0 == 0.0
    assert abs(turn.segments[-1].kappa1) < 1e-15
    for a, b in zip(turn.segments[:-1], turn.segments[1:]):
        assert a.kappa1 == pytest.approx(b.kappa0, abs=1e-15)
        e, n, h, _ = a.end
        assert math.hypot(e - b.east0, n - b.north0) < 1e-9
        assert wrap_angle(h - b.heading0) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("h_in", "h_out"), CASES)
def test_turn_is_symmetric_about_the_bisector(h_in, h_out):
    turn = make_turn(h_in, h_out, LIMITS)
    path, samples = _dense(turn, n=1001)
    u_in = np.array([math.cos(h_in), math.sin(h_in)])
    u_out = np.array([math.cos(h_out), math.sin(h_out)])
    axis = (u_out - u_in) / np.linalg.norm(u_out - u_in)
    xy = samples.xy
    mirrored = 2.0 * (xy @ axis)[:, None] * axis[None, :] - xy
    reverse = path.sample(path.length_m - samples.s_m).xy
    assert np.max(np.hypot(*(mirrored - reverse).T)) < 1e-7 * max(1.0, turn.offset_m)


def test_three_cases_of_procedure_1_have_the_closed_form_length():
    k, s = LIMITS.kappa_max, LIMITS.sigma_max
    wide = make_turn(0.0, math.radians(90), LIMITS)  # l > 0: arc between full clothoids
    assert wide.arc_length_m > 0
    assert [seg.kind for seg in wide.segments] == ["clothoid", "arc", "clothoid"]
    assert wide.length_m == pytest.approx(math.radians(90) / k + k / s, rel=1e-12)
    assert Path(wide.segments).length_m == pytest.approx(wide.length_m, rel=1e-12)
    assert wide.peak_curvature == pytest.approx(k, rel=1e-12)

    balanced = make_turn(0.0, BALANCED_TURN, LIMITS)  # l = 0: kappa_max reached at the middle
    assert balanced.arc_length_m == pytest.approx(0.0, abs=1e-9)
    assert balanced.length_m == pytest.approx(2 * k / s, rel=1e-9)
    assert balanced.peak_curvature == pytest.approx(k, rel=1e-9)

    narrow = make_turn(0.0, -math.radians(3), LIMITS)  # l < 0: clothoids below kappa_max
    assert narrow.arc_length_m < 0
    assert [seg.kind for seg in narrow.segments] == ["clothoid", "clothoid"]
    assert narrow.length_m == pytest.approx(2 * math.sqrt(math.radians(3) / s), rel=1e-12)
    assert narrow.peak_curvature < k


def test_turn_direction_follows_the_sign_of_the_heading_change():
    left = make_turn(0.0, math.radians(60), LIMITS)
    right = make_turn(0.0, -math.radians(60), LIMITS)
    assert all(seg.kappa0 >= 0 and seg.kappa1 >= -1e-15 for seg in left.segments)
    assert all(seg.kappa0 <= 0 and seg.kappa1 <= 1e-15 for seg in right.segments)
    # mirror images about the incoming route
    (le, ln), (re, rn) = left.exit, right.exit
    assert le == pytest.approx(re) and ln == pytest.approx(-rn)


def test_parallel_or_reversing_routes_are_refused():
    with pytest.raises(ValueError):
        make_turn(1.0, 1.0, LIMITS)
    with pytest.raises(ValueError):
        make_turn(0.0, math.pi, LIMITS)


@pytest.mark.parametrize(
    "segment",
    [
        Segment.clothoid(10.0, -5.0, 0.3, 0.0, 2e-4, 120.0),
        Segment.clothoid(0.0, 0.0, 2.0, 1 / 260, -1.1e-4, 35.0),
        Segment.clothoid(0.0, 0.0, -1.0, -0.002, -3e-5, 300.0),
        Segment.arc(5.0, 5.0, 1.0, -1 / 150, 400.0),
        Segment.line(1.0, 2.0, 2.5, 77.0),
    ],
)
def test_closed_form_positions_match_numerical_integration(segment):
    for s in (0.0, 0.37 * segment.length_m, segment.length_m):

        def heading(z):
            return segment.heading0 + segment.kappa0 * z + 0.5 * segment.sigma * z * z

        x = quad(lambda z: math.cos(heading(z)), 0, s, epsabs=1e-13, epsrel=1e-13)[0]
        y = quad(lambda z: math.sin(heading(z)), 0, s, epsabs=1e-13, epsrel=1e-13)[0]
        ((e, n),) = segment.position_at(np.array([s]))
        assert e == pytest.approx(segment.east0 + x, abs=1e-9)
        assert n == pytest.approx(segment.north0 + y, abs=1e-9)


def test_path_sampling_spacing_and_junctions():
    turn = make_turn(math.radians(45), math.radians(100), LIMITS)
    start = Segment.line(-1000.0, -1000.0, math.radians(45), 0.0)
    lead_in = Segment.line(
        turn.segments[0].east0 - 500 * math.cos(math.radians(45)),
        turn.segments[0].north0 - 500 * math.sin(math.radians(45)),
        math.radians(45),
        500.0,
    )
    e, n, h, _ = turn.segments[-1].end
    path = Path.from_segments([start, lead_in, *turn.segments, Segment.line(e, n, h, 300.0)])
    assert len(path.segments) == 5  # the zero-length line is dropped
    assert path.length_m == pytest.approx(800.0 + turn.length_m, rel=1e-12)
    samples = path.sample_spacing(5.0)
    assert samples.s_m[0] == 0.0 and samples.s_m[-1] == pytest.approx(path.length_m)
    assert np.max(np.diff(samples.s_m)) <= 5.0 + 1e-9
    # positions advance by no more than the arc length between samples, and nearly by it
    chord = np.hypot(np.diff(samples.east_m), np.diff(samples.north_m))
    assert np.all(chord <= np.diff(samples.s_m) + 1e-9)
    assert np.all(chord >= np.diff(samples.s_m) * (1 - 1e-4))
    # junction positions agree from both sides
    for s0 in path.starts_m[1:]:
        before, after = path.sample([s0 - 1e-7, s0]).xy
        assert np.hypot(*(after - before)) < 2e-7


def test_segment_round_trips_through_its_dict():
    seg = Segment.clothoid(1.5, -2.25, 0.125, 0.001, -2e-5, 42.0)
    assert Segment.from_dict(seg.to_dict()) == seg


def test_turn_limits_reject_nonsense():
    with pytest.raises(ValueError):
        TurnLimits(kappa_max=0.0, sigma_max=1e-4)
    with pytest.raises(ValueError):
        turn_limits(speed_ms=25.0, bank_rate_max_deg_s=10.0)
