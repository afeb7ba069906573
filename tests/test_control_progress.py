"""Progress along the planned path: exact on known geometry, and a path that crosses itself does
not snap the estimate to the other pass (the windowed search)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.control import progress
from clotho_mission.geo.frame import EnuFrame
from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.scenario.model import Origin
from clotho_mission.timing.trajectory import constant_speed

R = 100.0


def crossing_path() -> Path:
    """East 300 m, a 270-degree left turn of radius 100 m, then south through the first line:
    the point (200, 0) is passed at s = 200 and again at s = 300 + 1.5 pi R + 100."""
    first = Segment.line(0.0, 0.0, 0.0, 300.0)
    arc = Segment.arc(300.0, 0.0, 0.0, 1.0 / R, 1.5 * math.pi * R)
    e, n, h, _ = arc.end
    last = Segment.line(e, n, h, 300.0)
    return Path.from_segments([first, arc, last])


SECOND_PASS = 300.0 + 1.5 * math.pi * R + 100.0


def test_the_path_really_crosses_itself():
    path = crossing_path()
    p = path.sample([200.0, SECOND_PASS])
    assert p.east_m[0] == pytest.approx(200.0) and p.north_m[0] == pytest.approx(0.0, abs=1e-9)
    assert p.east_m[1] == pytest.approx(200.0, abs=1e-6)
    assert p.north_m[1] == pytest.approx(0.0, abs=1e-6)


def test_progress_on_a_line_and_an_arc_is_the_arc_length():
    track = progress.PathTrack.from_path(crossing_path())
    # on the line, 3 m left of it
    p = progress.estimate(track, 120.0, 3.0, 110.0)
    assert p.s_m[0] == pytest.approx(120.0, abs=1e-9)
    assert p.offset_m[0] == pytest.approx(3.0, abs=1e-9)
    assert (p.tangent_e[0], p.tangent_n[0]) == pytest.approx((1.0, 0.0))
    # on the arc: 60 degrees round from its start, 5 m outside the circle
    a = math.radians(60.0)
    e = 300.0 + (R + 5.0) * math.sin(a)
    n = R - (R + 5.0) * math.cos(a)
    p = progress.estimate(track, e, n, 300.0 + R * a - 20.0)
    assert p.s_m[0] == pytest.approx(300.0 + R * a, abs=0.01)  # chord error of 2 m steps: 5 mm
    assert p.offset_m[0] == pytest.approx(5.0, abs=0.01)


def test_at_the_crossing_the_estimate_stays_on_the_pass_being_flown():
    track = progress.PathTrack.from_path(crossing_path())
    first = progress.estimate(track, 201.0, 0.5, 190.0)
    second = progress.estimate(track, 200.5, 1.0, SECOND_PASS - 8.0)
    assert first.s_m[0] == pytest.approx(201.0, abs=0.01)
    assert second.s_m[0] == pytest.approx(SECOND_PASS - 1.0, abs=0.01)
    # a global search would be ambiguous here; the windowed one follows a whole flight
    s = np.arange(0.0, crossing_path().length_m, 7.0)
    pts = crossing_path().sample(s)
    est = 0.0
    out = []
    for e, n in zip(pts.east_m, pts.north_m):
        est = float(progress.estimate(track, e + 1.0, n - 1.0, est).s_m[0])
        out.append(est)
    assert np.max(np.abs(np.array(out) - s)) < 2.0
    assert np.all(np.diff(out) > 0)


def test_many_runs_at_once_match_one_at_a_time():
    track = progress.PathTrack.from_path(crossing_path())
    e = np.array([50.0, 201.0, 200.5, 350.0])
    n = np.array([2.0, 0.5, 1.0, 60.0])
    prev = np.array([40.0, 190.0, SECOND_PASS - 8.0, 360.0])
    together = progress.estimate(track, e, n, prev).s_m
    alone = [float(progress.estimate(track, e[i], n[i], prev[i]).s_m[0]) for i in range(4)]
    assert together == pytest.approx(alone)


def test_latitude_longitude_go_through_the_frame():
    frame = EnuFrame(Origin(41.1155, 14.1781, 50.0))
    track = progress.PathTrack.from_path(crossing_path())
    lat, lon, h = frame.to_geodetic(150.0, -2.0, 100.0)
    p = progress.estimate_latlon(track, frame, float(lat), float(lon), 140.0, float(h))
    assert p.s_m[0] == pytest.approx(150.0, abs=1e-6)
    assert p.offset_m[0] == pytest.approx(2.0, abs=1e-6)


def test_schedule_error_is_positive_when_behind():
    traj = constant_speed(1000.0, 20.0)
    assert progress.schedule_error_m(traj, 10.0, 180.0) == pytest.approx(20.0)
    assert progress.schedule_error_m(traj, 10.0, 230.0) == pytest.approx(-30.0)
