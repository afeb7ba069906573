"""Closest approach by phase on tracks whose answers are known (no binary needed)."""

from __future__ import annotations

import numpy as np
import pytest

from flight_phases import phase_minima


def test_each_pair_of_phases_gets_its_own_minimum() -> None:
    t = np.linspace(0.0, 20.0, 201)
    parked = np.zeros((t.size, 3))
    # b flies at 5 m/s towards a along x, 30 m above it: 100 m away at t = 0, overhead at 20 s
    b = np.column_stack([100.0 - 5.0 * t, np.zeros_like(t), np.full_like(t, 30.0)])
    phases_a = {"hold": (0.0, 10.0), "route": (10.0, 20.0)}
    phases_b = {"end loiter": (0.0, 20.0)}
    got = phase_minima(["a", "b"], [(t, parked), (t, b)], [phases_a, phases_b], step_s=0.05)
    assert set(got) == {"end loiter/hold", "end loiter/route"}
    assert got["end loiter/hold"]["min_m"] == pytest.approx(np.hypot(50.0, 30.0), abs=0.3)
    assert got["end loiter/hold"]["t_s"] == pytest.approx(10.0, abs=0.06)
    assert got["end loiter/route"]["min_m"] == pytest.approx(30.0, abs=0.3)
    assert got["end loiter/route"]["pair"] == ["a", "b"]


def test_instants_outside_every_phase_are_not_counted() -> None:
    t = np.linspace(0.0, 10.0, 101)
    same = np.zeros((t.size, 3))
    got = phase_minima(["a", "b"], [(t, same), (t, same + 5.0)], [{"x": (2.0, 3.0)}, {}])
    assert got == {}
