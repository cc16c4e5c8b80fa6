"""Work a decision can take from the last one on the same problem data.

The controller's second landing-time pass builds the same problem data (the landing
time did not change) at a new reference input: the passes from a start it shares
with the last decision (the start search's pick, when it picks the same grid point) are
the same solves, and the start grid's bounds are the same. :class:`Reuse` keeps them,
keyed by :func:`fingerprint`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..._validate import FloatArray
from ...problem import Problem
from .rows import SAFETY_TOL
from .starts import StartGrid

__all__ = ["Chain", "Reuse", "fingerprint"]


@dataclass
class Chain:
    """The passes from one start: certified safe candidates ``(value, u, per-term values)``,
    statuses, why a solved pass gave no candidate (``rejected``), and costs."""

    candidates: list[tuple[float, FloatArray, FloatArray]] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)
    solver_time: float = 0.0
    iterations: int = 0

    def consider(self, value: float, u: FloatArray, terms: FloatArray, safe: bool,
                 slack: Callable[[FloatArray], FloatArray] | None) -> None:
        """Keep a solved pass's ``u`` as a candidate when it is certified (safe, finite
        ``value``); otherwise note in :attr:`rejected` what the certificate found
        (``slack``: every robust half-space row's slack at ``u``, for the worst one)."""
        if safe and np.isfinite(value):
            self.candidates.append((value, u, terms))
        elif not safe and slack is not None:
            self.rejected.append(f"worst robust slack {float(np.min(slack(u))):.3g} m below "
                                 f"the certificate's {-SAFETY_TOL * 0.5:.3g} m")
        else:
            self.rejected.append(f"certified value {value:.6g} is not finite")


def fingerprint(problem: Problem, *salt: Any) -> bytes:
    """A digest of everything a decision depends on except the reference input (and
    ``salt``, e.g. the compiled problem's identity)."""
    h = hashlib.blake2b(digest_size=16)
    h.update(str((*salt, id(problem.goodness), problem.blocks)).encode())
    for pts in (problem.term_points, problem.check_points):
        for arr in (pts.c0, pts.C, pts.E0, pts.E1):
            h.update(np.ascontiguousarray(arr).tobytes())
    for arr in (problem.check_radius, problem.decision_set.lower, problem.decision_set.upper):
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.digest()


class Reuse:
    """The chains by start and the start grid of the last problem data."""

    def __init__(self) -> None:
        self.key: bytes | None = None
        self.chains: dict[bytes, Chain] = {}
        self.grid: StartGrid | None = None

    def begin(self, key: bytes | None) -> None:
        """Keep what was found for ``key``; forget everything else."""
        if key is None or key != self.key:
            self.key, self.chains, self.grid = key, {}, None

    def starts(self, problem: Problem, previous: FloatArray, starts: int,
               budget: int, ambiguous: bool = True) -> list[FloatArray]:
        """The linearisation points of a decision (:meth:`StartGrid.best`), the grid of
        ``budget`` built once per problem data; ``[previous]`` when ``starts`` is 0."""
        if starts == 0:
            return [previous]
        if self.grid is None:
            self.grid = StartGrid.of(problem, budget)
        return self.grid.best(problem, previous, starts, ambiguous)

    def previous_too(self, problem: Problem, previous: FloatArray, starts: list[FloatArray],
                     best: tuple[float, Any, Any] | None) -> bool:
        """After the searched starts' chains: solve the previous decision's chain as well?
        Yes when it was not a start and either nothing was certified or the search's bound
        of the worst case at the previous decision exceeds the best certified value (the
        previous decision's basin may then hold a better input)."""
        if any(np.array_equal(u, previous) for u in starts):
            return False
        if best is None or self.grid is None:
            return True
        return self.grid.bound(problem, previous) > best[0]
