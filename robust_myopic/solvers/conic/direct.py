"""The direct Clarabel path: re-solve a compiled problem without cvxpy's per-solve chain.

``get_problem_data`` re-applies the current parameter values to cvxpy's cached
parametric program; Clarabel is called on that data exactly as cvxpy's
interface would, with the cones of that same program, and the primal values are
written back by the variables' column offsets. The cache belongs to the
compiled program (:class:`Program`), so a new compilation never reuses another
program's cones.
"""

from __future__ import annotations

import warnings
from typing import Any

import clarabel
import cvxpy as cp
import cvxpy.settings as s
import numpy as np
import scipy.sparse as sp
from cvxpy.lin_ops.lin_op import CONSTANT_ID
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import (
    CLARABEL,
    dims_to_solver_cones,
)
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver

from ..._validate import FloatArray

__all__ = ["CLARABEL_STATUS", "SOLVED", "DirectCache", "LeanMap", "Program", "set_value",
           "solve_cvxpy", "solve_direct"]

#: The cvxpy statuses whose input a formulation reads (an inaccurate optimum too: the
#: certificate judges every input read, :mod:`.certify`).
SOLVED = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


#: Clarabel status name -> cvxpy status, exactly as cvxpy's own Clarabel interface maps it
#: (so the direct path and ``Problem.solve`` report the same statuses).
CLARABEL_STATUS: dict[str, str] = dict(CLARABEL.STATUS_MAP)


def set_value(leaf: Any, value: Any) -> None:
    """``leaf.value = value`` without cvxpy's per-assignment projection check.

    cvxpy's setter projects every value onto the leaf's attribute set (``nonneg``,
    ``symmetric``, …) and compares with ``allclose`` — about a tenth of a millisecond a
    call, dozens of calls a decision. A leaf with no attributes and no sparsity
    pattern projects onto itself, so the check reduces to the shape and to no NaN;
    those are checked here and the value is stored as cvxpy stores it (the same
    array, converted to float). Leaves with attributes go through the setter.

    Raises
    ------
    ValueError
        The shape differs from the leaf's, or the value has a NaN (cvxpy's own
        messages' meaning: "Invalid dimensions", "must be real").
    """
    if value is None or leaf.num_attributes or leaf.sparse_idx is not None:
        leaf.value = value
        return
    arr = np.asarray(value, dtype=float)
    if arr.shape != leaf.shape:
        raise ValueError(f"Invalid dimensions {arr.shape} for {type(leaf).__name__} value "
                         f"(expected {leaf.shape})")
    if np.isnan(arr).any():
        raise ValueError(f"{type(leaf).__name__} value must be real (it has a NaN)")
    leaf.save_value(arr)


class LeanMap:
    """The affine map from parameter values to Clarabel's data, applied in numpy.

    cvxpy's parametric program stores, for a DPP problem, the problem data as a
    fixed sparse matrix times the vector of parameter values (its
    ``ReducedMat``). ``get_problem_data`` applies it through the whole solving
    chain and scipy's generic constructors on every call; this applies the same
    products directly — ``values = R @ params`` on the cached sparsity pattern,
    ``A`` negated and ``b`` read off the offset column exactly as cvxpy's conic
    interface does — so one re-solve costs little more than Clarabel itself.
    Built from the first ``get_problem_data`` of the problem and checked
    against it (:meth:`of` returns None on any mismatch: the slow path stays).
    """

    def __init__(self, param_prog: Any) -> None:
        pp = param_prog
        self.size = int(pp.total_param_size) + 1
        self.const_col = int(pp.param_id_to_col[CONSTANT_ID])
        self.slots = [(pp.id_to_param[pid], int(col), int(pp.param_id_to_size[pid]))
                      for pid, col in pp.param_id_to_col.items() if pid != CONSTANT_ID]
        self.n = int(pp.x.size)
        ra = pp.reduced_A
        ra.cache(False)
        indices, indptr, shape = ra.problem_data_index
        self.R_A = sp.csr_matrix(ra.reduced_mat)
        self.rows = int(shape[0])
        cut = int(indptr[self.n])
        self.cut = cut
        self.A_indices = np.asarray(indices[:cut], dtype=np.int64)
        self.A_indptr = np.asarray(indptr[: self.n + 1], dtype=np.int64)
        self.b_rows = np.asarray(indices[cut:], dtype=np.int64)
        self.R_q = sp.csr_matrix(pp.q)
        self.P: tuple[Any, np.ndarray] | None = None  # the reduced matrix, upper-triangle mask
        # the matrices handed out: built once, their values overwritten by every apply
        self._A = _csc(np.zeros(cut), self.A_indices, self.A_indptr, (self.rows, self.n))
        self._P: Any = None
        if getattr(pp, "P", None) is not None:
            rp = pp.reduced_P
            rp.cache(False)
            p_idx, p_ptr, _ = rp.problem_data_index
            cols = np.repeat(np.arange(len(p_ptr) - 1), np.diff(p_ptr))
            upper = np.asarray(p_idx) <= cols  # the upper triangle Clarabel takes
            counts = np.bincount(cols[upper], minlength=self.n)
            self.P = (sp.csr_matrix(rp.reduced_mat), upper)
            self._P = _csc(np.zeros(int(upper.sum())), np.asarray(p_idx)[upper].astype(np.int64),
                           np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
                           (self.n, self.n))

    @classmethod
    def of(cls, data: dict[str, Any]) -> LeanMap | None:
        """The map of the problem behind ``data``, if it reproduces ``data`` exactly."""
        try:
            lean = cls(data[s.PARAM_PROB])
            P, q, A, b = lean.apply()
            ref_P = data.get(s.P)
            same = (np.array_equal(q, np.asarray(data[s.C], dtype=float))
                    and np.array_equal(b, np.asarray(data[s.B], dtype=float))
                    and abs(A - sp.csc_matrix(data[s.A])).max() == 0.0)
            if ref_P is not None:
                same = same and P is not None and abs(P - sp.triu(ref_P).tocsc()).max() == 0.0
            return lean if same else None
        except Exception:  # any other layout of cvxpy's internals: keep the slow path
            return None

    def apply(self) -> tuple[Any, FloatArray, Any, FloatArray]:
        """``(P upper triangle or None, q, A, b)`` for the parameters' current values.

        ``P`` and ``A`` belong to the map: the next call overwrites their values (a solver is
        built from them before that; Clarabel copies its data)."""
        vec = np.zeros(self.size)
        vec[self.const_col] = 1.0
        for param, col, size in self.slots:
            vec[col : col + size] = np.asarray(param.value, dtype=float).reshape(-1, order="F")
        vals = self.R_A @ vec
        np.negative(vals[: self.cut], out=self._A.data)
        b = np.zeros(self.rows)
        b[self.b_rows] = vals[self.cut :]
        q = np.asarray(self.R_q @ vec, dtype=float).reshape(-1)[: self.n]
        P = None
        if self.P is not None:
            R_P, upper = self.P
            self._P.data[:] = (R_P @ vec)[upper]
            P = self._P
        return P, q, self._A, b


def _csc(data: FloatArray, indices: np.ndarray, indptr: np.ndarray,
         shape: tuple[int, int]) -> Any:
    """A CSC matrix on exactly these arrays (its ``data`` is written in place later)."""
    out = sp.csc_matrix((data, indices, indptr), shape=shape)
    if not (np.array_equal(out.indices, indices) and np.array_equal(out.indptr, indptr)):
        raise ValueError("scipy reordered the cached sparsity pattern")
    return out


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
        return self.solve_arrays(*self.canonical(data), options)

    def solve_arrays(self, P: Any, q: FloatArray, A: Any, b: FloatArray,
                     options: dict[str, Any]) -> Any:
        """Clarabel on ``(P, q, A, b)`` (P upper triangular or None) with the cached cones."""
        if P is None:
            P = sp.csc_matrix((q.size, q.size))
        if A.shape != (self.rows, self.cols) or q.size != self.cols:
            raise cp.SolverError(
                f"canonical data of shape {A.shape} does not match the cached cones "
                f"({self.rows}, {self.cols}); the direct cache is stale"
            )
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
            if var.shape:
                set_value(var, chunk.reshape(var.shape, order="F"))
            elif var.num_attributes or np.isnan(chunk[0]):  # cvxpy's setter checks those
                var.value = float(chunk[0])
            else:  # what cvxpy's setter stores for a plain scalar, without its projection
                var.save_value(float(chunk[0]))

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
        #: The lean parameter map (None: use ``get_problem_data`` every solve).
        self.lean: LeanMap | None = None

    def cache(self, data: dict[str, Any]) -> DirectCache | None:
        """The direct cache, built from this problem's own data on first use."""
        if self._cache is _UNBUILT:
            self._cache = DirectCache.of(self.problem, data)
            if self._cache is not None:
                self.lean = LeanMap.of(data)
        return self._cache

    @property
    def ready(self) -> bool:
        """Whether solves can skip ``get_problem_data`` (cache and lean map built)."""
        return self._cache is not _UNBUILT and self._cache is not None and self.lean is not None


def solve_direct(program: Program, options: dict[str, Any]) -> tuple[str, float, int] | None:
    """DPP parameter update on cvxpy's cached parametric program, then Clarabel directly.

    The first solve of a program calls ``get_problem_data`` (which compiles it)
    and builds the lean map from that data (:class:`LeanMap`, checked against
    it); later solves apply the parameter values through that map in numpy.
    Clarabel is called on the data exactly as cvxpy's interface would, with the
    cones of this same program, and the primal values are read back by the
    variables' column offsets. Returns ``(status, solver time, iterations)``, or
    None when the program has no direct cache (then use :func:`solve_cvxpy`).
    """
    if program.ready:  # the lean map: parameter values -> Clarabel data in numpy
        cache = program.cache({})
        assert cache is not None and program.lean is not None
        sol = cache.solve_arrays(*program.lean.apply(), options)
    else:
        data, _, _ = program.problem.get_problem_data("CLARABEL", enforce_dpp=True)
        cache = program.cache(data)
        if cache is None:
            return None
        sol = cache.solve(data, options)
    status = CLARABEL_STATUS.get(str(sol.status), cp.SOLVER_ERROR)
    if status in SOLVED:
        cache.write_values(np.asarray(sol.x, dtype=float))
    else:
        cache.clear_values()
    return status, float(sol.solve_time), int(sol.iterations)


def solve_cvxpy(prob: cp.Problem, solver: str, options: dict[str, Any]) -> tuple[str, float, int]:
    """``Problem.solve`` through cvxpy (any installed solver): ``(status, time, iterations)``."""
    with warnings.catch_warnings():
        # "solution may be inaccurate": the status says so and the value is certified
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver=solver, **options)
    stats = prob.solver_stats
    solve_time = float(stats.solve_time or 0.0) if stats is not None else 0.0
    iters = int(stats.num_iters or 0) if stats is not None else 0
    return str(prob.status), solve_time, iters
