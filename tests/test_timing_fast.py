"""The fast deconfliction (issue 10, item 3) gives the plans the one-constraint-at-a-time MathOpt
formulation gave.

* tests/data/deconfliction_652a488.json holds the deconfliction inputs (the planned paths, limits,
  settings) and outputs of commit 652a488's code, recorded by tests/data/record_deconfliction.py,
  on paper cases 3 and 4 and zone-field fleets 1 and 3 (8 aircraft, 4 zones). Replayed on the same
  paths, every aircraft's choices, status and number of binaries are the same, its trajectory
  s(t) within 1e-6 m and its arrival within 1e-6 s (solves that reach HiGHS get the same model and
  give the same bits; an aircraft whose reference clears every episode now gets the reference
  itself, which the solver returned to within 1e-9 m), and the fleet's minimum separation within
  1e-6 m; the same with the MILPs of up to 3 binaries solved as the LPs of every combination
  (``TimingConfig.enumerate_binaries``: within 1e-9 m of the MILP's solutions, measured).
* :class:`~clotho_mission.timing.milp.LinearModel` writes the very proto that MathOpt's ``Model``
  exports for the same variables and rows.
* the reference shortcut returns what the MILP returns when the reference clears every episode.
* the conflict intervals of the marked table equal those of the sort it replaced.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path as FsPath

import numpy as np
import pytest
from ortools.math_opt.python import mathopt

from clotho_mission.geometry.path import Path
from clotho_mission.geometry.segments import Segment
from clotho_mission.scenario.model import AccelLimits, DeconflictionSettings, SpeedLimits
from clotho_mission.timing import TimingVehicle, conflicts, deconflict
from clotho_mission.timing.conflicts import ConflictEpisode
from clotho_mission.timing.milp import LinearModel
from clotho_mission.timing.optimize import SpeedProblem, TimingConfig, solve_speed_profile
from clotho_mission.timing.trajectory import Trajectory

RECORDED = FsPath(__file__).parent / "data" / "deconfliction_652a488.json"
S_TOL_M = 1e-6
T_TOL_S = 1e-6


def _case(name: str):
    case = json.loads(RECORDED.read_text())["cases"][name]
    st = {k: tuple(v) if isinstance(v, list) else v for k, v in case["settings"].items()}
    vehicles = [
        TimingVehicle(
            v["id"],
            Path.from_segments([Segment.from_dict(x) for x in v["segments"]]),
            v["altitude_m"],
            SpeedLimits(**v["speed"]),
            AccelLimits(**v["accel"]),
        )
        for v in case["vehicles"]
    ]
    return vehicles, DeconflictionSettings(**st), case["result"]


@pytest.mark.parametrize("enumerate_binaries", [0, 3], ids=["milp", "enumerated"])
@pytest.mark.parametrize(
    "name", ["paper_case3", "paper_case4_10uav", "zone_field_seed1", "zone_field_seed3"]
)
def test_deconfliction_reproduces_the_recorded_plans(name, enumerate_binaries):
    vehicles, settings, want = _case(name)
    config = TimingConfig(enumerate_binaries=enumerate_binaries)
    fleet = deconflict(vehicles, settings, config=config)
    assert list(fleet.priority) == want["priority"]
    assert fleet.strategy == want["strategy"]
    assert abs(fleet.min_separation_m - want["min_separation_m"]) <= S_TOL_M
    for v in fleet.vehicles:
        old = want["vehicles"][v.id]
        assert v.status == old["status"], v.id
        assert v.binaries == old["binaries"], v.id
        assert [(c.other, c.episode, c.choice, c.how) for c in v.conflicts] == [
            (c["other"], c["episode"], c["choice"], c["how"]) for c in old["conflicts"]
        ], v.id
        assert abs(v.arrival_s - old["arrival_s"]) <= T_TOL_S, v.id
        ref = Trajectory.from_dict(old["trajectory"])
        t = np.arange(0.0, max(ref.arrival_s, v.arrival_s), 0.1)
        assert np.max(np.abs(v.trajectory.s_at(t) - ref.s_at(t))) <= S_TOL_M, v.id


def _mathopt_twin(seed: int) -> tuple[LinearModel, mathopt.Model]:
    """The same random model built both ways (zero coefficients, empty terms, equalities,
    one-sided rows and an integer variable included)."""
    rng = np.random.default_rng(seed)
    lin, m = LinearModel(), mathopt.Model()
    lb = rng.uniform(-5, 0, 6)
    ub = lb + rng.uniform(0, 5, 6)
    ids = lin.add_variables(6, lb, ub)
    xs = [m.add_variable(lb=float(a), ub=float(b)) for a, b in zip(lb, ub, strict=True)]
    beta = int(lin.add_variables(1, 0.0, 1.0, True)[0])
    xs.append(m.add_binary_variable())
    ids = np.append(ids, beta)
    free = lin.add_variables(2, 0.0, math.inf)
    xs += [m.add_variable(lb=0.0), m.add_variable(lb=0.0)]
    ids = np.append(ids, free)
    cols = np.array([rng.permutation(len(ids))[:3] for _ in range(12)])
    coefs = rng.normal(size=(12, 3))
    coefs[2, 1] = 0.0
    cols[5, 2] = -1
    lo = rng.uniform(-10, 0, 12)
    hi = lo + rng.uniform(0, 10, 12)
    lo[3], hi[4], hi[7] = -math.inf, math.inf, lo[7]
    lin.add_rows(cols, coefs, lo, hi)
    for c, a, lb_i, ub_i in zip(cols, coefs, lo, hi, strict=True):
        expr = mathopt.fast_sum(float(x) * xs[j] for j, x in zip(c, a, strict=True) if j >= 0)
        if lb_i == ub_i:
            m.add_linear_constraint(expr == float(lb_i))
        elif lb_i == -math.inf:
            m.add_linear_constraint(expr <= float(ub_i))
        elif ub_i == math.inf:
            m.add_linear_constraint(expr >= float(lb_i))
        else:
            m.add_linear_constraint(lb=float(lb_i), ub=float(ub_i), expr=expr)
    w = rng.uniform(0.1, 1.0, len(ids))
    w[1] = 0.0
    lin.minimize(ids[::-1], w[::-1])
    m.minimize(mathopt.fast_sum(float(c) * xs[j] for j, c in enumerate(w)))
    return lin, m


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_linear_model_writes_the_proto_mathopt_exports(seed):
    lin, m = _mathopt_twin(seed)
    assert lin.proto() == m.export_model(remove_names=True)


def _near_miss() -> SpeedProblem:
    """An aircraft at 20 m/s whose path is forbidden at s in [925, 965] m from t = 40 to 46 s:
    the reference (at 800-920 m then) passes behind it, closer than the 30 m that would keep the
    side without a binary."""
    t = np.arange(40.0, 46.01, 0.25)
    ep = ConflictEpisode("lead", 0, t, np.full(len(t), 925.0), np.full(len(t), 965.0))
    return SpeedProblem(
        "wing", 3000.0, 20.0, SpeedLimits(15.0, 25.0, 20.0), AccelLimits(-1.0, 1.0), (ep,)
    )


def test_the_reference_shortcut_returns_the_milp_optimum():
    problem = _near_miss()
    fast = solve_speed_profile(problem, TimingConfig(), 10.0)
    milp = solve_speed_profile(problem, TimingConfig(reference_shortcut=False), 10.0)
    assert fast.binaries == milp.binaries == 1
    assert fast.status == milp.status == "optimal"
    assert [d.choice for d in fast.decisions] == [d.choice for d in milp.decisions] == ["behind"]
    assert fast.objective == 0.0 and milp.objective <= 1e-6
    t = np.linspace(0.0, milp.trajectory.arrival_s, 500)
    assert np.max(np.abs(fast.trajectory.s_at(t) - milp.trajectory.s_at(t))) <= S_TOL_M
    assert abs(fast.trajectory.arrival_s - milp.trajectory.arrival_s) <= T_TOL_S


def test_a_reference_inside_an_episode_is_not_taken():
    problem = _near_miss()
    ep = problem.episodes[0]
    inside = replace(ep, s1_m=ep.s1_m - 150.0)  # the reference is inside [s1, s2] at t = 40
    sol = solve_speed_profile(replace(problem, episodes=(inside,)), TimingConfig(), 10.0)
    assert sol.objective > 0.0
    s = sol.trajectory.s_at(inside.t_s)
    assert np.all((s <= inside.s1_m + 1e-3) | (s >= inside.s2_m - 1e-3))


def test_the_marked_table_gives_the_intervals_of_the_sort(monkeypatch):
    vehicles, settings, _ = _case("zone_field_seed1")
    plain = deconflict(vehicles, settings)
    monkeypatch.setattr(conflicts, "_MAX_TABLE", 0)
    sorted_ = deconflict(vehicles, settings)
    for a, b in zip(plain.vehicles, sorted_.vehicles, strict=True):
        assert np.array_equal(a.trajectory.s_m, b.trajectory.s_m)
        assert [c.s_range_m for c in a.conflicts] == [c.s_range_m for c in b.conflicts]
