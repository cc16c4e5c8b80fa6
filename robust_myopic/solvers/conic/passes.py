"""When a conic decision solves a further pass (``formulations/conic-common.md``,
"Nonconvex free space: passes and starts").

A pass solves the convex program ``P(r)``: maximise ``f_r(u)`` over ``u ∈ C ∩ H_r``, where
the decision box, the state rows ``C`` and the target bounds do not depend on the
linearisation point ``r``, and only two things do — the robust half-space rows ``H_r``
(separating half-spaces chosen at ``r``) and each repulsion term's direction ``a_t(r)``.
Every ``P(r)`` is a conservative (certified) restriction of the robust problem, so any pass
only adds certified candidates; the next pass solves ``P(u1)`` at the solution ``u1``.

After a pass, the repulsion directions are re-linearised at ``u1`` and ``u1`` is certified
again under them, which costs no solve. The robust half-space rows (most of a linearisation's
time) are re-linearised at ``u1`` then too when a held row is active at ``u1`` (the test
below needs them) or ``u1`` is not certified; otherwise only once the next pass is to be
solved. Either way they are written once, as that pass's parameters. The next pass is solved
only when

1. ``u1`` is not the linearisation point (else ``P(u1)`` is ``P(r)``, whose solution is
   ``u1``: it cannot change anything), and
2. either a robust half-space row held in ``P(r)`` is active at ``u1`` (slack at most
   :data:`ACTIVE_TOL`: the linearised obstacle, not the goodness, stopped the step) and
   re-linearising at ``u1`` moved it (a half-space of another direction or offset, or none,
   in its slot: only then may the next pass go further), or re-linearising raised the
   certificate at ``u1`` by more than :data:`PASS_GAIN_TOL` relative (the linearisation of
   the repulsion terms is what limits the value there).

Condition 1 is exact. The first part of condition 2 is exact for the rows: ``P(r)`` is
convex, so ``u1`` stays its optimum when its inactive rows are dropped; when every active row
is held again unchanged in ``P(u1)`` (its other rows hold at ``u1``, which they are chosen
at), ``u1`` is optimal over ``P(u1)``'s rows for ``P(r)``'s objective — typically a
polytope's face, which does not move with the linearisation point. Only the objective then
differs, the repulsion directions, which the second part tests at ``u1``: when it does not
hold, the re-linearised program is tight at ``u1`` to the tolerance, so its solution is
expected at ``u1`` — not proved (the repulsion directions do move); the decisions this
changes are measured by ``validate`` and ``bench``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..._validate import FloatArray
from ...problem import Problem
from .compiled import Compiled
from .direct import SOLVED
from .reuse import Chain
from .rows import SAFETY_TOL

__all__ = ["ACTIVE_TOL", "PASS_GAIN_TOL", "ROW_SAME_TOL", "SAME_TOL", "active_held_rows",
           "held_rows_moved", "pass_chain", "same_point", "worth_another_pass"]

#: ``u1`` equals the linearisation point when no input differs by more than this
#: (relative to ``1 + |r|``).
SAME_TOL = 1e-9

#: A robust half-space row is inactive at ``u1`` when its slack exceeds this (m): ten times
#: the slack every row is imposed with, far above the solver's feasibility tolerance.
ACTIVE_TOL = 10.0 * SAFETY_TOL

#: A further pass is solved when re-linearising raised the certified value at ``u1`` by more
#: than this, relative to ``1 + |value|``.
PASS_GAIN_TOL = 1e-5

#: A half-space row is re-chosen unchanged when its normal and offset differ by at most this
#: (relative to ``1 + |value|``).
ROW_SAME_TOL = 1e-10


def active_held_rows(comp: Compiled, u: FloatArray) -> tuple[np.ndarray, FloatArray,
                                                                FloatArray]:
    """The robust half-space rows held in ``comp`` (as linearised now) that are active at
    ``u`` (slack at most :data:`ACTIVE_TOL`): their indices among every row of the
    linearisation and copies of their half-spaces ``(A, b)``, for :func:`held_rows_moved`."""
    if comp.pairs is None or not comp.pair_index.size or comp.pair_halfspaces is None:
        empty = np.zeros(0, dtype=int)
        return empty, np.zeros((0, 0)), np.zeros(0)
    held = comp.pair_index
    active = held[comp.pair_slack(u)[held] <= ACTIVE_TOL]
    A, b = comp.pair_halfspaces
    return active, np.array(A[active]), np.array(b[active])


def held_rows_moved(comp: Compiled | None, active: np.ndarray, A: FloatArray,
                    b: FloatArray) -> bool:
    """Whether re-linearising ``comp`` moved one of the rows :func:`active_held_rows` found
    active: the slot no longer held, or its half-space changed by more than
    :data:`ROW_SAME_TOL`. False when none was active (True when ``comp`` is None)."""
    if not active.size:
        return False
    if (comp is None or comp.pair_halfspaces is None
            or not np.isin(active, comp.pair_index).all()):
        return True
    A_new, b_new = comp.pair_halfspaces
    return not (_close(A_new[active], A) and _close(b_new[active], b))


def _close(new: FloatArray, old: FloatArray) -> bool:
    return bool(np.all(np.abs(new - old) <= ROW_SAME_TOL * (1.0 + np.abs(old))))


def same_point(reference: FloatArray, u: FloatArray) -> bool:
    """Whether ``u`` is the linearisation point ``reference`` (:data:`SAME_TOL`): then
    ``P(u)`` is ``P(reference)`` and re-linearising at ``u`` writes the same parameters."""
    return float(np.max(np.abs(u - reference), initial=0.0)) <= SAME_TOL * (
        1.0 + float(np.max(np.abs(reference), initial=0.0)))


def worth_another_pass(reference: FloatArray, u: FloatArray, before: float, after: float,
                       held_active: bool) -> bool:
    """The module docstring's test: solve ``P(u)`` after ``P(reference)`` returned ``u``?

    Parameters
    ----------
    reference, u : ndarray
        The last pass's linearisation point and solution.
    before, after : float
        The certified value at ``u`` under the linearisation at ``reference`` and at ``u``.
    held_active : bool
        Whether a held row active at ``u`` under the linearisation at ``reference`` moved
        when re-linearised at ``u`` (:func:`held_rows_moved`).
    """
    if same_point(reference, u):
        return False
    if held_active:
        return True
    if not (np.isfinite(before) and np.isfinite(after)):
        return True
    return bool(after - before > PASS_GAIN_TOL * (1.0 + abs(before)))


def pass_chain(formulation: Any, problem: Problem, start_u: FloatArray
               ) -> tuple[Chain, float]:
    """Up to ``formulation.passes`` solves of a conic formulation
    (:class:`~robust_myopic.solvers.conic.base.ConicFormulation`) from one linearisation
    point, and the compile time spent.

    After each solve its solution ``u`` is certified, the repulsion directions are
    re-linearised at ``u`` and ``u`` is certified again. The robust half-space rows are
    re-linearised at ``u`` too when a held row is active there (to test whether it moved)
    or ``u`` was not certified; otherwise only when a further pass is solved (its
    parameters, written once). The next pass is solved when :func:`worth_another_pass`.
    """
    comp_time = formulation.linearise(problem, start_u)
    chain = Chain()
    reference = start_u
    for p in range(formulation.passes):
        comp = formulation._compiled
        assert comp is not None
        status, t_solve, iters = formulation.run(comp.program)
        chain.solver_time += t_solve
        chain.iterations += iters
        chain.statuses.append(status)
        if status not in SOLVED or comp.u.value is None:
            break
        u = problem.decision_set.clip(np.asarray(comp.u.value, dtype=float))
        before, safe = _certify(formulation, chain, problem, u)
        if p + 1 == formulation.passes or same_point(reference, u):
            break
        active = active_held_rows(comp, u)
        # else the rows wait for a pass (a rejected u re-linearises all, for the fallback)
        rows_too = bool(active[0].size) or not (safe and np.isfinite(before))
        if rows_too:
            comp_time += formulation.linearise(problem, u)
        else:
            comp.assign_repulsions(problem, u)
        held_active = rows_too and held_rows_moved(formulation._compiled, *active)
        after, _ = _certify(formulation, chain, problem, u)
        if not worth_another_pass(reference, u, before, after, held_active):
            break
        if not rows_too:
            comp_time += formulation.linearise(problem, u)
        reference = u
    return chain, comp_time


def _certify(formulation: Any, chain: Chain, problem: Problem, u: FloatArray
             ) -> tuple[float, bool]:
    """``u`` certified under the current linearisation and offered to ``chain``: its
    certified value and whether it is certified safe."""
    terms, safe = formulation.certified_terms(problem, u)
    value = float(sum(terms.tolist(), 0.0))
    formulation._consider(chain, value, u, terms, safe)
    return value, safe
