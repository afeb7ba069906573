"""One aircraft's speed profile against fixed higher-priority traffic (paper eqs. 9, 10, 14, 15).

Discretisation: eq. (8) with a zero-order-hold input u_k on steps of ``control_step_s``, exact:
s_{k+1} = s_k + v_k dt + u_k dt^2 / 2 and v_{k+1} = v_k + u_k dt. Speed is linear inside a step,
so v_min <= v_k <= v_max at the knots bounds it everywhere. The conflict constraints (eq. 15) are
imposed at the (finer) check times of each episode, t = t_k + tau, where
s(t) = s_k + v_k tau + u_k tau^2 / 2 is still linear in the decision variables: the control can be
coarse while the separation is checked as finely as the conflict geometry needs.

Objective (eq. 9): dt * sum_k [q_s (s_k - s_r,k)^2 + q_v (v_k - v_r)^2 + r u_k^2]. The weights come
from the wanted recovery after a conflict: for this double integrator the optimal closed loop
has natural frequency w = (q_s / r)^(1/4) and damping z with q_v = r w^2 (4 z^2 - 2), so we set
q_s = 1, r = 1 / w^4 and q_v from z (defaults w = 0.15 rad/s, z = 0.9: back on the reference
within about half a minute).

Big-M (eq. 15), as small as the data allow: at time t the aircraft can only be in
[s_lo(t), s_hi(t)] with s_lo = max(v_min t, L - v_max (T - t)) (it must still arrive by the
horizon T) and s_hi = v_max t. So "behind" s <= s1 + beta M1 needs M1(t) = s_hi(t) - s1(t) and
"ahead" s >= s2 - (1 - beta) M2 needs M2(t) = s2(t) - s_lo(t), each per check time. A constraint
that the reachable range satisfies anyway is dropped; a side that the reachable range excludes
fixes beta; an episode that excludes both sides is infeasible before any solve.

The horizon runs past the goal on a virtual straight extension (s > L); the plan is cut at the
arrival instant (:func:`~clotho_mission.timing.trajectory.truncate_at_arrival`).

Solver (measured with ``clotho-mission bench --suite deconfliction``): the paper's MIQP through
MathOpt + SCIP (``objective="quadratic"``) is exact but slow: SCIP handles the quadratic
objective by outer approximation, 2.7 s for the single binary of Test case 3 and the 20 s time
limit hit on several aircraft of the 10-aircraft case (210 s in all). The default replaces the
squares by absolute values (``objective="l1"``), a MILP that HiGHS solves through MathOpt in
0.06 s (case 3) and 2.9 s (10 aircraft), 3x faster than SCIP on the same MILP, with the same
separation and zero arrival delay on both cases. L1 tracking gives piecewise-constant speed
changes and returns exactly onto the reference after a conflict.

Building (issue 10): the model is written as arrays straight into MathOpt's proto
(:class:`~clotho_mission.timing.milp.LinearModel`, the rows of
:mod:`~clotho_mission.timing.speed_rows`), the proto MathOpt's ``Model`` exported, with no Python
call per constraint (0.9 s of an 8-aircraft fleet's 1.9 s went there). When the reference motion
itself keeps one side of every episode it is the optimum (the objective is a sum of absolute
values or squares, zero on the reference), so it is returned without a solve. With
``enumerate_binaries`` (off by default) a MILP of a few binaries is solved as the LPs of every
combination of them, the best kept: the MILP's optimum without its branch and bound.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from datetime import timedelta
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from ortools.math_opt.python import mathopt

from clotho_mission.scenario.model import AccelLimits, SpeedLimits
from clotho_mission.timing import milp
from clotho_mission.timing.conflicts import ConflictEpisode
from clotho_mission.timing.milp import LinearModel
from clotho_mission.timing.speed_rows import (
    Choice,
    Rows,
    Solved,
    SolveFailure,
    add_conflict_rows,
    enumerate_binaries,
    reference_sides,
    violated_rows,
    with_quadratic_objective,
)
from clotho_mission.timing.trajectory import Trajectory, constant_speed, truncate_at_arrival

FloatArray = NDArray[np.float64]
Objective = Literal["quadratic", "l1"]


@dataclass(frozen=True)
class TimingConfig:
    """Numerical choices of the deconfliction (the scenario's DeconflictionSettings hold the rest).

    ``objective="quadratic"`` is the paper's MIQP (SCIP through MathOpt); ``"l1"`` replaces the
    quadratic terms by absolute values, a MILP that ``solver="highs"`` or ``"scip"`` solves.
    """

    #: ZOH step of the control u. 2 s is 3-4x faster than 1 s on the 10- and 30-aircraft
    #: benchmarks for the same separation and delays; conflicts are still checked on sub-steps.
    control_step_s: float = 2.0
    eps_safe: float = 0.1
    path_spacing_m: float = 0.5
    recovery_rad_s: float = 0.15
    damping: float = 0.9
    objective: Objective = "l1"
    solver: Literal["scip", "highs"] = "highs"
    #: the horizon is the reference arrival plus max(horizon_slack_s, horizon_slack_ratio * it);
    #: when that is infeasible the solve is retried once with the longest possible flight L / v_min
    horizon_slack_s: float = 60.0
    horizon_slack_ratio: float = 0.5
    relative_gap: float = 1e-3
    #: absolute optimality gap, in metre-seconds of integrated position error
    absolute_gap_m_s: float = 10.0
    #: episodes that the reference motion clears by this much (m of arc length) keep that side
    #: without a binary; None gives every episode its binary
    clear_margin_m: float | None = 30.0
    #: lazy conflict rows: the first model holds every row_stride-th check time of each episode
    #: with a binary (1 = all: re-solving the MILP costs more than the rows save, measured)
    row_stride: int = 1
    threads: int = 1
    #: when the reference motion keeps clear of every episode it is the optimum (cost 0): return
    #: it without building the MILP (False: always solve, as before; for tests and benchmarks)
    reference_shortcut: bool = True
    #: up to this many binaries the MILP is solved as the LPs of every combination of them
    #: (2^b LPs, 2x faster than HiGHS's branch and bound on the 8-aircraft fleets; the same
    #: choices, trajectories within 1e-9 m, not the same bits); 0: always the MILP
    enumerate_binaries: int = 0

    def weights(self) -> tuple[float, float, float]:
        """(q_s, q_v, r) from the recovery frequency and damping (see the module docstring)."""
        w = self.recovery_rad_s
        r = 1.0 / w**4
        q_v = max(r * w * w * (4.0 * self.damping**2 - 2.0), 0.0)
        return 1.0, q_v, r


@dataclass(frozen=True)
class SpeedProblem:
    """What one aircraft's solve needs: its path length, limits, reference speed and conflicts."""

    vehicle_id: str
    length_m: float
    reference_speed_ms: float
    speed: SpeedLimits
    accel: AccelLimits
    episodes: tuple[ConflictEpisode, ...]


@dataclass(frozen=True)
class EpisodeDecision:
    """How the solution passes one conflict episode."""

    episode: ConflictEpisode
    choice: Choice
    #: "binary" (the solver chose), "forced" (the reachable range allows only this side) or
    #: "reference side" (the reference clears it by clear_margin_m; kept, no binary)
    how: str


@dataclass(frozen=True)
class SpeedSolution:
    trajectory: Trajectory
    decisions: tuple[EpisodeDecision, ...]
    status: str  # "reference" (no active conflict), "optimal", "feasible (time limit)"
    solve_time_s: float
    objective: float
    horizon_s: float
    binaries: int


def _horizon_steps(problem: SpeedProblem, config: TimingConfig, longest: bool) -> int:
    dt = config.control_step_s
    t_ref = problem.length_m / problem.reference_speed_ms
    t_max = problem.length_m / problem.speed.min_ms
    horizon = (
        t_max
        if longest
        else min(t_max, t_ref + max(config.horizon_slack_s, config.horizon_slack_ratio * t_ref))
    )
    # one extra step so that even the slowest flight reaches L inside the horizon
    return int(math.ceil(horizon / dt)) + 1


def _presolve(
    problem: SpeedProblem, n_steps: int, dt: float, clear_margin_m: float | None
) -> list[Rows]:
    v_min, v_max = problem.speed.min_ms, problem.speed.max_ms
    t_end = n_steps * dt
    rows: list[Rows] = []
    for ep in problem.episodes:
        inside = ep.t_s <= t_end + 1e-9
        t = ep.t_s[inside]
        if len(t) == 0:
            continue
        s1, s2 = ep.s1_m[inside], ep.s2_m[inside]
        s_lo = np.maximum(v_min * t, problem.length_m - v_max * (t_end - t))
        s_hi = v_max * t
        need_behind = s_hi > s1 + 1e-9
        need_ahead = s_lo < s2 - 1e-9
        if not need_behind.any() or not need_ahead.any():
            continue  # one side is always satisfied: this episode never constrains the aircraft
        behind_ok = bool(np.all(s_lo <= s1 + 1e-9))
        ahead_ok = bool(np.all(s_hi >= s2 - 1e-9))
        if not behind_ok and not ahead_ok:
            bad_b = np.nonzero(s_lo > s1 + 1e-9)[0]
            raise SolveFailure(
                "infeasible",
                f"{problem.vehicle_id} can neither pass ahead of nor behind {ep.other}",
                ep,
                float(t[bad_b[0]]),
            )
        fixed: Choice | None = (
            None if (behind_ok and ahead_ok) else ("behind" if behind_ok else "ahead")
        )
        by_reference = False
        if fixed is None and clear_margin_m is not None:
            # the reference itself passes clear of this episode: keep that side, no binary
            s_ref = problem.reference_speed_ms * t
            if np.all(s_ref <= s1 - clear_margin_m):
                fixed, by_reference = "behind", True
            elif np.all(s_ref >= s2 + clear_margin_m):
                fixed, by_reference = "ahead", True
        k = np.minimum((t / dt + 1e-9).astype(np.intp), n_steps - 1)
        tau = t - k * dt
        rows.append(
            Rows(
                ep,
                k,
                tau,
                s1,
                s2,
                np.maximum(s_hi - s1, 0.0),
                np.maximum(s2 - s_lo, 0.0),
                need_behind,
                need_ahead,
                fixed,
                by_reference,
            )
        )
    return rows


def solve_speed_profile(
    problem: SpeedProblem, config: TimingConfig, time_limit_s: float
) -> SpeedSolution:
    """Solve eqs. (9), (10), (14), (15) for one aircraft; raise :class:`SolveFailure` when it has no
    solution within the horizon (retried once with the longest possible horizon) or the time limit.
    """
    started = time.perf_counter()
    # 1: episodes the reference clears by clear_margin_m keep their side (fewer binaries);
    # 2: every episode free; 3: the longest possible horizon (L / v_min)
    tries = [(False, config.clear_margin_m), (False, None), (True, None)]
    if config.clear_margin_m is None:
        tries = tries[1:]
    last: SolveFailure | None = None
    for n_try, (longest, margin) in enumerate(tries):
        if longest and _horizon_steps(problem, config, True) <= _horizon_steps(
            problem, config, False
        ):
            continue
        remaining = time_limit_s - (time.perf_counter() - started)
        if n_try and remaining <= 0:
            break
        try:
            # the whole budget: _solve measures what is left of it from `started`
            return _solve(
                problem, config, time_limit_s, longest=longest, margin=margin, started=started
            )
        except SolveFailure as exc:
            if exc.reason != "infeasible":
                raise
            last = exc
    assert last is not None
    raise last


def _solve(
    problem: SpeedProblem,
    config: TimingConfig,
    time_limit_s: float,
    *,
    longest: bool,
    margin: float | None,
    started: float,
) -> SpeedSolution:
    """One solve within the whole budget ``time_limit_s`` counted from ``started``."""
    dt = config.control_step_s
    n = _horizon_steps(problem, config, longest)
    rows = _presolve(problem, n, dt, margin)
    v_r = problem.reference_speed_ms
    if not rows:
        traj = constant_speed(problem.length_m, v_r)
        return SpeedSolution(traj, (), "reference", time.perf_counter() - started, 0.0, n * dt, 0)
    t_knots = np.arange(n + 1, dtype=np.float64) * dt
    n_binaries = sum(r.fixed is None for r in rows)
    sides = (
        reference_sides(rows, v_r, problem.speed, problem.accel, problem.length_m, n, dt)
        if config.reference_shortcut
        else None
    )
    if sides is not None:
        # the reference itself keeps clear of every episode: it has the least possible cost (0)
        traj = truncate_at_arrival(
            t_knots, v_r * t_knots, np.full(n + 1, v_r), np.zeros(n + 1), problem.length_m
        )
        kept = tuple(
            EpisodeDecision(r.episode, side, _how(r)) for r, side in zip(rows, sides, strict=True)
        )
        elapsed = time.perf_counter() - started
        return SpeedSolution(traj, kept, "optimal", elapsed, 0.0, n * dt, n_binaries)

    sp, ac = problem.speed, problem.accel
    lin = LinearModel()
    s = lin.add_variables(n + 1, 0.0, math.inf)
    v = lin.add_variables(n + 1, sp.min_ms, sp.max_ms)
    u = lin.add_variables(n, ac.min_ms2, ac.max_ms2)
    half = 0.5 * dt * dt
    k_all = np.arange(n)
    lin.add_rows([[s[0]]], [[1.0]], 0.0, 0.0)
    # the dynamics, two rows per step: s_{k+1} - s_k - dt v_k - dt^2/2 u_k = 0, v_{k+1} - v_k - dt u_k = 0
    dyn_cols = np.empty((n, 2, 4), dtype=np.intp)
    dyn_cols[:, 0] = np.column_stack([s[k_all + 1], s[k_all], v[k_all], u[k_all]])
    dyn_cols[:, 1] = np.column_stack([v[k_all + 1], v[k_all], u[k_all], np.full(n, -1)])
    dyn_coefs = np.array([[1.0, -1.0, -dt, -half], [1.0, -1.0, -dt, 0.0]])
    lin.add_rows(dyn_cols.reshape(2 * n, 4), np.tile(dyn_coefs, (n, 1)), 0.0, 0.0)
    lin.add_rows([[s[n]]], [[1.0]], problem.length_m, math.inf)
    binaries = [
        int(lin.add_variables(1, 0.0, 1.0, True)[0]) if r.fixed is None else -1 for r in rows
    ]

    # Lazy rows: the model starts with every ``row_stride``-th check time of each episode that
    # has a binary (and its first and last) and with none of the fixed-side episodes. After each
    # solve every row of every episode is checked on the solution (on the side it took); the
    # violated rows are added and the problem solved again. Added rows only cut off solutions
    # that violate the full problem, so the final solution is feasible for all of it (and
    # optimal for it, as it is optimal for a relaxation of it).
    added = [np.zeros(len(r.k), dtype=bool) for r in rows]
    for i, r in enumerate(rows):
        if binaries[i] >= 0:
            first = np.zeros(len(r.k), dtype=bool)
            first[:: max(1, config.row_stride)] = True
            first[-1] = True
            add_conflict_rows(lin, r, binaries[i], np.nonzero(first)[0], s, v, u)
            added[i] |= first

    q_s, q_v, r_w = config.weights()
    s_ref = v_r * t_knots
    # scale the objective to O(1) per step for the solver's tolerances
    scale = dt / max(v_r * v_r, 1.0)
    quadratic = config.objective == "quadratic"
    if not quadratic:
        # |x| through x <= a, -x <= a; weights chosen so a 1 m error and a 1 m/s^2 input
        # cost as in the quadratic version at the typical magnitudes sqrt(r/q_s)
        w_u = math.sqrt(r_w / q_s)
        a = lin.add_variables(n + 1, 0.0, math.inf)
        b = lin.add_variables(n, 0.0, math.inf)
        es_cols = np.column_stack([s, a]).repeat(2, axis=0)
        es_coefs = np.tile([[1.0, -1.0], [-1.0, -1.0]], (n + 1, 1))
        lin.add_rows(es_cols, es_coefs, -math.inf, np.column_stack([s_ref, -s_ref]).ravel())
        eu_cols = np.column_stack([u, b]).repeat(2, axis=0)
        lin.add_rows(eu_cols, np.tile([[1.0, -1.0], [-1.0, -1.0]], (n, 1)), -math.inf, 0.0)
        lin.minimize(
            np.concatenate([a, b]), np.concatenate([np.full(n + 1, scale), np.full(n, scale * w_u)])
        )

    solver = mathopt.SolverType.GSCIP if config.solver == "scip" else mathopt.SolverType.HIGHS

    def lazily(lin: LinearModel, added: list[NDArray[np.bool_]]) -> Solved:
        """Solve, add the rows the solution violates, until it violates none."""
        while True:
            remaining = max(time_limit_s - (time.perf_counter() - started), 0.05)
            params = mathopt.SolveParameters(
                time_limit=timedelta(seconds=remaining),
                relative_gap_tolerance=config.relative_gap,
                # tracking costs are near zero when little has to change, where a relative gap
                # alone would demand a proof to machine precision
                absolute_gap_tolerance=config.absolute_gap_m_s * scale,
                # HiGHS takes its thread count only from its globals
                threads=config.threads if config.solver == "scip" else None,
            )
            model = lin.proto()
            if quadratic:
                model = with_quadratic_objective(
                    model, s, v, u, s_ref, v_r, scale, config.weights()
                )
            try:
                result = milp.solve(model, solver, params)
            except Exception as exc:  # the solver refused the model or its parameters
                raise SolveFailure(
                    "error", f"{problem.vehicle_id}: solver failed: {exc!r}"
                ) from exc
            status = _status(problem, result, time_limit_s)
            values = result.values
            assert values is not None  # _status raised otherwise
            v_val = np.clip(values[v], sp.min_ms, sp.max_ms)
            u_val = np.clip(values[u], ac.min_ms2, ac.max_ms2)
            # re-integrate the inputs exactly so the trajectory is eq. (8) to machine precision
            v_int = v_val[0] + np.concatenate([[0.0], np.cumsum(u_val) * dt])
            s_int = np.concatenate([[0.0], np.cumsum(v_int[:-1] * dt + half * u_val)])
            sides: list[Choice] = []
            any_added = False
            for i, r in enumerate(rows):
                beta = binaries[i]
                side = r.fixed if beta < 0 else ("ahead" if values[beta] > 0.5 else "behind")
                assert side is not None
                sides.append(side)
                bad = violated_rows(r, side, s_int, v_int, u_val) & ~added[i]
                if bad.any():
                    add_conflict_rows(lin, r, beta, np.nonzero(bad)[0], s, v, u)
                    added[i] |= bad
                    any_added = True
            if not any_added:
                return Solved(status, result.objective, s_int, v_int, u_val, sides)

    if 0 < n_binaries <= config.enumerate_binaries and not quadratic:
        best = enumerate_binaries(lin, added, binaries, lazily)
    else:
        best = lazily(lin, added)
    elapsed = time.perf_counter() - started
    traj = truncate_at_arrival(
        t_knots, best.s, best.v, np.concatenate([best.u, [0.0]]), problem.length_m
    )
    decisions = tuple(
        EpisodeDecision(r.episode, side, _how(r)) for r, side in zip(rows, best.sides, strict=True)
    )
    return SpeedSolution(traj, decisions, best.status, elapsed, best.objective, n * dt, n_binaries)


def _how(r: Rows) -> str:
    if r.fixed is None:
        return "binary"
    return "reference side" if r.by_reference else "forced"


def _status(problem: SpeedProblem, result: milp.Outcome, time_limit_s: float) -> str:
    reason = result.reason
    if reason == mathopt.TerminationReason.OPTIMAL:
        return "optimal"
    if reason == mathopt.TerminationReason.FEASIBLE:
        return "feasible (time limit)"
    if reason in (
        mathopt.TerminationReason.INFEASIBLE,
        mathopt.TerminationReason.INFEASIBLE_OR_UNBOUNDED,
    ):
        raise SolveFailure(
            "infeasible",
            f"{problem.vehicle_id}: no speed profile avoids every "
            "higher-priority aircraft within the speed and acceleration limits",
        )
    if reason == mathopt.TerminationReason.NO_SOLUTION_FOUND:
        raise SolveFailure(
            "time limit",
            f"{problem.vehicle_id}: time limit of "
            f"{time_limit_s:g} s hit before any separated speed profile was found",
        )
    raise SolveFailure(
        "error",
        f"{problem.vehicle_id}: solver ended with {reason.name}: {result.detail}",
    )
