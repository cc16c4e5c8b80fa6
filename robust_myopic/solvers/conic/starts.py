"""Linearisation points of a conic decision: the previous decision, then the best points
of a coarse grid of the decision set (option ``starts``; ``formulations/conic-common.md``,
"Nonconvex free space: passes and starts")."""

from __future__ import annotations

import numpy as np

from ..._validate import FloatArray
from ...problem import Problem
from ..exact import UNSAFE, SafetyScreen, screen
from .reuse import Reuse

__all__ = ["references", "start_grid"]


def start_grid(problem: Problem, budget: int) -> tuple[FloatArray, FloatArray, SafetyScreen]:
    """The coarse grid of about ``budget`` decision points, their nominal goodness (``-inf``
    where the certified screen proves a collision) and that screen."""
    box = problem.decision_set
    grid = box.grid(max(2, round(budget ** (1.0 / box.dim))))
    scr = screen(problem, grid)
    value = np.where(scr.status == UNSAFE, -np.inf, problem.nominal_value(grid))
    return grid, value, scr


def references(problem: Problem, starts: int, budget: int, reuse: Reuse) -> list[FloatArray]:
    """The previous decision, then the ``starts`` best admissible grid points (kept in
    ``reuse.starts`` for a decision on the same data)."""
    refs = [problem.decision_set.clip(problem.reference_u)]
    if starts == 0:
        return refs
    if reuse.starts is not None:  # the same data as the last decision
        return refs + reuse.starts
    grid, value, _ = start_grid(problem, budget)
    order = np.argsort(-value, kind="stable")
    extra = [grid[i] for i in order[:starts] if np.isfinite(value[i])]
    reuse.starts = extra
    return refs + extra
