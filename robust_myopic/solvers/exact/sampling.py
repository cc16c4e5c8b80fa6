"""The exact sampling solver: the reference every formulation is judged against.

Outer maximisation over the decision set by a dense tensor grid, then a local
pattern search around the best point and a final scipy SLSQP polish on a smooth
local model (re-verified exactly). At each
candidate the worst case over the uncertainty set is exact where possible
(:mod:`robust_myopic.solvers.exact.inner`, :mod:`robust_myopic.solvers.exact`).

Candidates are processed best-first by a cheap *upper bound* of their worst
case (the minimum over box vertices, or the nominal value), and the exact
evaluation stops as soon as the next upper bound cannot beat the best exact
value found: a branch-and-bound that is exact, not a heuristic. See
``formulations/sampling.md``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.optimize import minimize

from ..._validate import FloatArray, check_options, positive_float, positive_int
from ...decision import Decision, Fallback, exhaustive_flags
from ...errors import InvalidParameterError, UnknownSolverError
from ...problem import Problem
from ..conic.fallback import FALLBACKS
from ..registry import register_formulation
from .grid_fallback import elastic_grid_index
from .inner import DEFAULT_VERTEX_CAP, InnerMinimizer
from .local_safety import local_safety
from .screen import AMBIGUOUS, UNSAFE, UNSAFE_TOL, screen
from .search import SearchStats, best_of
from .socp import exact_clearance

__all__ = ["DEFAULT_TIME_LIMIT", "SamplingSolver"]

#: Default time budget of one decision (s, option ``time_limit``): a hard case is stopped at
#: its best certified input rather than left running.
DEFAULT_TIME_LIMIT = 5.0


class SamplingSolver:
    """Dense grid + local refinement over U with exact inner worst cases.

    Parameters
    ----------
    options : dict, optional
        ``grid_budget`` (int, default 2500): total points of the initial grid
        (``round(budget ** (1/m))`` per axis, at least 5);
        ``resolution`` (int): points per axis (overrides ``grid_budget``);
        ``refine_levels`` (int, default 8): zoom levels of the pattern search (the zoom
        grid moves to its best point while that improves and halves when it does not);
        ``refine_points`` (int, default 7): points per axis of a zoom grid;
        ``polish`` (bool, default True): final SLSQP polish (see :meth:`_polish`);
        ``vertex_cap`` (int, default 4096): largest enumerated vertex set;
        ``time_limit`` (float, seconds, default :data:`DEFAULT_TIME_LIMIT`; None: no
        budget): the decision's time budget. Past it the branch and bound over the grid stops
        at its incumbent (once it has one: a certified input is kept searching for), and
        the refinement and the polish are skipped; ``details.time_limited`` says so and
        ``exhaustive["outer"]`` is False (as for every decision of this formulation: the
        grid search proves no global optimum). Studies that use it as the reference of a
        gap (``validate``, ``bench``'s reference) give None;
        ``fallback`` (``"elastic"``, default, or ``"max_clearance"``): the input of a
        decision with no certified grid point — (:func:`.grid_fallback.elastic_grid_index`)
        the best worst case among the grid points of least violation of the hard pieces
        whose advisory
        violation keeps at most :data:`~robust_myopic.solvers.conic.fallback.ADVISORY_HOLD`
        of the previous input's excess (the conic formulations' rule on the grid), or the
        grid point of largest worst separating slack.
    """

    name = "sampling"
    OPTIONS = (
        "grid_budget", "resolution", "refine_levels", "refine_points", "polish", "vertex_cap",
        "time_limit", "fallback",
    )

    #: Fallbacks of a decision with no certified grid point (option ``fallback``): the
    #: conic formulations' names, one vocabulary.
    FALLBACKS = FALLBACKS

    #: Numerical solvers it accepts: its exact safety test solves small SOCPs with Clarabel
    #: (None means the same).
    SOLVERS = ("CLARABEL",)

    def __init__(self, options: dict[str, Any] | None = None,
                 solver: str | None = None) -> None:
        if solver is not None and str(solver).upper() not in self.SOLVERS:
            raise UnknownSolverError(
                f"the sampling formulation's exact safety test uses Clarabel; solver must be "
                f"None or 'CLARABEL', got solver={solver!r} (choose a conic formulation to "
                "use another solver)")
        #: The numerical solver of the exact safety test.
        self.solver = "CLARABEL"
        check_options(options, self.OPTIONS, "the sampling solver")
        opts = dict(options or {})
        self.grid_budget = positive_int(opts.get("grid_budget", 2500), "grid_budget")
        res = opts.get("resolution")
        self.resolution = None if res is None else positive_int(res, "resolution", minimum=2)
        self.refine_levels = positive_int(opts.get("refine_levels", 8), "refine_levels", minimum=0)
        self.refine_points = positive_int(opts.get("refine_points", 7), "refine_points", minimum=3)
        self.polish = bool(opts.get("polish", True))
        self.vertex_cap = positive_int(opts.get("vertex_cap", DEFAULT_VERTEX_CAP), "vertex_cap")
        limit = opts.get("time_limit", DEFAULT_TIME_LIMIT)
        self.time_limit = None if limit is None else positive_float(limit, "time_limit")
        self.fallback = opts.get("fallback", "elastic")
        if self.fallback not in self.FALLBACKS:
            raise InvalidParameterError(
                f"fallback must be one of {list(self.FALLBACKS)}, got {self.fallback!r}")

    def options(self) -> dict[str, Any]:
        """The effective options."""
        return {
            "grid_budget": self.grid_budget,
            "resolution": self.resolution,
            "refine_levels": self.refine_levels,
            "refine_points": self.refine_points,
            "polish": self.polish,
            "vertex_cap": self.vertex_cap,
            "time_limit": self.time_limit,
            "fallback": self.fallback,
        }

    def points_per_axis(self, m: int) -> int:
        """Points per axis of the initial grid."""
        if self.resolution is not None:
            return self.resolution
        return max(5, round(self.grid_budget ** (1.0 / m)))

    # -- evaluation ---------------------------------------------------------------------------
    def evaluate(self, problem: Problem, u: FloatArray) -> tuple[float, float, bool]:
        """Exact worst-case goodness at one ``u``: (value, lower bound, exhaustive).

        ``value`` is ``-inf`` if a consistent trajectory may violate a hard
        constraint.
        """
        uu = np.asarray(u, dtype=float)[None]
        scr = screen(problem, uu)
        if scr.status[0] == UNSAFE:
            return -np.inf, -np.inf, True
        if scr.status[0] == AMBIGUOUS and (
            exact_clearance(problem, uu[0], scr.pending[0]) <= UNSAFE_TOL
        ):
            return -np.inf, -np.inf, True
        res = InnerMinimizer(problem, self.vertex_cap).exact(uu[0])
        return res.value, res.lower, res.exhaustive

    # -- search -------------------------------------------------------------------------------
    def solve(self, problem: Problem) -> Decision:
        """Maximise the exact worst-case goodness over the decision set."""
        start = time.perf_counter()
        box = problem.decision_set
        m = box.dim
        inner = InnerMinimizer(problem, self.vertex_cap)
        stats = SearchStats(deadline=None if self.time_limit is None else start + self.time_limit)
        k = self.points_per_axis(m)
        grid = np.vstack([box.grid(k), box.clip(problem.reference_u)[None]])
        i, best_val, best_low = best_of(problem, inner, grid, stats, -np.inf)
        levels = 0
        if i is None:
            grid = _fallback_grid(problem, grid)
            scr = screen(problem, grid)
            how: Fallback = "elastic"
            elastic = self.fallback == "elastic"
            j = elastic_grid_index(problem, inner, grid, scr) if elastic else None
            if j is None:
                how, j = "max_clearance", int(np.argmax(scr.slack))
            u = grid[j]
            elapsed = time.perf_counter() - start
            return Decision(
                u=u.copy(), value=-np.inf, lower_bound=-np.inf, status="infeasible",
                formulation=self.name, fallback=how, wall_time_s=elapsed,
                solve_time_s=elapsed, iterations=stats.evaluated,
                exhaustive=exhaustive_flags(inner=True, vertices=inner.vertices_complete,
                                            safety=True),
                details={"grid_points": int(grid.shape[0]), "socp_solves": stats.socp_solves,
                         "max_slack": float(np.max(scr.slack))},
            )
        best_u = grid[i].copy()
        span = box.upper - box.lower
        radius = 1.0 / (k - 1)
        # pattern search on the grid's best point: axis and random directions scaled to the
        # box; move while it improves (and double the step), halve the step when it does not
        rng = np.random.default_rng(0)
        axes = np.vstack([np.eye(m), -np.eye(m)])
        def out_of_time() -> bool:
            return self.time_limit is not None and time.perf_counter() - start > self.time_limit

        while levels < self.refine_levels and not out_of_time():
            dirs = rng.normal(size=(self.refine_points**m, m))
            dirs = np.vstack([axes, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)])
            local = box.clip(best_u + radius * dirs * span)
            j, val, low = best_of(problem, inner, local, stats, best_val)
            if j is not None and val > best_val + 1e-15 * (1.0 + abs(best_val)):
                best_u, best_val, best_low = local[j].copy(), val, low
                radius = min(2.0 * radius, 1.0 / (k - 1))
            else:
                radius *= 0.5
                levels += 1
        polished = False
        time_limited = out_of_time() or stats.time_limited
        if self.polish and not time_limited:
            best_u, best_val, best_low, polished = self._polish(
                problem, inner, best_u, best_val, best_low, radius * span, stats
            )
        elapsed = time.perf_counter() - start
        return Decision(
            u=best_u,
            value=float(best_val),
            lower_bound=float(best_low),
            status="optimal",
            formulation=self.name,
            wall_time_s=elapsed,
            solve_time_s=elapsed,
            iterations=stats.evaluated,
            exhaustive=exhaustive_flags(inner=stats.inner_exhaustive,
                                        vertices=inner.vertices_complete, safety=True),
            details={
                "grid_points": int(grid.shape[0]),
                "points_per_axis": k,
                "refine_levels": levels,
                "exact_evaluations": stats.exact_evaluations,
                "socp_solves": stats.socp_solves,
                "polished": polished,
                "time_limited": time_limited,
                "n_uncertain": problem.n_uncertain,
            },
        )

    def _polish(
        self, problem: Problem, inner: InnerMinimizer, u0: FloatArray, val0: float,
        low0: float, step: FloatArray, stats: SearchStats,
    ) -> tuple[FloatArray, float, float, bool]:
        """SLSQP on a smooth local model of the problem, then exact re-verification.

        The model: maximise ``t`` subject to ``t <= G(u, z_v)`` for the vertex
        candidates ``z_v`` (and the worst ``z`` found at ``u0``), and the hard
        constraints: for every (point, piece) pair the screen certified at
        ``u0``, the robust slack of the constituent that separated it there
        (the signed distance of that constituent when nominal), and for pairs
        the screen left pending, the exact SOCP clearance. The result is
        accepted only if its *exact* worst case (same evaluation as the grid)
        beats ``val0``.
        """
        box = problem.decision_set
        m = box.dim
        span = box.upper - box.lower
        Z = inner.candidates
        if Z.shape[0] > 256:
            order = np.argsort(inner.values(u0[None], Z)[0])
            Z = Z[order[:256]]
        if not problem.is_nominal:
            Z = np.vstack([Z, inner.exact(u0).z[None]])
        safety, n_safety = local_safety(problem, u0, stats)

        def constraints(x: FloatArray) -> FloatArray:
            u, t = box.clip(x[:m]), x[m]
            return np.concatenate([inner.values(u[None], Z)[0] - t, safety(u) - 1e-9])

        h = 1e-7 * np.maximum(span, 1.0)

        def jacobian(x: FloatArray) -> FloatArray:
            base = constraints(x)
            J = np.empty((base.size, m + 1))
            for i in range(m):
                xp = x.copy()
                xp[i] += h[i]
                J[:, i] = (constraints(xp) - base) / h[i]
            J[:, m] = -1.0
            J[base.size - n_safety:, m] = 0.0
            return J

        x0 = np.concatenate([u0, [val0]])
        bounds = [*zip(box.lower, box.upper, strict=True), (None, None)]
        with np.errstate(all="ignore"):
            res = minimize(
                lambda x: -x[m], x0, jac=lambda x: np.concatenate([np.zeros(m), [-1.0]]),
                method="SLSQP", bounds=bounds,
                constraints=[{"type": "ineq", "fun": constraints, "jac": jacobian}],
                options={"maxiter": 60, "ftol": 1e-13},
            )
        cand = box.clip(np.asarray(res.x[:m], dtype=float))
        if not np.all(np.isfinite(cand)):
            return u0, val0, low0, False
        j, v, lo = best_of(problem, inner, cand[None], stats, -np.inf)
        if j is not None and v > val0:
            return cand, v, lo, True
        return u0, val0, low0, False


def _fallback_grid(problem: Problem, grid: FloatArray) -> FloatArray:
    """The fallback's candidates: the grid points inside the fallback box (all of them
    without one), a 5-per-axis grid of that box, and the previous input last."""
    if problem.fallback_set is None:
        return grid
    fb = problem.fallback_set
    inside = np.all((grid[:-1] >= fb.lower - 1e-12) & (grid[:-1] <= fb.upper + 1e-12), axis=1)
    return np.vstack([grid[:-1][inside], fb.grid(5), fb.clip(grid[-1])[None]])


register_formulation(SamplingSolver.name, SamplingSolver, tags=("exact",))
