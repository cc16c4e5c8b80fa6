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
from typing import Any

import cvxpy as cp
import numpy as np

from ..._validate import FloatArray, check_options, positive_float, positive_int
from ...decision import Decision, Fallback, exhaustive_flags
from ...errors import UnknownFormulationError
from ...goodness import LandingTerm, ObstacleRepulsion, TargetDistance
from ...problem import Problem
from ..exact import UNSAFE, robust_halfspaces, screen
from .compiled import Compiled
from .direct import CLARABEL_STATUS, Program
from .parameters import HalfspaceBlock, Structure, TargetBlock

__all__ = ["SAFETY_TOL", "SOLVERS", "ConicFormulation"]

#: Numerical solvers accepted (must support SOC, and PSD for the SDP formulation).
SOLVERS = ("CLARABEL", "SCS")

#: Extra slack (m) required of every robust half-space, so a solution that meets it to solver
#: tolerance is still strictly safe in the exact test.
SAFETY_TOL = 1e-6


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
        self._compiled: Compiled | None = None
        self._fallback: tuple[Program, cp.Variable, HalfspaceBlock] | None = None
        self.compilations = 0
        self.solves = 0

    # -- formulation-specific ----------------------------------------------------------------
    @abstractmethod
    def target_bound(
        self, block: TargetBlock, u: cp.Variable, blocks: tuple[int, ...]
    ) -> tuple[Any, list[Any], dict[str, Any]]:
        """Return (expression U ≥ max_z ‖a(u) + B(u) z‖², constraints, named variables).

        Called only with uncertain scalars (``block.K > 0``); the nominal case
        is the squared distance for every formulation.
        """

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
        self._compiled = Compiled(self, problem)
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
    def _run(self, program: Program) -> tuple[str, float, int]:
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

    def _run_direct(self, program: Program) -> tuple[str, float, int]:
        """DPP parameter update on cvxpy's cached parametric program, then Clarabel directly.

        ``get_problem_data`` re-applies the current parameter values to the
        cached canonical program (no recompilation); Clarabel is called on that
        data exactly as cvxpy's interface would, with the cones of this same
        program (:class:`Program`), and the primal values are read back by the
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
        status = CLARABEL_STATUS.get(str(sol.status), cp.SOLVER_ERROR)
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
                exhaustive=exhaustive_flags(outer=True),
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
            exhaustive=exhaustive_flags(outer=True), details=details,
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

    def _fallback_input(self, problem: Problem) -> tuple[FloatArray, Fallback]:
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
            self._fallback = (Program(prob), u, hs)
        program, u, hs = self._fallback
        for p_src, p_dst in ((comp.pairs.g0, hs.g0), (comp.pairs.g1, hs.g1),
                             (comp.pairs.W0, hs.W0), (comp.pairs.W1, hs.W1)):
            if p_src is not None and p_dst is not None:
                p_dst.value = p_src.value
        status, _, _ = self._run(program)
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and u.value is not None:
            return box.clip(np.asarray(u.value, dtype=float)), "max_clearance"
        return box.clip(problem.reference_u), "previous"
