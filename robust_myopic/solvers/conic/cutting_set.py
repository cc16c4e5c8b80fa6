"""``cutting-set``: the joint worst case by a working set of perturbations.

Derivation: ``formulations/cutting-set.md``.

The other conic formulations bound each goodness term's worst case separately and
add the bounds; the worst case of the sum can be much higher. Here the epigraph
``max t`` s.t. ``t <= Ĝ(u, z_k)`` joins every term per perturbation ``z_k`` of a
working set (Mutapcic & Boyd, 2009): ``Ĝ`` is the goodness with each repulsion
distance replaced by its component along a fixed unit direction (a lower bound, so
``Ĝ <= G``). After each solve the exact worst perturbation at the solution
(:class:`~robust_myopic.solvers.exact.inner.InnerMinimizer`: vertices, then the
branch and bound of :mod:`~robust_myopic.solvers.exact.box_inner`) is added when it
violates the epigraph by more than ``cut_tol``; the loop stops on convergence, the
iteration cap or the time budget. The problem is compiled once with ``cuts`` slots
(unused slots repeat a cut), so each iteration writes parameters only.

The value reported is the exact worst case at the returned input where the inner
minimum is exact (its certified lower bound, within 1e-9 relative), else the larger
of the inner lower bound and the sum of the per-term triangle bounds. Hard
constraints are the robust half-spaces of every conic formulation (feasible ⇒ safe).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from ..._validate import FloatArray, positive_float, positive_int
from ...decision import Decision, exhaustive_flags
from ...errors import InvalidParameterError
from ...problem import Problem
from ..exact import AMBIGUOUS, SAFE, UNSAFE_TOL, exact_clearance, screen
from ..exact.inner import DEFAULT_VERTEX_CAP, InnerMinimizer
from ..registry import register_formulation
from .box_socp import BoxSOCP
from .compiled import Compiled
from .direct import SOLVED
from .reuse import Chain
from .starts import start_grid

__all__ = ["CuttingSet"]

#: Perturbations at the start input taken into the first working set (the worst vertices).
START_CUTS = 3
#: The cut loop has converged when no cut is violated and the input moved less than this
#: fraction of the decision box's width (per component) since the last linearisation: the
#: repulsion directions and the robust half-spaces are re-linearised at each solution, as the
#: other formulations' passes do. (It was relative to ``1 + |u|``: a landing's inputs are
#: 1e-2 wide, loops stopped 0.3 % of the box short, and the compiled size chose where —
#: ``validate``'s landing cycle 37 ended at -67.73 with 224 slots, -70.00 with 256.) A violated
#: perturbation already in the working set does not stop the loop: the linearised repulsion
#: rows then overestimate the goodness at the input.
MOVE_TOL = 1e-4
#: Grid inputs proved safe that the second look of an infeasible decision starts from, at most.
SECOND_LOOKS = 2
#: Points of the grid the second look ranks (screened whole, only for an infeasible decision).
SECOND_LOOK_BUDGET = 64
#: Searched starts tried beyond the first when the decision ends where the certified screen
#: cannot decide its safety (next to a hard constraint: the free space's other side may hold
#: another basin).
BOUNDARY_STARTS = 1


class CuttingSet(BoxSOCP):
    """Epigraph over a working set of perturbations, every term joined per perturbation.

    The per-term triangle bound of :class:`BoxSOCP` (inherited) serves the fallback programs
    and the per-term certificates (``details["certified_terms"]``).

    Parameters
    ----------
    options : dict, optional
        Those of :class:`~robust_myopic.solvers.conic.base.ConicFormulation` (``passes``
        is not used: each start runs the cut loop instead), and ``cuts`` (int, default 16):
        compiled cut slots (the working set keeps the latest ones); ``max_iterations``
        (int, default 8): solves per start; ``cut_tol`` (float, default 1e-6): a
        perturbation is added when the epigraph exceeds its exact value by more than
        ``cut_tol·(1 + |t|)``; ``time_budget`` (float, seconds, default none): no new
        iteration after it; ``vertex_cap`` (int, default 4096): the inner minimiser's
        vertex enumeration cap.
    solver : str, optional
        As for every conic formulation.
    """

    name = "cutting-set"
    AMBIGUOUS_START = True
    OPTIONS = (*BoxSOCP.OPTIONS, "cuts", "max_iterations", "cut_tol", "time_budget",
               "vertex_cap")

    def __init__(self, options: dict[str, Any] | None = None, solver: str | None = None) -> None:
        super().__init__(options, solver)
        opts = dict(options or {})
        self.cuts = positive_int(opts.get("cuts", 16), "cuts", minimum=2)
        self.max_iterations = positive_int(opts.get("max_iterations", 8), "max_iterations")
        self.cut_tol = positive_float(opts.get("cut_tol", 1e-6), "cut_tol")
        budget = opts.get("time_budget")
        self.time_budget = None if budget is None else positive_float(budget, "time_budget")
        self.vertex_cap = positive_int(opts.get("vertex_cap", DEFAULT_VERTEX_CAP), "vertex_cap")
        if self.cuts > 4096:
            raise InvalidParameterError(
                f"cuts must be at most 4096 (one cone row per slot), got {self.cuts}")
        self._inner: InnerMinimizer | None = None
        self._cut_log: list[tuple[int, int]] = []

    def _new_compiled(self, problem: Problem, slots: int | None) -> Compiled:
        return Compiled(self, problem, slots, cuts=self.cuts)

    def _inner_for(self, problem: Problem) -> InnerMinimizer:
        if self._inner is None or self._inner.problem is not problem:
            self._inner = InnerMinimizer(problem, self.vertex_cap)
        return self._inner

    def _value(self, problem: Problem, u: FloatArray, inner: InnerMinimizer
               ) -> tuple[float, FloatArray, FloatArray, bool, float]:
        """(certified value, worst perturbation, per-term bounds, safe, value at it) at ``u``."""
        terms, safe = self.certified_terms(problem, u)
        res = inner.exact(u)
        value = res.lower if res.exhaustive else max(res.lower, float(np.sum(terms)))
        return float(value), res.z, terms, safe, float(res.value)

    def _chain(self, problem: Problem, start_u: FloatArray) -> tuple[Chain, float]:
        """The cut loop from one start (and the compile time spent)."""
        began = time.perf_counter()
        inner = self._inner_for(problem)
        chain = Chain()
        comp_time = 0.0
        reference = start_u
        width = np.maximum(problem.decision_set.upper - problem.decision_set.lower, 1e-12)
        vals = inner.values(start_u[None], inner.candidates)[0]
        order = np.argsort(vals, kind="stable")[:START_CUTS]
        work = [inner.candidates[i] for i in order] + [inner.exact(start_u).z]
        iterations = 0
        for _ in range(self.max_iterations):
            comp_time += self.linearise(problem, reference)
            comp = self._compiled
            assert comp is not None and comp.cuts is not None
            comp.cuts.assign(problem, np.array(work[-self.cuts:]), reference)
            status, t_solve, iters = self.run(comp.program)
            iterations += 1
            chain.solver_time += t_solve
            chain.iterations += iters
            chain.statuses.append(status)
            if status not in SOLVED or comp.u.value is None:
                break
            u = self._repair(problem.decision_set.clip(np.asarray(comp.u.value, dtype=float)),
                             reference)
            value, z, terms, safe, at_z = self._value(problem, u, inner)
            self._consider(chain, value, u, terms, safe)
            t = float(comp.cuts.t.value) if comp.cuts.t.value is not None else np.inf
            violated = at_z < t - self.cut_tol * (1.0 + abs(t))
            if violated and not any(np.array_equal(z, w) for w in work[-self.cuts:]):
                work.append(z)
            elif not violated and float(np.max(np.abs(u - reference) / width)) <= MOVE_TOL:
                break  # no violated cut and the linearisation point settled: converged
            reference = u
            if self.time_budget is not None and time.perf_counter() - began > self.time_budget:
                break
        self._cut_log.append((min(len(work), self.cuts), iterations))
        self.last_work = np.array(work[-self.cuts:])
        return chain, comp_time

    def _repair(self, u: FloatArray, reference: FloatArray) -> FloatArray:
        """``u`` moved towards ``reference`` just enough that every robust half-space row holds.

        The epigraph rows make the solver's solution feasible only to its tolerance (a few
        1e-6 on landing problems). Each row's slack is concave in ``u``, so when the
        linearisation point satisfies every row, the slack on the segment is at least the
        interpolation of its end values: the largest step keeping each row non-negative is
        closed form. Without a feasible reference ``u`` is returned as it is.
        """
        comp = self._compiled
        assert comp is not None
        if comp.pairs is None:
            return u
        at_u = comp.pair_slack(u)
        low = at_u < 0.0
        if not np.any(low):
            return u
        at_ref = comp.pair_slack(reference)
        if np.any(at_ref[low] <= 0.0):
            return u
        step = float(np.min(at_ref[low] / (at_ref[low] - at_u[low]))) * (1.0 - 1e-9)
        return np.asarray(reference + step * (u - reference))

    def solve(self, problem: Problem) -> Decision:
        """One decision (see the module docstring); ``details`` adds ``cuts`` (largest working
        set over the starts), ``cut_iterations`` (solves of the cut loops) and
        ``boundary_starts`` (:meth:`_across_boundary`)."""
        self._cut_log = []
        began = time.perf_counter()
        decision = super().solve(problem)
        if decision.status == "optimal":
            decision = self._across_boundary(problem, decision, began)
        if decision.status != "optimal":
            second = self._second_look(problem)
            if second is not None:
                decision = replace(
                    second, wall_time_s=time.perf_counter() - began,
                    compile_time_s=second.compile_time_s + decision.compile_time_s,
                    solve_time_s=second.solve_time_s + decision.solve_time_s)
        log = self._cut_log
        decision.details.setdefault("boundary_starts", 0)
        decision.details["cuts"] = max((c for c, _ in log), default=0)
        decision.details["cut_iterations"] = int(sum(i for _, i in log))
        return decision

    def _across_boundary(self, problem: Problem, decision: Decision, began: float) -> Decision:
        """``decision`` or a better one from the next searched start (:data:`BOUNDARY_STARTS`)
        when the certified screen leaves ``decision.u`` undecided: the input lies next to a hard
        constraint, and the free space is not convex, so the chains from the starts already run
        may all end on one side of it (``formulations/cutting-set.md``, "Basins across a hard
        constraint"). ``details["boundary_starts"]``: the chains this added."""
        grid = self._reuse.grid
        if grid is None or screen(problem, np.asarray(decision.u)[None]).status[0] == SAFE:
            return decision
        previous = problem.decision_set.clip(problem.reference_u)
        starts = grid.best(problem, previous, 1 + BOUNDARY_STARTS, self.ambiguous_start)
        fresh = [u for u in starts if u.tobytes() not in self._reuse.chains][:BOUNDARY_STARTS]
        decision.details["boundary_starts"] = len(fresh)
        best = (decision.value, decision.u, decision.details.get("certified_terms"))
        solve_time, iterations = decision.solve_time_s, decision.iterations
        compile_time = decision.compile_time_s
        for start_u in fresh:
            chain, spent = self._chain(problem, start_u)
            compile_time += spent
            self._reuse.chains[start_u.tobytes()] = chain
            decision.details["statuses"] = [*decision.details["statuses"], *chain.statuses]
            solve_time += chain.solver_time
            iterations += chain.iterations
            for value, u_c, terms in chain.candidates:
                if value > best[0]:
                    best = (value, u_c, [float(v) for v in terms])
        decision.details["certified_terms"] = best[2]
        return replace(decision, u=best[1], value=best[0], lower_bound=best[0],
                       solve_time_s=solve_time,
                       compile_time_s=compile_time, iterations=iterations,
                       wall_time_s=time.perf_counter() - began)

    def _second_look(self, problem: Problem) -> Decision | None:
        """Where every start reported infeasible: the cut loop linearised at a grid input the
        exact safety test proves safe (best nominal goodness first; at most
        :data:`SECOND_LOOKS` tried). The robust half-spaces chosen there separate every
        check point's consistent set from the obstacle at that input, so the linearised
        problem is feasible there. None if no such input is found."""
        grid, value, scr = start_grid(problem, SECOND_LOOK_BUDGET)
        began = time.perf_counter()
        tried = 0
        for i in np.argsort(-value, kind="stable"):
            if not np.isfinite(value[i]) or tried >= SECOND_LOOKS:
                break
            if scr.status[i] == AMBIGUOUS and exact_clearance(
                    problem, grid[i], scr.pending[i]) <= UNSAFE_TOL:
                continue
            tried += 1
            chain, comp_time = self._chain(problem, grid[i])
            if not chain.candidates:
                continue
            best, u, terms = max(chain.candidates, key=lambda c: c[0])
            return Decision(
                u=u, value=best, lower_bound=best, status="optimal", formulation=self.name,
                wall_time_s=time.perf_counter() - began, compile_time_s=comp_time,
                solve_time_s=chain.solver_time, iterations=chain.iterations,
                exhaustive=exhaustive_flags(outer=True),
                details={"solver": self.solver, "statuses": chain.statuses, "second_look": True,
                         "certified_terms": [float(v) for v in terms]},
            )
        return None


register_formulation(CuttingSet.name, CuttingSet, tags=("conic", "socp"))
