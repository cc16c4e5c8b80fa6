"""The direct Clarabel path: re-solve a compiled problem without cvxpy's per-solve chain.

``get_problem_data`` re-applies the current parameter values to cvxpy's cached
parametric program; Clarabel is called on that data exactly as cvxpy's
interface would, with the cones of that same program, and the primal values are
written back by the variables' column offsets. The cache belongs to the
compiled program (:class:`Program`), so a new compilation never reuses another
program's cones.
"""

from __future__ import annotations

from typing import Any

import clarabel
import cvxpy as cp
import cvxpy.settings as s
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import (
    CLARABEL,
    dims_to_solver_cones,
)
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver

from ..._validate import FloatArray

__all__ = ["CLARABEL_STATUS", "DirectCache", "Program"]


#: Clarabel status name -> cvxpy status, exactly as cvxpy's own Clarabel interface maps it
#: (so the direct path and ``Problem.solve`` report the same statuses).
CLARABEL_STATUS: dict[str, str] = dict(CLARABEL.STATUS_MAP)


class DirectCache:
    """Cones and variable columns of one canonicalisation of one cvxpy problem.

    Built from the data of the problem it belongs to and kept by that problem's
    :class:`Program`, so it lives and dies with the compiled problem; every
    solve checks the data's shape against the cones before calling Clarabel.
    """

    def __init__(self, cones: list[Any], columns: list[tuple[cp.Variable, int]],
                 rows: int, cols: int) -> None:
        self.cones = cones
        self.columns = columns
        self.rows = rows
        self.cols = cols

    @classmethod
    def of(cls, prob: cp.Problem, data: dict[str, Any]) -> DirectCache | None:
        """The cache, or None if a variable has no column (then use ``Problem.solve``)."""
        param_prog = data[s.PARAM_PROB]
        cols = param_prog.var_id_to_col
        if any(v.id not in cols for v in prob.variables()):
            return None
        columns = [(v, int(cols[v.id])) for v in prob.variables()]
        A = data[s.A]
        return cls(dims_to_solver_cones(data[ConicSolver.DIMS]), columns, int(A.shape[0]),
                   int(A.shape[1]))

    def canonical(self, data: dict[str, Any]) -> tuple[Any, FloatArray, Any, FloatArray]:
        """``(P (upper triangle, CSC), q, A, b)`` of the current data."""
        q = np.asarray(data[s.C], dtype=float)
        P = data.get(s.P)
        P = sp.csc_matrix((q.size, q.size)) if P is None else sp.triu(P).tocsc()
        A = sp.csc_matrix(data[s.A])
        if A.shape != (self.rows, self.cols) or q.size != self.cols:
            raise cp.SolverError(
                f"canonical data of shape {A.shape} does not match the cached cones "
                f"({self.rows}, {self.cols}); the direct cache is stale"
            )
        return P, q, A, np.asarray(data[s.B], dtype=float)

    def solve(self, data: dict[str, Any], options: dict[str, Any]) -> Any:
        """Clarabel on the current data with the cached cones."""
        P, q, A, b = self.canonical(data)
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, value in options.items():
            setattr(settings, key, value)
        return clarabel.DefaultSolver(P, q, A, b, self.cones, settings).solve()

    def write_values(self, x: FloatArray) -> None:
        """Write the primal solution into the cvxpy variables."""
        for var, col in self.columns:
            size = int(np.prod(var.shape)) if var.shape else 1
            chunk = x[col : col + size]
            var.value = chunk.reshape(var.shape, order="F") if var.shape else float(chunk[0])

    def clear_values(self) -> None:
        """Forget the variables' values (no solution)."""
        for var, _ in self.columns:
            var.value = None


_UNBUILT = object()


class Program:
    """One compiled cvxpy problem and the direct-Clarabel cache of that same problem.

    The cache is an attribute of the program, not an entry of a table keyed by
    ``id(problem)``: a new compilation makes a new program with an empty cache,
    so a later problem can never reuse the cones of a freed one.
    """

    def __init__(self, problem: cp.Problem) -> None:
        self.problem = problem
        self._cache: Any = _UNBUILT

    def cache(self, data: dict[str, Any]) -> DirectCache | None:
        """The direct cache, built from this problem's own data on first use."""
        if self._cache is _UNBUILT:
            self._cache = DirectCache.of(self.problem, data)
        return self._cache
