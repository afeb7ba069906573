"""The flight metrics of the SITL harness on tracks whose answers are known (no binary needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sitl_harness import (
    closest_approach,
    first_passage,
    instance_ports,
    min_pairwise_distance,
    non_loopback_listeners,
    polyline_distance,
)


def test_cross_track_of_an_offset_track_is_the_offset() -> None:
    path = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]])
    track = np.array([[100.0, 7.0], [500.0, -7.0], [993.0, 500.0], [1000.0, 1000.0]])
    np.testing.assert_allclose(polyline_distance(track, path), [7.0, 7.0, 7.0, 0.0], atol=1e-9)


def test_cross_track_beyond_the_ends_is_the_distance_to_the_end_point() -> None:
    path = np.array([[0.0, 0.0], [100.0, 0.0]])
    np.testing.assert_allclose(polyline_distance(np.array([[-30.0, 40.0]]), path), [50.0])


def test_min_pairwise_distance_of_crossing_tracks() -> None:
    # two aircraft at 20 m/s cross the origin 2 s apart: closest approach 40/sqrt(2) m at t = 1 s
    t = np.linspace(-50.0, 50.0, 1001)
    a = np.column_stack([20.0 * t, np.zeros_like(t), np.full_like(t, 100.0)])
    b = np.column_stack([np.zeros_like(t), 20.0 * (t - 2.0), np.full_like(t, 100.0)])
    d, when, pair = min_pairwise_distance([(t, a), (t, b)], step_s=0.01)
    assert d == pytest.approx(40.0 / np.sqrt(2.0), abs=0.05)
    assert when == pytest.approx(1.0, abs=0.02)
    assert pair == (0, 1)


def test_min_pairwise_distance_uses_only_the_common_time_span() -> None:
    t1 = np.array([0.0, 10.0])
    t2 = np.array([5.0, 20.0])
    far = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    near_later = np.array([[100.0, 0.0, 0.0], [100.0, 0.0, 0.0]])
    d, when, _ = min_pairwise_distance([(t1, far), (t2, near_later)], step_s=0.5)
    assert d == pytest.approx(100.0)
    assert 5.0 <= when <= 10.0
    with pytest.raises(ValueError):
        min_pairwise_distance([(np.array([0.0, 1.0]), far), (np.array([2.0, 3.0]), far)])


def test_closest_approach_time_and_distance() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    xy = np.column_stack([10.0 * t, np.full_like(t, 3.0)])
    when, d = closest_approach(t, xy, (40.0, 0.0))
    assert (when, d) == (4.0, 3.0)


def test_instances_use_distinct_ports() -> None:
    ports = [p for i in range(4) for p in instance_ports(i).values()]
    assert len(ports) == len(set(ports))


def test_wildcard_listeners_are_reported_and_loopback_ones_are_not(tmp_path: Path) -> None:
    header = "  sl  local_address rem_address   st tx_queue rx_queue\n"
    (tmp_path / "tcp").write_text(
        header
        + "   0: 0100007F:1680 00000000:0000 0A 0 0\n"  # 127.0.0.1:5760 listening
        + "   1: 00000000:1682 00000000:0000 0A 0 0\n"  # 0.0.0.0:5762 listening
        + "   2: 00000000:1683 0100007F:9C40 01 0 0\n"  # 0.0.0.0:5763 established, not listening
        + "   3: 00000000:0016 00000000:0000 0A 0 0\n"  # 0.0.0.0:22, not one of ours
    )
    (tmp_path / "udp").write_text(header + "   0: 0101A8C0:157D 00000000:0000 07 0 0\n")
    found = non_loopback_listeners([5760, 5762, 5763, 5501], proc_net=tmp_path)
    assert found == ["tcp 0.0.0.0:5762", "udp 192.168.1.1:5501"]


def test_first_passage_is_the_arrival_not_a_later_closer_pass_of_a_loiter_tangent_there() -> None:
    # 16 m/s east through B = (0, 0) 5 m off to the north, then round a 320 m circle tangent at B
    # that brings it back over B itself 126 s later: the arrival is the first pass, at t = 0
    t = np.arange(-20.0, 140.0, 0.1)
    east = np.where(t < 0.0, 16.0 * t, 320.0 * np.sin(16.0 * t / 320.0))
    north = np.where(t < 0.0, 5.0, 5.0 - 320.0 * (1.0 - np.cos(16.0 * t / 320.0)))
    xy = np.column_stack([east, north])
    xy[t > 120.0] -= [0.0, 5.0]  # the later lap, right over B
    when, distance = first_passage(t, xy, (0.0, 0.0), capture_m=80.0)
    assert when == pytest.approx(0.0, abs=0.1) and distance == pytest.approx(5.0, abs=0.01)
    assert closest_approach(t, xy, (0.0, 0.0))[1] < 1.0  # what the plain closest approach finds


def test_first_passage_without_a_visit_is_the_closest_approach() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    xy = np.column_stack([10.0 * t - 50.0, np.full_like(t, 100.0)])
    assert first_passage(t, xy, (0.0, 0.0), capture_m=80.0) == closest_approach(t, xy, (0.0, 0.0))
