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

import hashlib
import time
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from ..._validate import FloatArray, check_options, positive_float, positive_int
from ...decision import Decision, Fallback, exhaustive_flags
from ...errors import InvalidParameterError, UnknownFormulationError
from ...goodness import LandingTerm, ObstacleRepulsion, TargetDistance
from ...obstacles import ConvexObstacle
from ...problem import Problem
from ..exact import UNSAFE, robust_halfspaces, screen
from .compiled import Compiled
from .direct import CLARABEL_STATUS, Program
from .parameters import HalfspaceBlock, HalfspaceRows, Structure, TargetBlock

__all__ = ["FALLBACKS", "MIN_SLOTS", "SAFETY_TOL", "SLOT_STEP", "SOLVERS", "ConicFormulation"]

#: Numerical solvers accepted (must support SOC, and PSD for the SDP formulation).
SOLVERS = ("CLARABEL", "SCS")

#: Fallbacks of a decision with no certified optimum (option ``fallback``).
FALLBACKS = ("elastic", "max_clearance")

#: Robust half-space slots of a compiled problem at least (see the ``prune`` option), and the
#: step they grow by (twice the rows needed, rounded up to it).
MIN_SLOTS = 128
SLOT_STEP = 32

#: Extra slack (m) required of every robust half-space, so a solution that meets it to solver
#: tolerance is still strictly safe in the exact test.
SAFETY_TOL = 1e-6


@dataclass
class _Chain:
    """The passes from one start: certified safe candidates, statuses and costs."""

    candidates: list[tuple[float, FloatArray]] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    solver_time: float = 0.0
    iterations: int = 0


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
        program and a direct Clarabel call instead of ``Problem.solve``;
        ``prune`` (bool, default True): hold only the robust half-space rows
        that may be active on the decision set (a row whose lower bound over the
        whole box is positive is redundant: the feasible set, so the decision,
        is the same), in slots that grow (one recompilation) when more are needed;
        redundant pairs are also not refined. Certification always checks every row;
        ``fallback`` (``"elastic"``, default, or ``"max_clearance"``): the input
        of a decision with no certified optimum — the goal's optimum among the
        inputs of least total robust half-space violation, or the input
        maximising the worst robust slack (also the elastic one's backup).
    solver : str, optional
        ``"CLARABEL"`` (default) or another installed cvxpy solver in
        :data:`SOLVERS`.
    """

    #: Registry name.
    name: str
    OPTIONS = ("passes", "h_min", "solver_options", "starts", "start_budget", "direct", "prune",
               "fallback")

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
        #: Hold only the robust half-space rows that may be active on the decision set.
        self.prune = bool(opts.get("prune", True))
        fallback = opts.get("fallback", "elastic")
        if fallback not in FALLBACKS:
            raise InvalidParameterError(
                f"fallback must be one of {list(FALLBACKS)}, got {fallback!r}"
            )
        #: What an infeasible decision applies (see :meth:`_fallback_input`).
        self.fallback = str(fallback)
        self._elastic: Compiled | None = None
        self._least: tuple[Program, HalfspaceBlock, cp.Variable] | None = None
        self.last_solver_time = 0.0
        self._compiled: Compiled | None = None
        self._fallback: tuple[Program, cp.Variable, HalfspaceBlock] | None = None
        self.compilations = 0
        self.solves = 0
        # passes of the last problem by start, and its grid starts (see _fingerprint)
        self._memo_key: bytes | None = None
        self._memo: dict[bytes, _Chain] = {}
        self._memo_refs: tuple[bytes | None, list[FloatArray]] | None = None

    def forget_reuse(self) -> None:
        """Forget the passes kept for reuse: the next decision solves every start afresh.

        A decision on the same problem data as the last one (the controller's
        second landing-time pass, when the time did not change) reuses the
        passes of the starts it shares with it; benchmarks call this so that
        every timed decision is a whole one.
        """
        self._memo_key, self._memo, self._memo_refs = None, {}, None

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

    def _compile(self, problem: Problem, need: int | None = None) -> float:
        """Compile for ``problem``'s structure, with room for ``need`` robust half-space rows
        (default: those that may be active at the problem's reference input)."""
        start = time.perf_counter()
        slots = None
        st = Structure.of(problem)
        total = st.n_checks * st.pieces
        if self.prune and total:
            if need is None:
                need = self._pair_rows(problem, problem.reference_u)[3].size
            # headroom so that the rows of the next cycles fit without another compilation
            # (problems of up to MIN_SLOTS rows hold them all: compiled once)
            slots = min(total, max(MIN_SLOTS, -(-2 * need // SLOT_STEP) * SLOT_STEP))
        self._compiled = Compiled(self, problem, slots)
        self._fallback = None
        self._elastic = None
        self._least = None
        self._assign(problem, problem.reference_u)
        self._compiled.problem.get_problem_data(self.solver, enforce_dpp=True)
        self.compilations += 1
        return time.perf_counter() - start

    def _assign_fitting(self, problem: Problem, reference: FloatArray) -> float:
        """:meth:`_assign`, recompiling with more slots if the active rows do not fit
        (returns the compile time spent)."""
        need = self._assign(problem, reference)
        if need == 0:
            return 0.0
        spent = self._compile(problem, need)
        self._assign(problem, reference)
        return spent

    def _pair_rows(
        self, problem: Problem, reference: FloatArray,
    ) -> tuple[FloatArray, FloatArray, HalfspaceRows, np.ndarray]:
        """Robust half-spaces of every (piece, check point) pair linearised at ``reference``.

        Returns ``(A, b, rows, index)``: rows piece-major then check point,
        ``b`` already shifted by the check radius and :data:`SAFETY_TOL`, their
        slack rows, and the rows that may be active on the decision set (all
        rows without ``prune``).
        """
        obstacle = problem.goodness.obstacle
        assert obstacle is not None
        cp_ = problem.check_points
        ref_checks = cp_.center(reference[None])[0]
        ref_gens = cp_.generators(reference[None])[0]
        slices = problem.block_slices()
        box = problem.decision_set
        shift = problem.check_radius + SAFETY_TOL

        def redundant(a: FloatArray, b: FloatArray, idx: np.ndarray) -> np.ndarray:
            if not self.prune:
                return np.zeros(idx.size, dtype=bool)
            rows = HalfspaceRows.fold(a, b + shift[idx], cp_.c0[idx], cp_.C[idx], cp_.E0[idx],
                                      cp_.E1[idx])
            return np.asarray(rows.lower_bound(box.lower, box.upper, slices) > 0)

        A, b = [], []
        for piece in obstacle.pieces:
            a_q = np.zeros_like(ref_checks)
            b_q = np.zeros(ref_checks.shape[0])
            open_ = np.arange(ref_checks.shape[0])
            if self.prune:
                # the piece's own half-spaces first (no projection): a pair one of them makes
                # redundant on the whole decision set needs nothing better
                done, a_c, b_c = _redundant_by_constituents(piece, ref_checks, redundant)
                a_q[done], b_q[done] = a_c[done], b_c[done]
                open_ = np.flatnonzero(~done)
            if open_.size:

                def redundant_open(a: FloatArray, b: FloatArray, idx: np.ndarray,
                                   rows_of: np.ndarray = open_) -> np.ndarray:
                    return redundant(a, b, rows_of[idx])

                a_o, b_o, _ = robust_halfspaces(
                    piece, ref_checks[open_], ref_gens[open_], slices,
                    refine_below=float(problem.check_radius.max()) + 1e-9,
                    redundant=redundant_open,
                )
                a_q[open_], b_q[open_] = a_o, b_o
            A.append(a_q)
            b.append(b_q + shift)
        Q = len(obstacle.pieces)
        A_all, b_all = np.concatenate(A), np.concatenate(b)
        rows = HalfspaceRows.fold(A_all, b_all, np.tile(cp_.c0, (Q, 1)),
                                  np.tile(cp_.C, (Q, 1, 1)), np.tile(cp_.E0, (Q, 1, 1)),
                                  np.tile(cp_.E1, (Q, 1, 1, 1)))
        if self.prune:
            index = np.flatnonzero(rows.lower_bound(box.lower, box.upper, slices) <= 0)
        else:
            index = np.arange(rows.n)
        return A_all, b_all, rows, index

    def _assign(self, problem: Problem, reference: FloatArray) -> int:
        """Write every parameter for ``problem``, linearising at ``reference``.

        Returns 0, or the number of robust half-space rows needed when they do
        not fit the compiled slots (nothing is then written to the slots).
        """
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
            A_all, b_all, rows, index = self._pair_rows(problem, reference)
            comp.pair_halfspaces = (A_all, b_all)
            comp.pair_rows = rows
            comp.pair_index = index
            if index.size > comp.pair_slots:
                return int(index.size)
            held = rows.take(index)
            pad = comp.pair_slots - index.size
            if pad:
                # unused slots: copies of one row loosened by 1 + |g0| (so slack >= 1 wherever
                # that row holds: never active; zero rows made Clarabel's infeasibility
                # detection fail on some problems)
                fill = rows.take(np.full(pad, index[0] if index.size else 0))
                held = HalfspaceRows(
                    np.concatenate([held.g0, fill.g0 + 1.0 + np.abs(fill.g0)]),
                    np.concatenate([held.g1, fill.g1]), np.concatenate([held.W0, fill.W0]),
                    np.concatenate([held.W1, fill.W1]),
                )
            comp.pairs.assign_rows(held)
        return 0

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
        if comp.pairs is not None:  # every row, also those not held in the problem
            slack = comp.pair_slack(u)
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

        The first solve of a program calls ``get_problem_data`` (which compiles
        it) and builds the lean map from that data (:class:`LeanMap`, checked
        against it); later solves apply the parameter values through that map
        in numpy. Clarabel is called on the data exactly as cvxpy's interface
        would, with the cones of this same program (:class:`Program`), and the
        primal values are read back by the variables' column offsets. Saves
        cvxpy's per-solve chain/solution overhead (see the benchmark's
        overhead ratio).
        """
        prob = program.problem
        if program.ready:  # the lean map: parameter values -> Clarabel data in numpy
            cache = program.cache({})
            assert cache is not None and program.lean is not None
            sol = cache.solve_arrays(*program.lean.apply(), self.solver_options)
        else:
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
        best: tuple[float, FloatArray] | None = None
        solver_time = 0.0
        iterations = 0
        statuses: list[str] = []
        key = self._fingerprint(problem)
        if self._memo_key != key:
            self._memo_key, self._memo = key, {}
        reused = 0
        first_status: str | None = None
        for start_u in self._references(problem):
            chain = self._memo.get(start_u.tobytes())
            if chain is not None:  # the same problem from the same start: the same passes
                reused += 1
            else:
                chain, spent = self._chain(problem, start_u)
                self._memo[start_u.tobytes()] = chain
                compile_time += spent
                recompiled = recompiled or spent > 0
                solver_time += chain.solver_time
                iterations += chain.iterations
                statuses.extend(chain.statuses)
            if first_status is None and chain.statuses:
                first_status = chain.statuses[0]
            for value, u in chain.candidates:
                if best is None or value > best[0]:
                    best = (value, u)
        details: dict[str, Any] = {
            "solver": self.solver, "statuses": statuses, "recompiled": recompiled,
            "compilations": self.compilations, "reused_starts": reused,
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
        infeasible = first_status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
        u_fb, how = self._fallback_input(problem)
        details["fallback_reason"] = statuses[-1] if statuses else "no solve"
        return Decision(
            u=u_fb, value=-np.inf, lower_bound=-np.inf,
            status="infeasible" if infeasible else "solver_error", formulation=self.name,
            fallback=how, wall_time_s=time.perf_counter() - start, compile_time_s=compile_time,
            solve_time_s=solver_time, iterations=iterations,
            exhaustive=exhaustive_flags(outer=True), details=details,
        )

    def _chain(self, problem: Problem, start_u: FloatArray) -> tuple[_Chain, float]:
        """The ``passes`` solves from one linearisation point (and the compile time spent)."""
        comp_time = 0.0
        chain = _Chain()
        reference = start_u
        for p in range(self.passes):
            comp_time += self._assign_fitting(problem, reference)
            comp = self._compiled
            assert comp is not None
            status, t_solve, iters = self._run(comp.program)
            chain.solver_time += t_solve
            chain.iterations += iters
            chain.statuses.append(status)
            if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or comp.u.value is None:
                break
            u = problem.decision_set.clip(np.asarray(comp.u.value, dtype=float))
            value, safe = self.certified_value(problem, u)
            if safe and np.isfinite(value):
                chain.candidates.append((value, u))
            if p + 1 < self.passes:
                reference = u
        return chain, comp_time

    def _fingerprint(self, problem: Problem) -> bytes:
        """A digest of everything a decision depends on except the reference input.

        Two problems with the same digest (e.g. the controller's second landing-time
        pass when the time did not change) give the same passes from the same start.
        """
        h = hashlib.blake2b(digest_size=16)
        h.update(str((id(self._compiled), self.compilations, id(problem.goodness),
                      problem.blocks)).encode())
        for pts in (problem.term_points, problem.check_points):
            for arr in (pts.c0, pts.C, pts.E0, pts.E1):
                h.update(np.ascontiguousarray(arr).tobytes())
        for arr in (problem.check_radius, problem.decision_set.lower, problem.decision_set.upper):
            h.update(np.ascontiguousarray(arr).tobytes())
        return h.digest()

    def _references(self, problem: Problem) -> list[FloatArray]:
        """Linearisation points: the previous decision, then the best coarse-grid points."""
        box = problem.decision_set
        refs = [box.clip(problem.reference_u)]
        if self.starts == 0:
            return refs
        if self._memo_refs is not None and self._memo_refs[0] == self._memo_key:
            return refs + self._memo_refs[1]
        m = box.dim
        k = max(2, round(self.start_budget ** (1.0 / m)))
        grid = box.grid(k)
        value = problem.nominal_value(grid)
        status = screen(problem, grid).status
        value = np.where(status == UNSAFE, -np.inf, value)
        order = np.argsort(-value, kind="stable")
        extra = [grid[i] for i in order[: self.starts] if np.isfinite(value[i])]
        self._memo_refs = (self._memo_key, extra)
        return refs + extra

    def _fallback_input(self, problem: Problem) -> tuple[FloatArray, Fallback]:
        """The input of a decision without a certified optimum.

        ``"elastic"`` (the default ``fallback``): the optimum with the robust
        half-spaces made soft (:meth:`_elastic_input`); if that fails or with
        ``fallback="max_clearance"``, the input maximising the worst robust
        half-space slack; else the previous input.
        """
        if self.fallback == "elastic":
            u = self._elastic_input(problem)
            if u is not None:
                return u, "elastic"
        u = self._max_clearance(problem)
        if u is not None:
            return u, "max_clearance"
        return problem.decision_set.clip(problem.reference_u), "previous"

    def _elastic_input(self, problem: Problem) -> FloatArray | None:
        """The goal's optimum among the inputs of least total violation (None if it fails).

        Two solves: the least total violation ``v* = min_u Σ_k max(0, -slack_k(u))``
        of the robust half-spaces over the decision set (a convex program in ``u``
        and the violations; an LP for box sets), then the formulation's own
        problem with the rows made soft and the total violation capped at ``v*``
        (plus 1e-6 relative). Unlike the
        max-clearance input, a check point violated whatever the input (e.g. the
        current state's image) does not dictate the input: the violations the
        inputs can remove are removed and the goal (the landing, the target) is
        pursued with the rest.
        """
        comp = self._compiled
        assert comp is not None
        if comp.pairs is None or comp.pair_rows is None:
            return None
        st = comp.structure
        if self._least is None:
            u = cp.Variable(st.m)
            sigma = cp.Variable(comp.pair_rows.n)
            hs = HalfspaceBlock(comp.pair_rows.n, int(sum(st.blocks)), st.m, st.blocks)
            prob = cp.Problem(
                cp.Minimize(cp.sum(sigma)),
                [hs.slack(u) + sigma >= 0, sigma >= 0, u >= np.array(st.lower),
                 u <= np.array(st.upper)],
            )
            self._least = (Program(prob), hs, u)
        program, hs, u_least = self._least
        hs.assign_rows(comp.pair_rows)
        status, _, _ = self._run(program)
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or u_least.value is None:
            return None
        # the total violation at the solution, in numpy (the direct path sets no problem.value)
        at = problem.decision_set.clip(np.asarray(u_least.value, dtype=float))
        least = float(np.sum(np.maximum(0.0, -comp.pair_slack(at))))
        if self._elastic is None or self._elastic.pair_slots != comp.pair_slots:
            self._elastic = Compiled(self, problem, comp.pair_slots, elastic=True)
        elastic = self._elastic
        elastic.copy_values_from(comp)
        assert elastic.cap is not None
        elastic.cap.value = least * (1.0 + 1e-6) + 1e-9
        status, _, _ = self._run(elastic.program)
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or elastic.u.value is None:
            return None
        found = problem.decision_set.clip(np.asarray(elastic.u.value, dtype=float))
        return found if np.all(np.isfinite(found)) else None

    def _max_clearance(self, problem: Problem) -> FloatArray | None:
        """The input maximising the worst robust half-space slack (None without one)."""
        comp = self._compiled
        assert comp is not None
        box = problem.decision_set
        if comp.pairs is None or comp.pair_rows is None:
            return None
        if self._fallback is None:  # over every row (not only the slots of the main problem)
            st = comp.structure
            u = cp.Variable(st.m)
            s = cp.Variable()
            hs = HalfspaceBlock(comp.pair_rows.n, int(sum(st.blocks)), st.m, st.blocks)
            prob = cp.Problem(
                cp.Maximize(s),
                [hs.slack(u) >= s, u >= np.array(st.lower), u <= np.array(st.upper)],
            )
            self._fallback = (Program(prob), u, hs)
        program, u, hs = self._fallback
        hs.assign_rows(comp.pair_rows)
        status, _, _ = self._run(program)
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and u.value is not None:
            return box.clip(np.asarray(u.value, dtype=float))
        return None


def _redundant_by_constituents(
    piece: ConvexObstacle, points: FloatArray,
    redundant: Callable[[FloatArray, FloatArray, np.ndarray], np.ndarray],
) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """Which points a constituent of ``piece`` alone separates on the whole decision set.

    Candidates: each ball's radial half-space (from its centre towards the
    point) and each constituent half-space's complement — every one disjoint
    from the piece. Returns ``(done, A, B)``: the points some candidate makes
    redundant (``redundant(a, b, index)``) and that candidate.
    """
    P, d = points.shape
    idx = np.arange(P)
    done = np.zeros(P, dtype=bool)
    A = np.zeros((P, d))
    B = np.zeros(P)
    cands: list[tuple[FloatArray, FloatArray]] = []
    for c, r in piece.balls:
        rel = points - c
        norm = np.linalg.norm(rel, axis=-1, keepdims=True)
        a = np.where(norm > 0, rel / np.where(norm > 0, norm, 1.0), np.eye(d)[0])
        cands.append((a, a @ c + r))
    for n, off in piece.halfspaces:
        cands.append((np.broadcast_to(-n, (P, d)), np.full(P, -off)))
    for a, b in cands:
        if done.all():
            break
        todo = idx[~done]
        hit = redundant(a[todo], b[todo], todo)
        sel = todo[hit]
        A[sel], B[sel] = a[sel], b[sel]
        done[sel] = True
    return done, A, B
