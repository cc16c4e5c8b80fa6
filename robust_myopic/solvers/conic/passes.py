"""When a conic decision solves a further pass (``formulations/conic-common.md``,
"Nonconvex free space: passes and starts").

A pass solves the convex program ``P(r)``: maximise ``f_r(u)`` over ``u ∈ C ∩ H_r``, where
the decision box, the state rows ``C`` and the target bounds do not depend on the
linearisation point ``r``, and only two things do — the robust half-space rows ``H_r``
(separating half-spaces chosen at ``r``) and each repulsion term's direction ``a_t(r)``.
Every ``P(r)`` is a conservative (certified) restriction of the robust problem, so any pass
only adds certified candidates; the next pass solves ``P(u1)`` at the solution ``u1``.

Before it is solved its parameters are written (once: they are the next pass's) and ``u1``
is certified again under them, which costs no solve. The next pass is solved only when

1. ``u1`` is not the linearisation point (else ``P(u1)`` is ``P(r)``, whose solution is
   ``u1``: it cannot change anything), and
2. either a robust half-space row held in ``P(r)`` is active at ``u1`` (slack at most
   :data:`ACTIVE_TOL`: the linearised obstacle, not the goodness, stopped the step, and new
   half-spaces chosen at ``u1`` may let it go further), or re-linearising raised the
   certificate at ``u1`` by more than :data:`PASS_GAIN_TOL` relative (the linearisation of
   the repulsion terms is what limits the value there).

Condition 1 is exact. Condition 2 is a test at ``u1``: when neither of its parts holds, the
re-linearised program is tight at ``u1`` to the tolerance and the held rows do not bind
there, so its solution is expected at ``u1`` — not proved (the repulsion directions do
move); the decisions this changes are measured by ``validate`` and ``bench``.
"""

from __future__ import annotations

import numpy as np

from ..._validate import FloatArray
from .compiled import Compiled
from .rows import SAFETY_TOL

__all__ = ["ACTIVE_TOL", "PASS_GAIN_TOL", "SAME_TOL", "held_row_active", "same_point",
           "worth_another_pass"]

#: ``u1`` equals the linearisation point when no input differs by more than this
#: (relative to ``1 + |r|``).
SAME_TOL = 1e-9

#: A robust half-space row is inactive at ``u1`` when its slack exceeds this (m): ten times
#: the slack every row is imposed with, far above the solver's feasibility tolerance.
ACTIVE_TOL = 10.0 * SAFETY_TOL

#: A further pass is solved when re-linearising raised the certified value at ``u1`` by more
#: than this, relative to ``1 + |value|``.
PASS_GAIN_TOL = 1e-5


def held_row_active(comp: Compiled, u: FloatArray) -> bool:
    """Whether a robust half-space row held in ``comp`` (as linearised now) is active at
    ``u``: slack at most :data:`ACTIVE_TOL`."""
    if comp.pairs is None or not comp.pair_index.size:
        return False
    return bool(float(np.min(comp.pair_slack(u)[comp.pair_index])) <= ACTIVE_TOL)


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
        :func:`held_row_active` at ``u`` under the linearisation at ``reference``.
    """
    if same_point(reference, u):
        return False
    if held_active:
        return True
    if not (np.isfinite(before) and np.isfinite(after)):
        return True
    return bool(after - before > PASS_GAIN_TOL * (1.0 + abs(before)))
