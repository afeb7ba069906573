"""The vectorised Dubins distance (the planner's lower bound) against OMPL's DubinsStateSpace."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clotho_mission.geometry.dubins import dubins_distance


def test_matches_ompl_dubins_state_space_on_random_poses():
    ob = pytest.importorskip("ompl.base", reason="OMPL (pip install ompl) is the peer")
    rng = np.random.default_rng(5)
    n = 2000
    p, q = rng.uniform(-900, 900, (n, 2)), rng.uniform(-900, 900, (n, 2))
    q[:200] = p[:200] + rng.uniform(-300, 300, (200, 2))  # many within a few turn radii
    h0, h1 = rng.uniform(-4, 4, n), rng.uniform(-4, 4, n)
    space = ob.DubinsStateSpace(200.0)
    a, b = space.allocState(), space.allocState()
    ref = np.empty(n)
    for i in range(n):
        a.setXY(*p[i])
        a.setYaw(h0[i])
        b.setXY(*q[i])
        b.setYaw(h1[i])
        ref[i] = space.distance(a, b)
    mine = dubins_distance(p[:, 0], p[:, 1], h0, q[:, 0], q[:, 1], h1, 200.0)
    assert np.max(np.abs(mine - ref)) < 1e-6


def test_known_distances():
    # the paper's case 1: A (0, 0) psi pi/4 to B (2000, 2000) psi pi/8, R 260 m (OMPL: 2831.10)
    case1 = dubins_distance(0, 0, math.pi / 4, 2000, 2000, math.pi / 8, 260.0)
    assert float(case1) == pytest.approx(2831.10, abs=0.01)
    # straight ahead, a full circle's worth of heading apart, and back to the same pose
    assert float(
        dubins_distance(0, 0, 0.3, 1000 * math.cos(0.3), 1000 * math.sin(0.3), 0.3, 200)
    ) == pytest.approx(1000.0)
    assert float(dubins_distance(5, 5, 1.0, 5, 5, 1.0 + 2 * math.pi, 200)) == pytest.approx(
        0.0, abs=1e-6
    )
    # a U-turn to the parallel lane two radii to the left is half a circle
    assert float(dubins_distance(0, 0, 0, 0, 400, math.pi, 200)) == pytest.approx(math.pi * 200)


def test_never_above_the_true_distance_where_rounding_bites():
    """Poses a rounding error apart along the heading: the bound must not jump to a full turn."""
    x0, y0, h = 3420.6967633628415, 3463.539367924639, 0.36712623824582297
    for gap in (0.0, 1e-9, 1e-6, 1e-3):
        d = float(
            dubins_distance(x0, y0, h, x0 + gap * math.cos(h), y0 + gap * math.sin(h), h, 200.0)
        )
        assert d <= gap + 1e-9
