"""The exact best-first search of a finite set of inputs (:func:`best_of`, :func:`certified_best`).

Candidates are visited by decreasing upper bound of their worst case
(:meth:`~.inner.InnerMinimizer.upper`: the least goodness over the enumerated
perturbations, each a consistent one); the certified safety screen runs lazily on blocks
of that order, ambiguous candidates get the exact safety test, and the exact inner worst
case is computed with the incumbent as cutoff. The search stops at the first candidate
whose upper bound cannot beat the best exact value found: a branch and bound, exact over
the candidates, not a heuristic. The exact reference's outer search uses it on its grids;
the conic formulations use it to choose a start (:mod:`..conic.starts`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..._validate import FloatArray
from ...problem import Problem
from .inner import InnerMinimizer
from .screen import AMBIGUOUS, UNSAFE, UNSAFE_TOL, screen
from .socp import exact_clearance

__all__ = ["SCREEN_BLOCK", "SearchStats", "best_of", "certified_best"]

#: Candidates of the first lazily screened block of :func:`best_of` (doubling).
SCREEN_BLOCK = 64


@dataclass
class SearchStats:
    """Counters of one search (shared by the calls of one decision)."""

    evaluated: int = 0
    exact_evaluations: int = 0
    socp_solves: int = 0
    inner_exhaustive: bool = True
    #: Seconds (``time.perf_counter``) past which a search keeps its incumbent (None: never).
    deadline: float | None = None
    #: A search stopped at the deadline.
    time_limited: bool = False


def _screen_chunk(problem: Problem, U: FloatArray, chunk: np.ndarray, status: np.ndarray,
                  pending: dict[int, np.ndarray]) -> int:
    """Screen the rows ``chunk`` of ``U`` into ``status`` and ``pending``; their count."""
    scr = screen(problem, U[chunk])
    status[chunk] = scr.status
    pending.update(zip(chunk[scr.status == AMBIGUOUS].tolist(),
                       scr.pending[scr.status == AMBIGUOUS], strict=True))
    return int(chunk.size)


@dataclass
class _Budget:
    """The exact checks of one :func:`best_of` call: ``limit`` for the candidates it may
    return and, apart, ``limit`` for the tracked ambiguous ones (tracking never shortens
    the certified search)."""

    limit: int | None
    checked: int = 0
    tracked: int = 0

    def admit(self, tracked: bool) -> bool | None:
        """Check this candidate (True), skip it (False: the tracked budget is spent) or stop
        the search (None: the main budget is spent)."""
        if tracked:
            if self.limit is not None and self.tracked >= self.limit:
                return False
            self.tracked += 1
            return True
        if self.limit is not None and self.checked >= self.limit:
            return None
        self.checked += 1
        return True


def best_of(
    problem: Problem, inner: InnerMinimizer, U: FloatArray, stats: SearchStats,
    incumbent: float, limit: int | None = None, upper: FloatArray | None = None,
    certified_only: bool = False, block: int = SCREEN_BLOCK,
) -> tuple[int | None, float, float]:
    """Best exact candidate of ``U`` ``(N, m)`` beating ``incumbent`` (branch and bound).

    The visit order is that of a full screen's (a stable sort of the bound with the unsafe
    set to ``-inf``, whose other candidates keep this order), so screening lazily does not
    change the result. With ``limit``, the search stops after that many candidates checked
    exactly (the exact safety test or the exact worst case), keeping the best found
    (``stats.time_limited`` is not set: the caller asked for it). ``upper`` replaces the
    inner minimiser's bound (any upper bound of each candidate's worst case keeps the
    search exact). With ``certified_only``, candidates the screen leaves ambiguous are
    skipped instead of given the exact safety test (no SOCP is solved; the result is the
    best of the candidates the screen certifies safe; :func:`certified_best` also reports the
    best ambiguous one). ``block``: candidates of the first screened block (doubling).

    Returns
    -------
    index : int or None
        Row of ``U`` (None: no candidate is safe and beats ``incumbent``).
    value, lower : float
        Its exact worst case and certified lower bound (``incumbent`` and ``-inf`` when
        None).
    """
    return _search(problem, inner, U, stats, incumbent, limit, upper, certified_only, block,
                   False)[:3]


def certified_best(
    problem: Problem, inner: InnerMinimizer, U: FloatArray, stats: SearchStats,
    limit: int | None = None, upper: FloatArray | None = None, block: int = SCREEN_BLOCK,
) -> tuple[int | None, tuple[int, float] | None]:
    """:func:`best_of` with ``certified_only`` and no incumbent, also tracking the ambiguous
    candidates: one whose bound beats both incumbents is given the exact safety test and
    its exact worst case all the same (on a budget of ``limit`` of its own).

    Returns
    -------
    index : int or None
        Row of the best candidate the screen certifies safe (None: none).
    ambiguous : (int, float) or None
        Row and exact worst case of the best candidate the screen left ambiguous that the
        exact safety test proves safe and that beats ``index``'s (None: none).
    """
    i, _, _, ambiguous = _search(problem, inner, U, stats, -np.inf, limit, upper, True, block,
                                 True)
    return i, ambiguous


def _search(
    problem: Problem, inner: InnerMinimizer, U: FloatArray, stats: SearchStats,
    incumbent: float, limit: int | None, upper: FloatArray | None, certified_only: bool,
    block: int, track_ambiguous: bool,
) -> tuple[int | None, float, float, tuple[int, float] | None]:
    """The search of :func:`best_of` and :func:`certified_best`."""
    n = U.shape[0]
    stats.evaluated += n
    amb: tuple[int, float] | None = None
    upper = inner.upper(U) if upper is None else upper
    order = np.argsort(-upper, kind="stable")
    status = np.zeros(n, dtype=int)
    pending: dict[int, np.ndarray] = {}
    screened = 0
    best_i: int | None = None
    best_val = incumbent
    best_low = -np.inf
    budget = _Budget(limit)
    for rank, i in enumerate(order):
        if not np.isfinite(upper[i]) or upper[i] <= best_val:
            break  # (the order is by bound: no later candidate beats best_val either)
        if rank == screened:  # screen the next block of the visit order
            screened += _screen_chunk(problem, U, order[screened: screened + block], status,
                                      pending)
            block *= 2
        if status[i] == UNSAFE:
            continue
        if (best_i is not None and stats.deadline is not None
                and time.perf_counter() > stats.deadline):
            stats.time_limited = True  # the incumbent is kept, the rest not visited
            break
        tracked = status[i] == AMBIGUOUS and certified_only
        if tracked and (not track_ambiguous or (amb is not None and upper[i] <= amb[1])):
            continue
        admit = budget.admit(tracked)
        if admit is None:
            break
        if not admit:
            continue
        if status[i] == AMBIGUOUS:
            stats.socp_solves += int(pending[i].sum())
            if exact_clearance(problem, U[i], pending[i]) <= UNSAFE_TOL:
                continue
        cutoff = best_val if not tracked or amb is None else max(best_val, amb[1])
        res = inner.exact(U[i], cutoff=cutoff)
        stats.exact_evaluations += 1
        if tracked:
            if res.value > cutoff:
                amb = (int(i), res.value)
            continue
        if res.value > best_val:
            best_i, best_val, best_low = int(i), res.value, res.lower
            stats.inner_exhaustive = res.exhaustive
    if amb is not None and amb[1] <= best_val:
        amb = None  # a certified candidate found later beats it
    return best_i, best_val, best_low, amb
