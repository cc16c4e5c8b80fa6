"""One compiled conic problem: the decision variable, the parameter blocks and the cvxpy problem.

Built once per :class:`~robust_myopic.solvers.conic.parameters.Structure`; each
cycle only writes parameter values. The formulation supplies the target-term
bound (:meth:`~robust_myopic.solvers.conic.base.ConicFormulation.target_bound`);
everything else — repulsion through the separating half-space, the robust
hard constraints, the decision box — is the same for every formulation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import cvxpy as cp
import numpy as np

from ..._validate import FloatArray
from ...goodness import LandingTerm, ObstacleRepulsion, TargetDistance
from ...problem import Problem
from .direct import Program
from .parameters import HalfspaceBlock, Structure, TargetBlock

if TYPE_CHECKING:
    from .base import ConicFormulation

__all__ = ["Compiled"]


class Compiled:
    """One compiled cvxpy problem and its parameter blocks."""

    def __init__(self, formulation: ConicFormulation, problem: Problem) -> None:
        self.structure = Structure.of(problem)
        st = self.structure
        K = int(sum(st.blocks))
        self.u = cp.Variable(st.m)
        u = self.u
        self.targets: dict[int, TargetBlock] = {}
        self.repulsions: dict[int, tuple[HalfspaceBlock, cp.Variable]] = {}
        self.target_vars: dict[int, dict[str, Any]] = {}
        objective = []
        constraints = [u >= np.array(st.lower), u <= np.array(st.upper)]
        for t, kind in enumerate(st.terms):
            term = problem.goodness.terms[t]
            if kind == "target":
                assert isinstance(term, (TargetDistance, LandingTerm))
                block = TargetBlock(st.dim, K, st.m)
                cons: list[Any] = []
                extra: dict[str, Any] = {}
                if K == 0:  # nominal: the term is its squared distance, for every formulation
                    bound = cp.sum_squares(block.a(u))
                else:
                    bound, cons, extra = formulation.target_bound(block, u, st.blocks)
                self.targets[t] = block
                self.target_vars[t] = extra
                objective.append(term.weight * bound)
                constraints += cons
            elif kind == "repulsion":
                assert isinstance(term, ObstacleRepulsion)
                hs = HalfspaceBlock(1, K, st.m, st.blocks)
                h = cp.Variable()
                self.repulsions[t] = (hs, h)
                constraints += [h <= hs.slack(u)[0], h >= formulation.h_min]
                objective.append(term.tau * cp.power(h, -2))
        self.pairs: HalfspaceBlock | None = None
        #: The separating half-spaces ``(A, b)`` of the last linearisation (rows as in pairs).
        self.pair_halfspaces: tuple[FloatArray, FloatArray] | None = None
        if st.n_checks and st.pieces:
            self.pairs = HalfspaceBlock(st.n_checks * st.pieces, K, st.m, st.blocks)
            constraints.append(self.pairs.slack(u) >= 0)
        total = sum(objective[1:], objective[0]) if objective else cp.Constant(0.0)
        self.problem = cp.Problem(cp.Minimize(total), constraints)
        self.program = Program(self.problem)
        if not self.problem.is_dcp(dpp=True):  # type: ignore[call-arg]  # pragma: no cover
            raise AssertionError(f"{formulation.name} is not DPP")
