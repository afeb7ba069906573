"""A linear model built from numpy arrays straight into MathOpt's ModelProto, and its solve (pure).

MathOpt's Python ``Model`` builds each constraint through operator overloading, normalisation and
one C++ call per coefficient: 0.1-0.3 ms a constraint, which made the model building, not HiGHS,
most of a deconfliction's time (0.9 s of 1.9 s for an 8-aircraft fleet). :class:`LinearModel`
takes whole blocks of rows as arrays of columns and coefficients and writes the proto that
``Model.export_model(remove_names=True)`` would: variables and rows numbered in the order they were
added, matrix entries sorted by (row, column), zero coefficients left out. The same proto goes to
the same solver, so the solution is the one the ``Model`` gave (tests/test_timing_fast.py compares
the two). :func:`solve` calls the solver that ``mathopt.solve`` calls and reads only the primal
solution and the termination, not every dual value and basis status.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ortools.math_opt import model_pb2, solution_pb2
from ortools.math_opt.core.python import solver as core_solver
from ortools.math_opt.python import callback, init_arguments, mathopt, model_parameters

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


class LinearModel:
    """Variables and linear rows added in blocks; :meth:`proto` writes the MathOpt model."""

    def __init__(self) -> None:
        self._var_lb: list[FloatArray] = []
        self._var_ub: list[FloatArray] = []
        self._var_int: list[NDArray[np.bool_]] = []
        self.n_vars = 0
        self._row_lb: list[FloatArray] = []
        self._row_ub: list[FloatArray] = []
        self._cols: list[IntArray] = []
        self._coefs: list[FloatArray] = []
        self.n_rows = 0
        self._obj_ids: IntArray = np.zeros(0, dtype=np.intp)
        self._obj_coefs: FloatArray = np.zeros(0)
        self._fixed: dict[int, float] = {}

    def copy(self) -> LinearModel:
        """An independent copy (rows added to either later do not reach the other)."""
        twin = LinearModel()
        twin.__dict__.update(
            {k: (list(v) if isinstance(v, list) else v) for k, v in vars(self).items()}
        )
        twin._fixed = dict(self._fixed)
        return twin

    def fix(self, var: int, value: float) -> None:
        """Variable ``var`` fixed to ``value`` (a continuous variable of bounds [value, value])."""
        self._fixed[int(var)] = float(value)

    def add_variables(
        self, count: int, lb: ArrayLike, ub: ArrayLike, integer: bool = False
    ) -> IntArray:
        """``count`` variables with bounds ``lb``, ``ub`` (scalars or arrays); their ids."""
        self._var_lb.append(np.broadcast_to(np.asarray(lb, dtype=np.float64), (count,)).copy())
        self._var_ub.append(np.broadcast_to(np.asarray(ub, dtype=np.float64), (count,)).copy())
        self._var_int.append(np.full(count, integer))
        ids = np.arange(self.n_vars, self.n_vars + count, dtype=np.intp)
        self.n_vars += count
        return ids

    def add_rows(self, cols: ArrayLike, coefs: ArrayLike, lb: ArrayLike, ub: ArrayLike) -> None:
        """Rows lb <= sum_j coefs[i, j] x[cols[i, j]] <= ub, one per line of the (m, K) arrays
        ``cols`` and ``coefs`` (a column may be -1: no term; terms of a row name distinct
        columns). ``lb`` and ``ub`` are scalars or (m,) arrays."""
        c = np.atleast_2d(np.asarray(cols, dtype=np.intp))
        a = np.broadcast_to(np.asarray(coefs, dtype=np.float64), c.shape)
        m = c.shape[0]
        if m == 0:
            return
        self._cols.append(c)
        self._coefs.append(np.array(a))
        self._row_lb.append(np.broadcast_to(np.asarray(lb, dtype=np.float64), (m,)).copy())
        self._row_ub.append(np.broadcast_to(np.asarray(ub, dtype=np.float64), (m,)).copy())
        self.n_rows += m

    def minimize(self, ids: ArrayLike, coefs: ArrayLike) -> None:
        """The linear objective sum coefs * x[ids] (ids distinct), to be minimised."""
        self._obj_ids = np.asarray(ids, dtype=np.intp)
        self._obj_coefs = np.broadcast_to(
            np.asarray(coefs, dtype=np.float64), self._obj_ids.shape
        ).copy()

    def proto(self) -> model_pb2.ModelProto:
        """The model as ``mathopt.Model.export_model(remove_names=True)`` writes it."""
        p = model_pb2.ModelProto()
        var = p.variables
        var.ids.extend(range(self.n_vars))
        lb, ub = np.concatenate(self._var_lb), np.concatenate(self._var_ub)
        integer = np.concatenate(self._var_int)
        if self._fixed:
            ids = np.fromiter(self._fixed, dtype=np.intp)
            lb[ids] = ub[ids] = np.fromiter(self._fixed.values(), dtype=np.float64)
            integer[ids] = False
        var.lower_bounds.extend(lb.tolist())
        var.upper_bounds.extend(ub.tolist())
        var.integers.extend(integer.tolist())
        keep = self._obj_coefs != 0.0
        order = np.argsort(self._obj_ids[keep], kind="stable")
        obj = p.objective.linear_coefficients
        obj.ids.extend(self._obj_ids[keep][order].tolist())
        obj.values.extend(self._obj_coefs[keep][order].tolist())
        if self.n_rows == 0:
            return p
        rows = p.linear_constraints
        rows.ids.extend(range(self.n_rows))
        rows.lower_bounds.extend(np.concatenate(self._row_lb).tolist())
        rows.upper_bounds.extend(np.concatenate(self._row_ub).tolist())
        row_parts, col_parts, coef_parts = [], [], []
        first = 0
        for c, a in zip(self._cols, self._coefs, strict=True):
            r = np.broadcast_to(np.arange(first, first + c.shape[0])[:, None], c.shape)
            live = (c >= 0) & (a != 0.0)
            row_parts.append(r[live])
            col_parts.append(c[live])
            coef_parts.append(a[live])
            first += c.shape[0]
        r_all = np.concatenate(row_parts)
        c_all = np.concatenate(col_parts)
        a_all = np.concatenate(coef_parts)
        order = np.lexsort((c_all, r_all))
        mat = p.linear_constraint_matrix
        mat.row_ids.extend(r_all[order].tolist())
        mat.column_ids.extend(c_all[order].tolist())
        mat.coefficients.extend(a_all[order].tolist())
        return p


@dataclass(frozen=True)
class Outcome:
    """What a solve returned: the termination and, when there is one, the best primal solution."""

    reason: mathopt.TerminationReason
    detail: str
    #: the best primal feasible solution, indexed by variable id (None: no feasible solution)
    values: FloatArray | None
    objective: float


def solve(
    model: model_pb2.ModelProto,
    solver_type: mathopt.SolverType,
    params: mathopt.SolveParameters,
) -> Outcome:
    """Solve ``model`` with the solver ``mathopt.solve`` uses (raises what it raises)."""
    result = core_solver.solve(
        model,
        solver_type.value,
        init_arguments.StreamableSolverInitArguments().to_proto(),
        params.to_proto(),
        model_parameters.ModelSolveParameters().to_proto(),
        None,
        callback.CallbackRegistration().to_proto(),
        None,
        None,
    )
    reason = mathopt.TerminationReason(result.termination.reason)
    values: FloatArray | None = None
    objective = float("nan")
    if result.solutions:
        primal = result.solutions[0].primal_solution
        if primal.feasibility_status == solution_pb2.SOLUTION_STATUS_FEASIBLE:
            values = np.zeros(len(model.variables.ids))
            vv = primal.variable_values
            values[np.asarray(vv.ids, dtype=np.intp)] = np.asarray(vv.values, dtype=np.float64)
            objective = float(primal.objective_value)
    return Outcome(reason, result.termination.detail, values, objective)
