"""Shared machinery of the conic formulations (see ``formulations/conic-common.md``).

A conic formulation maximises a concave lower bound of the worst-case goodness

    max_u  - Σ_t w_t U_t(u) - Σ_r τ_r / h_r(u)²
    s.t.   U_t(u) >= max_z ‖c_t(u) + E_t(u) z - r_f‖²        (target terms; formulation-specific)
           h_r(u) <= a_rᵀ(c_r(u) - r_B) - h_Z(E_r(u)ᵀ a_r)    (repulsion terms)
           a_kᵀ c_k(u) - h_Z(E_k(u)ᵀ a_k) >= b_k + ρ_k        (every check point and piece)
           u in the decision box

where ``h_Z`` is the support function of the uncertainty set (exact: a sum of
absolute values over box scalars, of norms over ellipsoid blocks) and
``(a_k, b_k)`` a half-space separating the obstacle piece from the nominal
prediction at the reference input (an inner approximation of the free space:
feasible ⇒ safe). Every product of data is folded into a cvxpy Parameter in
numpy, so the problem is DPP: it is compiled once per controller and each cycle
only writes parameter values.

The value reported is *certified*: recomputed in numpy at the returned ``u``
from the formulation's bound (not read from the solver), so it is a lower bound
of the true worst case at that ``u`` up to floating point.
"""

from __future__ import annotations

import time
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..._validate import FloatArray, check_options, positive_float, positive_int
from ...decision import Decision
from ...errors import UnknownFormulationError
from ...goodness import LandingTerm, ObstacleRepulsion, TargetDistance
from ...problem import Problem
from ..exact.safety import UNSAFE, robust_halfspaces, screen

__all__ = ["ConicFormulation", "HalfspaceBlock", "Structure", "TargetBlock", "block_norms"]

#: Numerical solvers accepted (must support SOC, and PSD for the SDP formulation).
SOLVERS = ("CLARABEL", "SCS")

#: Extra slack (m) required of every robust half-space, so a solution that meets it to solver
#: tolerance is still strictly safe in the exact test.
SAFETY_TOL = 1e-6


def block_norms(W: Any, blocks: tuple[int, ...]) -> Any:
    """Support function rows ``Σ_blocks ‖W[:, block]‖`` of a cvxpy matrix expression."""
    if all(b == 1 for b in blocks):
        return cp.sum(cp.abs(W), axis=1)
    parts = []
    start = 0
    for size in blocks:
        parts.append(cp.norm(W[:, start : start + size], 2, axis=1))
        start += size
    return sum(parts[1:], parts[0])


def numpy_support(W: FloatArray, blocks: tuple[int, ...]) -> FloatArray:
    """Numpy twin of :func:`block_norms` (rows of ``W``)."""
    if not blocks:
        return np.zeros(W.shape[0])
    out = np.zeros(W.shape[0])
    start = 0
    for size in blocks:
        out += np.linalg.norm(W[:, start : start + size], axis=1)
        start += size
    return out


@dataclass(frozen=True)
class Structure:
    """What a compiled problem depends on; a change forces a recompilation."""

    m: int
    dim: int
    blocks: tuple[int, ...]
    terms: tuple[str, ...]
    n_checks: int
    pieces: int
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    @classmethod
    def of(cls, problem: Problem) -> Structure:
        """The structure of ``problem``."""
        obstacle = problem.goodness.obstacle
        kinds = tuple(
            "target" if isinstance(t, (TargetDistance, LandingTerm)) else
            ("repulsion" if t.tau > 0 else "none")
            for t in problem.goodness.terms
        )
        return cls(
            m=problem.n_inputs,
            dim=problem.term_points.dim,
            blocks=problem.blocks,
            terms=kinds,
            n_checks=problem.check_points.n_points,
            pieces=0 if obstacle is None else len(obstacle.pieces),
            lower=tuple(problem.decision_set.lower.tolist()),
            upper=tuple(problem.decision_set.upper.tolist()),
        )


class TargetBlock:
    """Parameters of one target term: ``a(u) = a0 + A1 u`` and ``B(u) = B0 + Σ u_i B1_i``.

    ``B`` is stored column-major as a ``(dim K,)`` vector and a ``(dim K, m)``
    matrix, so ``cp.reshape(..., (dim, K), order="F")`` recovers it.
    """

    def __init__(self, dim: int, K: int, m: int) -> None:
        self.dim, self.K, self.m = dim, K, m
        self.a0 = cp.Parameter(dim)
        self.A1 = cp.Parameter((dim, m))
        self.B0 = cp.Parameter(dim * K) if K else None
        self.B1 = cp.Parameter((dim * K, m)) if K else None

    def a(self, u: cp.Variable) -> Any:
        """``a(u)``."""
        return self.a0 + self.A1 @ u

    def B(self, u: cp.Variable) -> Any:
        """``B(u)`` as a ``(dim, K)`` expression (None when K = 0)."""
        if self.B0 is None or self.B1 is None:
            return None
        return cp.reshape(self.B0 + self.B1 @ u, (self.dim, self.K), order="F")

    def columns(self, u: cp.Variable) -> Any:
        """``B(u)ᵀ`` as a ``(K, dim)`` expression (rows are the columns of B)."""
        if self.B0 is None or self.B1 is None:
            return None
        return cp.reshape(self.B0 + self.B1 @ u, (self.K, self.dim), order="C")

    def assign(self, a0: FloatArray, A1: FloatArray, E0: FloatArray, E1: FloatArray) -> None:
        """Write the values: ``E0`` ``(dim, K)``, ``E1`` ``(dim, K, m)``."""
        self.a0.value = a0
        self.A1.value = A1
        if self.B0 is not None and self.B1 is not None:
            self.B0.value = E0.reshape(-1, order="F")
            self.B1.value = np.transpose(E1, (1, 0, 2)).reshape(self.K * self.dim, self.m)

    @staticmethod
    def evaluate(
        a0: FloatArray, A1: FloatArray, E0: FloatArray, E1: FloatArray, u: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Numpy ``(a(u), B(u))``."""
        return a0 + A1 @ u, E0 + np.einsum("dkm,m->dk", E1, u)


class HalfspaceBlock:
    """Robust half-space slacks ``g0 + g1 u - h_Z(W0 + W1 u)`` for ``n`` rows."""

    def __init__(self, n: int, K: int, m: int, blocks: tuple[int, ...]) -> None:
        self.n, self.K, self.m, self.blocks = n, K, m, blocks
        self.g0 = cp.Parameter(n)
        self.g1 = cp.Parameter((n, m))
        self.W0 = cp.Parameter(n * K) if K else None
        self.W1 = cp.Parameter((n * K, m)) if K else None

    def slack(self, u: cp.Variable) -> Any:
        """The slack expression (concave in u)."""
        expr = self.g0 + self.g1 @ u
        if self.W0 is not None and self.W1 is not None:
            W = cp.reshape(self.W0 + self.W1 @ u, (self.n, self.K), order="C")
            expr = expr - block_norms(W, self.blocks)
        return expr

    def assign(
        self, a: FloatArray, b: FloatArray, c0: FloatArray, C: FloatArray, E0: FloatArray,
        E1: FloatArray,
    ) -> None:
        """Fold ``a·c(u) - b - h_Z(E(u)ᵀa)`` into the parameters (``n`` rows)."""
        self.g0.value = np.einsum("nd,nd->n", a, c0) - b
        self.g1.value = np.einsum("nd,ndm->nm", a, C)
        if self.W0 is not None and self.W1 is not None:
            self.W0.value = np.einsum("nd,ndk->nk", a, E0).reshape(-1)
            self.W1.value = np.einsum("nd,ndkm->nkm", a, E1).reshape(self.n * self.K, self.m)

    def evaluate(self, u: FloatArray) -> FloatArray:
        """Numpy value of the slacks at ``u`` from the current parameter values."""
        val = np.asarray(self.g0.value) + np.asarray(self.g1.value) @ u
        if self.W0 is not None and self.W1 is not None:
            W = (np.asarray(self.W0.value) + np.asarray(self.W1.value) @ u).reshape(self.n, self.K)
            val = val - numpy_support(W, self.blocks)
        return np.asarray(val)


_CLARABEL_STATUS = {
    "Solved": cp.OPTIMAL,
    "AlmostSolved": cp.OPTIMAL_INACCURATE,
    "PrimalInfeasible": cp.INFEASIBLE,
    "AlmostPrimalInfeasible": cp.INFEASIBLE_INACCURATE,
    "DualInfeasible": cp.UNBOUNDED,
    "AlmostDualInfeasible": cp.UNBOUNDED_INACCURATE,
}


class _DirectCache:
    """Cones and variable columns of one canonicalisation of one cvxpy problem.

    Built from the data of the problem it belongs to and kept by that problem's
    :class:`_Program`, so it lives and dies with the compiled problem; every
    solve checks the data's shape against the cones before calling Clarabel.
    """

    def __init__(self, cones: list[Any], columns: list[tuple[cp.Variable, int]],
                 rows: int, cols: int) -> None:
        self.cones = cones
        self.columns = columns
        self.rows = rows
        self.cols = cols

    @classmethod
    def of(cls, prob: cp.Problem, data: dict[str, Any]) -> _DirectCache | None:
        """The cache, or None if a variable has no column (then use ``Problem.solve``)."""
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        param_prog = data["param_prob"]
        cols = param_prog.var_id_to_col
        if any(v.id not in cols for v in prob.variables()):
            return None
        columns = [(v, int(cols[v.id])) for v in prob.variables()]
        A = data["A"]
        return cls(dims_to_solver_cones(data["dims"]), columns, int(A.shape[0]),
                   int(A.shape[1]))

    def canonical(self, data: dict[str, Any]) -> tuple[Any, FloatArray, Any, FloatArray]:
        """``(P (upper triangle, CSC), q, A, b)`` of the current data."""
        q = np.asarray(data["c"], dtype=float)
        P = data.get("P")
        P = sp.csc_matrix((q.size, q.size)) if P is None else sp.triu(P).tocsc()
        A = sp.csc_matrix(data["A"])
        if A.shape != (self.rows, self.cols) or q.size != self.cols:
            raise cp.SolverError(
                f"canonical data of shape {A.shape} does not match the cached cones "
                f"({self.rows}, {self.cols}); the direct cache is stale"
            )
        return P, q, A, np.asarray(data["b"], dtype=float)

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


class _Program:
    """One compiled cvxpy problem and the direct-Clarabel cache of that same problem.

    The cache is an attribute of the program, not an entry of a table keyed by
    ``id(problem)``: a new compilation makes a new program with an empty cache,
    so a later problem can never reuse the cones of a freed one.
    """

    def __init__(self, problem: cp.Problem) -> None:
        self.problem = problem
        self._cache: Any = _UNBUILT

    def cache(self, data: dict[str, Any]) -> _DirectCache | None:
        """The direct cache, built from this problem's own data on first use."""
        if self._cache is _UNBUILT:
            self._cache = _DirectCache.of(self.problem, data)
        return self._cache


class _Compiled:
    """One compiled cvxpy problem and its parameter blocks."""

    def __init__(self, formulation: ConicFormulation, problem: Problem) -> None:
        self.structure = Structure.of(problem)
        st = self.structure
        K = int(sum(st.blocks))
        self.u = cp.Variable(st.m)
        u = self.u
        self.targets: dict[int, TargetBlock] = {}
        self.repulsions: dict[int, tuple[HalfspaceBlock, cp.Variable]] = {}
        self.target_vars: dict[int, dict[str, Any]] = {}
        objective = []
        constraints = [u >= np.array(st.lower), u <= np.array(st.upper)]
        for t, kind in enumerate(st.terms):
            term = problem.goodness.terms[t]
            if kind == "target":
                assert isinstance(term, (TargetDistance, LandingTerm))
                block = TargetBlock(st.dim, K, st.m)
                bound, cons, extra = formulation.target_bound(block, u, st.blocks)
                self.targets[t] = block
                self.target_vars[t] = extra
                objective.append(term.weight * bound)
                constraints += cons
            elif kind == "repulsion":
                assert isinstance(term, ObstacleRepulsion)
                hs = HalfspaceBlock(1, K, st.m, st.blocks)
                h = cp.Variable()
                self.repulsions[t] = (hs, h)
                constraints += [h <= hs.slack(u)[0], h >= formulation.h_min]
                objective.append(term.tau * cp.power(h, -2))
        self.pairs: HalfspaceBlock | None = None
        #: The separating half-spaces ``(A, b)`` of the last linearisation (rows as in pairs).
        self.pair_halfspaces: tuple[FloatArray, FloatArray] | None = None
        if st.n_checks and st.pieces:
            self.pairs = HalfspaceBlock(st.n_checks * st.pieces, K, st.m, st.blocks)
            constraints.append(self.pairs.slack(u) >= 0)
        total = sum(objective[1:], objective[0]) if objective else cp.Constant(0.0)
        self.problem = cp.Problem(cp.Minimize(total), constraints)
        self.program = _Program(self.problem)
        if not self.problem.is_dcp(dpp=True):  # type: ignore[call-arg]  # pragma: no cover
            raise AssertionError(f"{formulation.name} is not DPP")


class ConicFormulation(ABC):
    """A conic formulation of the robust step (abstract; see module docstring).

    Parameters
    ----------
    options : dict, optional
        ``passes`` (int, default 2): solves per start, each re-linearising the
        obstacle half-spaces and repulsion directions at the previous pass's
        solution; ``starts`` (int, default 1): extra linearisation points taken
        from the best admissible points of a coarse grid of the decision set
        (nominal goodness, certified screen), besides the previous decision;
        ``start_budget`` (int, default 64): size of that grid; ``h_min`` (float,
        default 1e-3): lower bound of the repulsion distance variable;
        ``solver_options`` (dict): passed to the solver; ``direct`` (bool,
        default True): with Clarabel, re-solve through the cached parametric
        program and a direct Clarabel call instead of ``Problem.solve``.
    solver : str, optional
        ``"CLARABEL"`` (default) or another installed cvxpy solver in
        :data:`SOLVERS`.
    """

    #: Registry name.
    name: str
    OPTIONS = ("passes", "h_min", "solver_options", "starts", "start_budget", "direct")

    def __init__(self, options: dict[str, Any] | None = None, solver: str | None = None) -> None:
        check_options(options, self.OPTIONS, f"the {self.name} formulation")
        opts = dict(options or {})
        self.passes = positive_int(opts.get("passes", 2), "passes")
        self.h_min = positive_float(opts.get("h_min", 1e-3), "h_min")
        self.solver_options: dict[str, Any] = dict(opts.get("solver_options") or {})
        self.starts = positive_int(opts.get("starts", 1), "starts", minimum=0)
        self.start_budget = positive_int(opts.get("start_budget", 64), "start_budget", minimum=2)
        name = "CLARABEL" if solver is None else str(solver).upper()
        if name not in SOLVERS or name not in cp.installed_solvers():
            valid = [s for s in SOLVERS if s in cp.installed_solvers()]
            raise UnknownFormulationError(
                f"unknown or unavailable solver {solver!r} for {self.name}; valid solvers are "
                f"{valid}"
            )
        self.solver = name
        #: Use the direct Clarabel path (DPP update + clarabel call) instead of Problem.solve.
        self.direct = bool(opts.get("direct", True))
        self.last_solver_time = 0.0
        self._compiled: _Compiled | None = None
        self._fallback: tuple[_Program, cp.Variable, HalfspaceBlock] | None = None
        self.compilations = 0
        self.solves = 0

    # -- formulation-specific ----------------------------------------------------------------
    @abstractmethod
    def target_bound(
        self, block: TargetBlock, u: cp.Variable, blocks: tuple[int, ...]
    ) -> tuple[Any, list[Any], dict[str, Any]]:
        """Return (expression U ≥ max_z ‖a(u) + B(u) z‖², constraints, named variables)."""

    @abstractmethod
    def certify_target(
        self, a: FloatArray, B: FloatArray, blocks: tuple[int, ...], extra: dict[str, Any]
    ) -> float:
        """A numpy upper bound of ``max_z ‖a + B z‖²`` valid at the returned point."""

    # -- compile / update -------------------------------------------------------------------
    @property
    def compiled_problem(self) -> cp.Problem | None:
        """The compiled cvxpy problem (None before the first decision)."""
        return None if self._compiled is None else self._compiled.problem

    def _compile(self, problem: Problem) -> float:
        start = time.perf_counter()
        self._compiled = _Compiled(self, problem)
        self._fallback = None
        self._assign(problem, problem.reference_u)
        self._compiled.problem.get_problem_data(self.solver, enforce_dpp=True)
        self.compilations += 1
        return time.perf_counter() - start

    def _assign(self, problem: Problem, reference: FloatArray) -> None:
        """Write every parameter for ``problem``, linearising at ``reference``."""
        comp = self._compiled
        assert comp is not None
        tp = problem.term_points
        ref_terms = tp.center(reference[None])[0]
        for t, block in comp.targets.items():
            term = problem.goodness.terms[t]
            assert isinstance(term, (TargetDistance, LandingTerm))
            block.assign(tp.c0[t] - term.target, tp.C[t], tp.E0[t], tp.E1[t])
        for t, (hs, _) in comp.repulsions.items():
            term = problem.goodness.terms[t]
            assert isinstance(term, ObstacleRepulsion)
            rel = ref_terms[t] - term.center
            norm = float(np.linalg.norm(rel))
            a = rel / norm if norm > 1e-12 else np.eye(rel.size)[0]
            hs.assign(a[None], np.array([float(a @ term.center)]), tp.c0[t : t + 1],
                      tp.C[t : t + 1], tp.E0[t : t + 1], tp.E1[t : t + 1])
        if comp.pairs is not None:
            obstacle = problem.goodness.obstacle
            assert obstacle is not None
            cp_ = problem.check_points
            ref_checks = cp_.center(reference[None])[0]
            ref_gens = cp_.generators(reference[None])[0]
            slices = problem.block_slices()
            A, b = [], []
            for piece in obstacle.pieces:
                a_q, b_q, _ = robust_halfspaces(
                    piece, ref_checks, ref_gens, slices,
                    refine_below=float(problem.check_radius.max()) + 1e-9,
                )
                A.append(a_q)
                b.append(b_q + problem.check_radius + SAFETY_TOL)
            # row order: piece-major, then check point
            Q = len(obstacle.pieces)
            comp.pair_halfspaces = (np.concatenate(A), np.concatenate(b))
            comp.pairs.assign(
                np.concatenate(A), np.concatenate(b), np.tile(cp_.c0, (Q, 1)),
                np.tile(cp_.C, (Q, 1, 1)), np.tile(cp_.E0, (Q, 1, 1)),
                np.tile(cp_.E1, (Q, 1, 1, 1)),
            )

    # -- certification ------------------------------------------------------------------------
    def certified_value(self, problem: Problem, u: FloatArray) -> tuple[float, bool]:
        """``(certified lower bound of the worst-case goodness at u, hard constraints certified)``.

        Uses the current parameter values (the linearisation of the last pass).
        """
        comp = self._compiled
        assert comp is not None
        tp = problem.term_points
        value = 0.0
        for t, term in enumerate(problem.goodness.terms):
            if t in comp.targets:
                assert isinstance(term, (TargetDistance, LandingTerm))
                a, B = TargetBlock.evaluate(tp.c0[t] - term.target, tp.C[t], tp.E0[t],
                                            tp.E1[t], u)
                extra = {k: (None if v.value is None else np.asarray(v.value))
                         for k, v in comp.target_vars[t].items()}
                value -= term.weight * self.certify_target(a, B, problem.blocks, extra)
            elif t in comp.repulsions:
                assert isinstance(term, ObstacleRepulsion)
                h = float(comp.repulsions[t][0].evaluate(u)[0])
                value += -np.inf if h <= 0 else -term.tau / h**2
        safe = True
        if comp.pairs is not None:
            slack = comp.pairs.evaluate(u)
            safe = bool(np.all(slack >= -SAFETY_TOL * 0.5))
        return value, safe

    # -- solve ------------------------------------------------------------------------------
    def _run(self, program: _Program) -> tuple[str, float, int]:
        """Solve a compiled problem: (status, solver time, iterations).

        Any exception of the modelling layer or the numerical solver becomes a
        ``"solver_error: ..."`` status (the decision then falls back), never a
        traceback.
        """
        try:
            if self.solver == "CLARABEL" and self.direct:
                return self._run_direct(program)
            return self._run_cvxpy(program.problem)
        except Exception as exc:  # any solver failure is a recorded fallback
            for var in program.problem.variables():
                var.value = None
            return f"solver_error: {type(exc).__name__}: {exc}", 0.0, 0

    def _run_direct(self, program: _Program) -> tuple[str, float, int]:
        """DPP parameter update on cvxpy's cached parametric program, then Clarabel directly.

        ``get_problem_data`` re-applies the current parameter values to the
        cached canonical program (no recompilation); Clarabel is called on that
        data exactly as cvxpy's interface would, with the cones of this same
        program (:class:`_Program`), and the primal values are read back by the
        variables' column offsets. Saves cvxpy's per-solve chain/solution
        overhead (see the benchmark's overhead ratio).
        """
        prob = program.problem
        data, _, _ = prob.get_problem_data("CLARABEL", enforce_dpp=True)
        cache = program.cache(data)
        if cache is None:
            return self._run_cvxpy(prob)
        sol = cache.solve(data, self.solver_options)
        self.solves += 1
        status = _CLARABEL_STATUS.get(str(sol.status), cp.SOLVER_ERROR)
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            cache.write_values(np.asarray(sol.x, dtype=float))
        else:
            cache.clear_values()
        self.last_solver_time = float(sol.solve_time)
        return status, float(sol.solve_time), int(sol.iterations)

    def _run_cvxpy(self, prob: cp.Problem) -> tuple[str, float, int]:
        """``Problem.solve`` through cvxpy (any installed solver)."""
        with warnings.catch_warnings():
            # "solution may be inaccurate": the status says so and the value is certified
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=self.solver, **self.solver_options)
        stats = prob.solver_stats
        solve_time = float(stats.solve_time or 0.0) if stats is not None else 0.0
        iters = int(stats.num_iters or 0) if stats is not None else 0
        self.solves += 1
        return str(prob.status), solve_time, iters

    def solve(self, problem: Problem) -> Decision:
        """One decision: solve, re-linearise (``passes``), certify, fall back if needed."""
        start = time.perf_counter()
        compile_time = 0.0
        recompiled = False
        if self._compiled is None or self._compiled.structure != Structure.of(problem):
            recompiled = self._compiled is not None
            compile_time = self._compile(problem)
        comp = self._compiled
        assert comp is not None
        box = problem.decision_set
        best: tuple[float, FloatArray] | None = None
        solver_time = 0.0
        iterations = 0
        statuses: list[str] = []
        for start_u in self._references(problem):
            reference = start_u
            for p in range(self.passes):
                self._assign(problem, reference)
                status, t_solve, iters = self._run(comp.program)
                solver_time += t_solve
                iterations += iters
                statuses.append(status)
                if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or comp.u.value is None:
                    break
                u = box.clip(np.asarray(comp.u.value, dtype=float))
                value, safe = self.certified_value(problem, u)
                if safe and np.isfinite(value) and (best is None or value > best[0]):
                    best = (value, u)
                if p + 1 < self.passes:
                    reference = u
        details: dict[str, Any] = {
            "solver": self.solver, "statuses": statuses, "recompiled": recompiled,
            "compilations": self.compilations,
        }
        if best is not None:
            value, u = best
            return Decision(
                u=u, value=value, lower_bound=value, status="optimal", formulation=self.name,
                wall_time_s=time.perf_counter() - start, compile_time_s=compile_time,
                solve_time_s=solver_time, iterations=iterations,
                exhaustive={"outer": True, "inner": False, "safety": False},
                details=details,
            )
        infeasible = bool(statuses) and statuses[0] in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
        u_fb, how = self._fallback_input(problem)
        details["fallback_reason"] = statuses[-1] if statuses else "no solve"
        return Decision(
            u=u_fb, value=-np.inf, lower_bound=-np.inf,
            status="infeasible" if infeasible else "solver_error", formulation=self.name,
            fallback=how, wall_time_s=time.perf_counter() - start, compile_time_s=compile_time,
            solve_time_s=solver_time, iterations=iterations,
            exhaustive={"outer": True, "inner": False, "safety": False}, details=details,
        )

    def _references(self, problem: Problem) -> list[FloatArray]:
        """Linearisation points: the previous decision, then the best coarse-grid points."""
        box = problem.decision_set
        refs = [box.clip(problem.reference_u)]
        if self.starts == 0:
            return refs
        m = box.dim
        k = max(2, round(self.start_budget ** (1.0 / m)))
        grid = box.grid(k)
        value = problem.nominal_value(grid)
        status = screen(problem, grid).status
        value = np.where(status == UNSAFE, -np.inf, value)
        order = np.argsort(-value, kind="stable")
        for i in order[: self.starts]:
            if np.isfinite(value[i]):
                refs.append(grid[i])
        return refs

    def _fallback_input(self, problem: Problem) -> tuple[FloatArray, str]:
        """The input maximising the worst robust half-space slack, else the previous input."""
        comp = self._compiled
        assert comp is not None
        box = problem.decision_set
        if comp.pairs is None:
            return box.clip(problem.reference_u), "previous"
        if self._fallback is None:
            st = comp.structure
            u = cp.Variable(st.m)
            s = cp.Variable()
            hs = HalfspaceBlock(comp.pairs.n, int(sum(st.blocks)), st.m, st.blocks)
            prob = cp.Problem(
                cp.Maximize(s),
                [hs.slack(u) >= s, u >= np.array(st.lower), u <= np.array(st.upper)],
            )
            self._fallback = (_Program(prob), u, hs)
        program, u, hs = self._fallback
        for p_src, p_dst in ((comp.pairs.g0, hs.g0), (comp.pairs.g1, hs.g1),
                             (comp.pairs.W0, hs.W0), (comp.pairs.W1, hs.W1)):
            if p_src is not None and p_dst is not None:
                p_dst.value = p_src.value
        status, _, _ = self._run(program)
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and u.value is not None:
            return box.clip(np.asarray(u.value, dtype=float)), "max_clearance"
        return box.clip(problem.reference_u), "previous"
