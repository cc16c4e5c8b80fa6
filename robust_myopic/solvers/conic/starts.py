"""Linearisation points of a conic decision (option ``starts``; ``formulations/conic-common.md``,
"Nonconvex free space: passes and starts").

The convex program is a local model around its linearisation point, so the point chooses
the basin the decision ends in. It is chosen by the exact reference's own best-first search
(:func:`~robust_myopic.solvers.exact.search.best_of`) over a tensor grid of the decision set
(``start_budget`` points, default 1024) and the previous decision: candidates are visited by
decreasing upper bound of their worst-case goodness (:func:`_upper`: the least goodness over
the enumerated perturbations of the set and each term's own worst direction, every one a
consistent perturbation), screened lazily for certified safety, and evaluated exactly, the
first exact value that no remaining bound can beat ending the search. The start is the best
candidate the screen certifies safe, so the chain from it begins at a certified input whose
exact worst case is the best of those candidates. The best candidate the screen leaves
ambiguous is a second start when the exact safety test proves it safe and its exact worst
case beats the certified start's (``random_problem(89)``: the grid points nearest the optimum
are ambiguous; the conic chain from an uncertifiable start alone can end in a poor basin, so
it is an extra start, not the start). A search stops after :data:`SEARCH_LIMIT` exact checks
(a start needs to be good, not proved best), and when no candidate is safe a finer grid about
the previous decision is searched (:meth:`StartGrid.best`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..._validate import FloatArray
from ...goodness import LandingTerm, ObstacleRepulsion, TargetDistance
from ...inputs import InputBox
from ...problem import Problem
from ...uncertainty import worst_direction
from ..exact import UNSAFE, SafetyScreen, screen
from ..exact.inner import InnerMinimizer
from ..exact.search import SearchStats, best_of, certified_best

__all__ = ["BOUND_PERTURBATIONS", "NEAR_BUDGET", "NEAR_SPACINGS", "SCREEN_BLOCK", "SEARCH_LIMIT",
           "StartGrid", "start_grid"]

#: The start search stops after this many candidates checked exactly (exact safety test or
#: exact worst case) per start, keeping the best found: a cycle where most of the box is
#: unsafe then costs a bounded number of small programs, not one per grid point.
SEARCH_LIMIT = 32

#: Candidates of the start search's first screened block (doubling): the first certified safe
#: candidate of the bound's order is usually among the first few.
SCREEN_BLOCK = 8

#: Enumerated perturbations (box vertices, ellipsoid samples) the start search's bound takes at
#: most: with many uncertain scalars the inner minimiser enumerates 4096, and bounding 1024 grid
#: points with all of them cost 66 ms a decision on the unicycle scene.
BOUND_PERTURBATIONS = 32

#: When no grid point is safe, the start search looks at about this many points of a finer
#: grid about the previous decision, within :data:`NEAR_SPACINGS` spacings of the coarse grid
#: (a safe region thinner than the grid's spacing: ``random_problem(174)``).
NEAR_BUDGET = 64
NEAR_SPACINGS = 2.0


def upper_bounds(problem: Problem, U: FloatArray) -> FloatArray:
    """An upper bound of the worst-case goodness at each input of ``U`` ``(N, m)``, ``(N,)``.

    The least goodness over a few perturbations of the set (each is a consistent one): the
    nominal ``z = 0`` and, per goodness term, the perturbation maximising the linear growth
    of its penalty (a target term's point pushed away from the target, a repulsion term's
    towards its centre). Hard constraints are ignored (an upper bound still).
    """
    tp = problem.term_points
    c = tp.center(U)  # (N, T, d)
    best = problem.goodness.value(c)
    if problem.is_nominal:
        return best
    E = tp.generators(U)  # (N, T, d, K)
    slices = problem.block_slices()
    for t, term in enumerate(problem.goodness.terms):
        if isinstance(term, (TargetDistance, LandingTerm)):
            away = c[:, t] - term.target
        elif isinstance(term, ObstacleRepulsion):
            away = term.center - c[:, t]
        else:  # pragma: no cover - the goodness admits only these terms
            continue
        z = worst_direction(np.einsum("ndk,nd->nk", E[:, t], away), slices)  # (N, K)
        best = np.minimum(best, problem.goodness.value(c + np.einsum("ntdk,nk->ntd", E, z)))
    return best


def _upper(problem: Problem, Z: FloatArray, inner: InnerMinimizer, U: FloatArray
           ) -> FloatArray:
    """The start search's bound: the least goodness over the perturbations ``Z`` (some of the
    inner minimiser's enumerated ones) and :func:`upper_bounds`' (each term's own worst
    direction); every one is consistent, so it is an upper bound of the worst case."""
    return np.minimum(inner.values(U, Z).min(axis=1), upper_bounds(problem, U))


def bound_perturbations(problem: Problem, inner: InnerMinimizer) -> FloatArray:
    """The enumerated perturbations the start search's bound uses: all of them up to
    :data:`BOUND_PERTURBATIONS`, else that many worst at the decision box's centre (the bound
    stays an upper bound; its cost stays ``points x BOUND_PERTURBATIONS``)."""
    Z = inner.candidates
    if Z.shape[0] <= BOUND_PERTURBATIONS:
        return Z
    centre = 0.5 * (problem.decision_set.lower + problem.decision_set.upper)
    worst = np.argsort(inner.values(centre[None], Z)[0], kind="stable")
    return Z[worst[:BOUND_PERTURBATIONS]]


def start_grid(problem: Problem, budget: int) -> tuple[FloatArray, FloatArray, SafetyScreen]:
    """The coarse grid of about ``budget`` decision points, their nominal goodness (``-inf``
    where the certified screen proves a collision) and that screen (the cutting-set
    formulation's second look)."""
    grid = _grid(problem, budget)
    scr = screen(problem, grid)
    value = np.where(scr.status == UNSAFE, -np.inf, problem.nominal_value(grid))
    return grid, value, scr


def _grid(problem: Problem, budget: int) -> FloatArray:
    """About ``budget`` points of a tensor grid of the decision set."""
    box = problem.decision_set
    return box.grid(max(2, round(budget ** (1.0 / box.dim))))


@dataclass
class StartGrid:
    """The start grid of one problem data: its points and the exact search's inner minimiser
    (built once, kept for a decision on the same data)."""

    points: FloatArray
    inner: InnerMinimizer
    perturbations: FloatArray
    upper: FloatArray
    #: The searches :meth:`best` ran, by previous decision and ``ambiguous``: a call for more
    #: starts goes on where the last one stopped.
    rankings: dict[tuple[bytes, bool], _Ranking] = field(default_factory=dict)

    @classmethod
    def of(cls, problem: Problem, budget: int) -> StartGrid:
        """The grid of about ``budget`` points of ``problem``'s decision set."""
        points = _grid(problem, budget)
        inner = InnerMinimizer(problem)
        Z = bound_perturbations(problem, inner)
        return cls(points, inner, Z, _upper(problem, Z, inner, points))

    def bound(self, problem: Problem, u: FloatArray) -> float:
        """The search's upper bound of the worst case at ``u``."""
        return float(_upper(problem, self.perturbations, self.inner, u[None])[0])

    def best(self, problem: Problem, previous: FloatArray, starts: int,
             ambiguous: bool = True) -> list[FloatArray]:
        """The ``starts`` candidates of best exact worst case among the grid points and
        ``previous`` that the screen certifies safe (the best one, then the best of the
        others, ...), each search stopped after :data:`SEARCH_LIMIT` exact checks, then (with
        ``ambiguous``) the best ambiguous candidate the exact safety test proves safe if it
        beats the first;
        when none is safe, the best safe point of a finer grid about ``previous``
        (:meth:`_near`); ``[previous]`` when that finds none either (the chain from it then
        decides, or reports the infeasibility)."""
        key = (previous.tobytes(), ambiguous)
        ranking = self.rankings.get(key)
        if ranking is None:
            pts = np.vstack([self.points, previous[None]])
            up = np.concatenate([self.upper, _upper(problem, self.perturbations, self.inner,
                                                    previous[None])])
            ranking = self.rankings[key] = _Ranking(pts, up)
        found = ranking.extend(problem, self.inner, starts, ambiguous)
        return found or self._near(problem, previous, ranking.stats) or [previous]

    def _near(self, problem: Problem, previous: FloatArray, stats: SearchStats
              ) -> list[FloatArray]:
        """No grid point is safe: the best safe point of a finer grid about ``previous``
        (:data:`NEAR_BUDGET` points within :data:`NEAR_SPACINGS` grid spacings; exact safety
        test), or nothing."""
        box = problem.decision_set
        k = max(2, round(self.points.shape[0] ** (1.0 / box.dim)))
        half = NEAR_SPACINGS * (box.upper - box.lower) / (k - 1)
        near = InputBox(np.maximum(box.lower, previous - half),
                        np.minimum(box.upper, previous + half))
        pts = near.grid(max(2, round(NEAR_BUDGET ** (1.0 / box.dim))))
        up = _upper(problem, self.perturbations, self.inner, pts)
        i, _, _ = best_of(problem, self.inner, pts, stats, -np.inf, limit=SEARCH_LIMIT,
                          upper=up, block=SCREEN_BLOCK)
        return [] if i is None else [pts[i]]


@dataclass
class _Ranking:
    """One start search of :meth:`StartGrid.best`, kept so that a call for more starts goes on
    where the last one stopped (the same candidates as one call asking for them all):
    candidates ``pts`` with bounds ``up``, those not yet taken (``free``), the certified starts
    found in order (``out``), the ambiguous one (``extra``) and whether the search ran dry."""

    pts: FloatArray
    up: FloatArray
    free: np.ndarray = field(init=False)
    out: list[FloatArray] = field(default_factory=list)
    extra: list[FloatArray] = field(default_factory=list)
    dry: bool = False
    stats: SearchStats = field(default_factory=SearchStats)  # a decision reports none of it

    def __post_init__(self) -> None:
        self.free = np.ones(self.pts.shape[0], dtype=bool)

    def extend(self, problem: Problem, inner: InnerMinimizer, starts: int, ambiguous: bool
               ) -> list[FloatArray]:
        """The ``starts`` best certified candidates (each search stopped after
        :data:`SEARCH_LIMIT` exact checks), then (with ``ambiguous``) the best ambiguous one the
        exact safety test proves safe if it beats the first."""
        while len(self.out) < starts and not self.dry and self.free.any():
            idx = np.flatnonzero(self.free)
            if ambiguous and not self.out:
                i, amb = certified_best(problem, inner, self.pts[idx], self.stats,
                                        limit=SEARCH_LIMIT, upper=self.up[idx],
                                        block=SCREEN_BLOCK)
                if amb is not None:
                    self.free[idx[amb[0]]] = False
                    self.extra.append(self.pts[idx[amb[0]]])
            else:
                i, _, _ = best_of(problem, inner, self.pts[idx], self.stats, -np.inf,
                                  limit=SEARCH_LIMIT, upper=self.up[idx], certified_only=True,
                                  block=SCREEN_BLOCK)
            if i is None:
                self.dry = True
                break
            self.free[idx[i]] = False
            self.out.append(self.pts[idx[i]])
        return self.out[:starts] + self.extra
