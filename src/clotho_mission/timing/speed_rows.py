"""The speed problem's conflict rows (eq. 15) as arrays: their MILP rows, the reference's side of
each episode and the check of a solution against them (pure; used by
:mod:`clotho_mission.timing.optimize`)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from ortools.math_opt import model_pb2
from ortools.math_opt.python import mathopt

from clotho_mission.scenario.model import AccelLimits, SpeedLimits
from clotho_mission.timing.conflicts import ConflictEpisode
from clotho_mission.timing.milp import LinearModel

FloatArray = NDArray[np.float64]
Choice = Literal["ahead", "behind"]


class SolveFailure(Exception):
    """The speed problem has no solution (``reason`` "infeasible" or "time limit")."""

    def __init__(
        self,
        reason: str,
        message: str,
        episode: ConflictEpisode | None = None,
        t_s: float | None = None,
    ):
        self.reason = reason
        self.episode = episode
        self.t_s = t_s
        super().__init__(message)


@dataclass
class Rows:
    """Conflict constraints of one episode after the reachable-range presolve."""

    episode: ConflictEpisode
    k: NDArray[np.intp]
    tau: FloatArray
    s1: FloatArray
    s2: FloatArray
    m1: FloatArray
    m2: FloatArray
    need_behind: NDArray[np.bool_]
    need_ahead: NDArray[np.bool_]
    fixed: Choice | None
    by_reference: bool


def add_conflict_rows(
    lin: LinearModel,
    r: Rows,
    beta: int,
    which: NDArray[np.intp],
    s: NDArray[np.intp],
    v: NDArray[np.intp],
    u: NDArray[np.intp],
) -> None:
    """Eq. (15) at the check times ``which`` of episode ``r``, per check time its "behind" row
    then its "ahead" row (those the presolve kept), with the binary ``beta`` (-1: fixed side):
    behind s(t) - M1 beta <= s1, ahead s(t) - M2 beta >= s2 - M2, s(t) = s_k + tau v_k +
    tau^2 / 2 u_k."""
    k, tau = r.k[which], r.tau[which]
    m = len(which)
    cols = np.full((m, 2, 4), -1, dtype=np.intp)
    coefs = np.zeros((m, 2, 4))
    for side in (0, 1):
        cols[:, side, 0], cols[:, side, 1], cols[:, side, 2] = s[k], v[k], u[k]
        coefs[:, side, 0], coefs[:, side, 1], coefs[:, side, 2] = 1.0, tau, 0.5 * tau * tau
    lo = np.full((m, 2), -math.inf)
    hi = np.full((m, 2), math.inf)
    s1, s2 = r.s1[which], r.s2[which]
    if beta >= 0:
        cols[:, :, 3] = beta
        coefs[:, 0, 3], coefs[:, 1, 3] = -r.m1[which], -r.m2[which]
        hi[:, 0] = s1
        lo[:, 1] = s2 - r.m2[which]
    else:
        hi[:, 0] = s1
        lo[:, 1] = s2
    keep = np.column_stack(
        [r.need_behind[which] & (r.fixed != "ahead"), r.need_ahead[which] & (r.fixed != "behind")]
    )
    lin.add_rows(cols[keep], coefs[keep], lo[keep], hi[keep])


def reference_sides(
    rows: list[Rows],
    v_r: float,
    sp: SpeedLimits,
    ac: AccelLimits,
    length_m: float,
    n: int,
    dt: float,
) -> list[Choice] | None:
    """The side of every episode that the reference motion (``v_r`` throughout, u = 0, from s = 0)
    keeps at every check time, or None when it keeps no side of some episode or breaks a bound
    of the ``n``-step horizon (speed, acceleration, arrival by its end)."""
    if not (sp.min_ms <= v_r <= sp.max_ms and ac.min_ms2 <= 0.0 <= ac.max_ms2):
        return None
    if v_r * n * dt < length_m:
        return None
    sides: list[Choice] = []
    for r in rows:
        pos = v_r * (r.k * dt) + v_r * r.tau
        behind = not np.any(r.need_behind & (pos > r.s1))
        ahead = not np.any(r.need_ahead & (pos < r.s2))
        if r.fixed == "behind" or (r.fixed is None and behind and not ahead):
            if not behind:
                return None
            sides.append("behind")
        elif r.fixed == "ahead" or (r.fixed is None and ahead):
            if not ahead:
                return None
            sides.append("ahead")
        else:
            return None
    return sides


def with_quadratic_objective(
    model: model_pb2.ModelProto,
    s: NDArray[np.intp],
    v: NDArray[np.intp],
    u: NDArray[np.intp],
    s_ref: FloatArray,
    v_r: float,
    scale: float,
    weights: tuple[float, float, float],
) -> model_pb2.ModelProto:
    """The paper's quadratic objective on ``model``: one epigraph variable per step
    (z_k >= its quadratic terms), on which SCIP's outer approximation converges far faster than
    on one large quadratic objective."""
    q_s, q_v, r_w = weights
    m = mathopt.Model.from_model_proto(model)
    var = m.get_variable
    zs: list[mathopt.Variable] = []
    for k in range(len(s)):
        z = m.add_variable(lb=0.0)
        e_s = var(int(s[k])) - float(s_ref[k])
        e_v = var(int(v[k])) - v_r
        m.add_quadratic_constraint((scale * q_s) * (e_s * e_s) + (scale * q_v) * (e_v * e_v) <= z)
        zs.append(z)
    for k in range(len(u)):
        z = m.add_variable(lb=0.0)
        uk = var(int(u[k]))
        m.add_quadratic_constraint((scale * r_w) * (uk * uk) <= z)
        zs.append(z)
    m.minimize(mathopt.fast_sum(zs))
    return m.export_model(remove_names=True)


def violated_rows(
    r: Rows, side: str | None, s: FloatArray, v: FloatArray, u: FloatArray
) -> NDArray[np.bool_]:
    """Rows of an episode that a solution violates (beyond 1 mm) on the side it took."""
    pos = s[r.k] + v[r.k] * r.tau + 0.5 * u[r.k] * r.tau * r.tau
    if side == "behind":
        return r.need_behind & (pos > r.s1 + 1e-3)
    return r.need_ahead & (pos < r.s2 - 1e-3)


@dataclass(frozen=True)
class Solved:
    status: str
    objective: float
    s: FloatArray
    v: FloatArray
    u: FloatArray
    sides: list[Choice]


def enumerate_binaries(
    lin: LinearModel,
    added: list[NDArray[np.bool_]],
    binaries: list[int],
    lazily: Callable[[LinearModel, list[NDArray[np.bool_]]], Solved],
) -> Solved:
    """The best of the LPs with every combination of the few binaries fixed: the MILP's optimum
    (exactly, where the MILP stops within its gap), in less time than the MILP's branch and
    bound takes on these small problems. Ties go to the first combination (behind before
    ahead, the first episode slowest)."""
    betas = [b for b in binaries if b >= 0]
    best: Solved | None = None
    infeasible: SolveFailure | None = None
    for combo in itertools.product((0.0, 1.0), repeat=len(betas)):
        lp = lin.copy()
        for beta, value in zip(betas, combo, strict=True):
            lp.fix(beta, value)
        try:
            got = lazily(lp, [a.copy() for a in added])
        except SolveFailure as exc:
            if exc.reason != "infeasible":
                raise
            infeasible = exc
            continue
        if best is None or got.objective < best.objective:
            best = got
    if best is None:
        assert infeasible is not None
        raise infeasible
    return best
