"""Large fleets solve their few-binary MILPs as LPs (timing.deconflict.default_config) and get the
plans the MILP gives.

On a seeded corridor fleet of 60 aircraft (trailing trains on shared lanes, crossing lanes), the
default configuration of a fleet over LARGE_FLEET aircraft must give, against the MILP of
``TimingConfig()``: the same priority and strategy, per aircraft the same status, number of
binaries and conflict decisions (other, episode, side, how, window, forbidden interval), its
trajectory s(t) and arrival within 1e-8 m and 1e-8 s, and the same minimum separation to 1e-8 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from clotho_mission.pipeline import fleet_winds, ground_speed_limits, start_fleet_paths
from clotho_mission.synthetic.corridors import corridor_fleet
from clotho_mission.timing import TimingVehicle, deconflict
from clotho_mission.timing.deconflict import LARGE_FLEET, default_config
from clotho_mission.timing.optimize import TimingConfig

S_TOL_M = 1e-8
T_TOL_S = 1e-8


def test_only_fleets_over_the_threshold_enumerate():
    assert default_config(LARGE_FLEET).enumerate_binaries == 0
    assert default_config(LARGE_FLEET + 1).enumerate_binaries > 0


@pytest.fixture(scope="module")
def fleet():
    sc = corridor_fleet(60, seed=1)
    paths = start_fleet_paths(sc, 1).result()
    winds = fleet_winds(sc)
    vehicles = [
        TimingVehicle(
            v.id,
            paths[v.id].path,
            v.altitude_m,
            ground_speed_limits(v.id, paths[v.id].path, v.aircraft.speed, winds[v.id]),
            v.aircraft.accel,
        )
        for v in sc.vehicles
    ]
    return vehicles, sc.deconfliction


def _decisions(v):
    return [(c.other, c.episode, c.choice, c.how, c.window_s, c.s_range_m) for c in v.conflicts]


def test_large_fleet_lps_give_the_milps_plans(fleet):
    vehicles, settings = fleet
    assert len(vehicles) > LARGE_FLEET
    got = deconflict(vehicles, settings)  # the default of a large fleet: LPs
    want = deconflict(vehicles, settings, config=TimingConfig())  # the MILP
    assert got.priority == want.priority and got.strategy == want.strategy
    assert abs(got.min_separation_m - want.min_separation_m) <= S_TOL_M
    # aircraft whose MILP had a binary and changed speed (not the reference shortcut)
    solved = [v for v in want.vehicles if v.binaries > 0 and np.ptp(v.trajectory.v_ms) > 0.1]
    assert len(solved) >= 5  # else this compares the reference with itself
    for a, b in zip(want.vehicles, got.vehicles, strict=True):
        assert a.id == b.id
        assert (a.status, a.binaries) == (b.status, b.binaries), a.id
        assert _decisions(a) == _decisions(b), a.id
        assert abs(a.arrival_s - b.arrival_s) <= T_TOL_S, a.id
        t = np.arange(0.0, max(a.arrival_s, b.arrival_s), 0.1)
        assert np.max(np.abs(a.trajectory.s_at(t) - b.trajectory.s_at(t))) <= S_TOL_M, a.id
