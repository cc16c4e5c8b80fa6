"""One compiled conic problem: the decision variable, the parameter blocks and the cvxpy problem.

Built once per :class:`~robust_myopic.solvers.conic.parameters.Structure`; each
cycle only writes parameter values. The formulation supplies the target-term
bound (:meth:`~robust_myopic.solvers.conic.base.ConicFormulation.target_bound`);
everything else — repulsion through the separating half-space, the robust
hard constraints, the decision box — is the same for every formulation.
"""

from __future__ import annotations

from typing import Any, Protocol

import cvxpy as cp
import numpy as np

from ..._validate import FloatArray
from ...goodness import LandingTerm, ObstacleRepulsion, TargetDistance
from ...problem import Problem
from ...uncertainty import block_slices
from .direct import Program, set_value
from .parameters import BoxBlock, CutBlock, HalfspaceBlock, HalfspaceRows, Structure, TargetBlock
from .rows import STATE_TOL, PairRows, held_rows, pair_rows


class CompiledFor(Protocol):
    """What a compiled problem needs of its formulation
    (:class:`~robust_myopic.solvers.conic.base.ConicFormulation` provides it)."""

    name: str
    h_min: float

    def target_bound(
        self, block: TargetBlock, u: cp.Variable, blocks: tuple[int, ...]
    ) -> tuple[Any, list[Any], dict[str, Any]]:
        """``(U ≥ max_z ‖a(u) + B(u) z‖², constraints, named variables)``."""
        ...

__all__ = ["Compiled", "CompiledFor"]


class Compiled:
    """One compiled cvxpy problem and its parameter blocks.

    ``pair_slots`` is the number of robust half-space rows the problem holds
    (default: one per check point and obstacle piece). With fewer slots, each
    cycle writes only the rows that may be active on the decision set (the
    others hold on all of it, see :meth:`HalfspaceRows.lower_bound`) and fills
    the unused slots with never-active rows.

    ``cuts``: with ``cuts > 0`` (the ``cutting-set`` formulation) the objective is the
    epigraph ``max t`` s.t. ``t <= Ĝ(u, z_k)`` for ``cuts`` slots of perturbations
    ``z_k`` (:class:`CutBlock`), every term joined per perturbation; the per-term blocks
    still hold their values (the fallback programs copy them) but are not in the problem.

    ``elastic``: the robust half-space rows become soft — ``slack + σ >= 0``,
    ``σ >= 0``, ``Σ σ <= cap`` (a parameter): the goal's optimum among the
    inputs whose total violation is at most ``cap``. The second stage of the
    fallback of an infeasible decision (:mod:`.fallback`). ``repulsion=False`` leaves the
    repulsion terms out (the elastic fallback's second try).
    """

    def __init__(
        self, formulation: CompiledFor, problem: Problem, pair_slots: int | None = None,
        elastic: bool = False, cuts: int = 0, repulsion: bool = True,
    ) -> None:
        self.structure = Structure.of(problem)
        st = self.structure
        self.u = cp.Variable(st.m, name="u")
        #: The decision box (parameters: its bounds are written every cycle).
        self.box = BoxBlock(st.m)
        self.targets: dict[int, TargetBlock] = {}
        self.repulsions: dict[int, tuple[HalfspaceBlock, cp.Variable]] = {}
        self.target_vars: dict[int, dict[str, Any]] = {}
        objective, constraints = self._goodness(formulation, problem, cuts, repulsion)
        #: The cut slots (``cuts > 0`` only).
        self.cuts: CutBlock | None = None
        if cuts:
            self.cuts = CutBlock(problem, cuts, self.u, formulation.h_min)
            constraints += self.cuts.constraints
            objective = [-self.cuts.t]
        self.pairs: HalfspaceBlock | None = None
        #: The separating half-spaces ``(A, b)`` of the last linearisation (rows as in pairs).
        self.pair_halfspaces: tuple[FloatArray, FloatArray] | None = None
        #: Every robust half-space row of the last linearisation (rows as in pair_halfspaces).
        self.pair_rows: HalfspaceRows | None = None
        #: Which of those rows the slots of ``pairs`` hold (the rest hold on the decision set).
        self.pair_index: np.ndarray = np.zeros(0, dtype=int)
        total = st.n_checks * st.pieces
        self.pair_slots = total if pair_slots is None else max(1, min(int(pair_slots), total))
        #: Largest total violation of the robust half-spaces (elastic problems only; with
        #: advisory pieces, of the rows of the other pieces).
        self.cap: cp.Parameter | None = None
        #: With advisory pieces (elastic problems only): 1 for each slot holding a row of an
        #: advisory piece, 0 otherwise, and the largest total violation of those rows.
        self.soft: cp.Parameter | None = None
        self.soft_cap: cp.Parameter | None = None
        #: The state constraints' rows (hard in every program, fallbacks included).
        self.state: HalfspaceBlock | None = None
        if st.n_state:
            self.state = HalfspaceBlock(st.n_state, int(sum(st.blocks)), st.m, st.blocks,
                                        name="state")
            constraints += self.state.at_least(self.u, STATE_TOL)
        if total:
            constraints += self._pair_constraints(elastic)
        goal = sum(objective[1:], objective[0]) if objective else cp.Constant(0.0)
        self.problem = cp.Problem(cp.Minimize(goal), constraints)
        self.program = Program(self.problem)
        if not self.problem.is_dcp(dpp=True):  # type: ignore[call-arg]  # pragma: no cover
            raise AssertionError(f"{formulation.name} is not DPP")

    def _goodness(self, formulation: CompiledFor, problem: Problem, cuts: int,
                  repulsion: bool = True) -> tuple[list[Any], list[Any]]:
        """The goodness terms' objective parts and constraints (the decision box first): a
        target term's bound (the formulation's; its squared distance when nominal; none
        with cuts, whose epigraph replaces the objective), a repulsion term's distance
        variable over its robust half-space."""
        st = self.structure
        u = self.u
        K = int(sum(st.blocks))
        objective: list[Any] = []
        constraints: list[Any] = self.box.constraints(u)
        for t, kind in enumerate(st.terms):
            term = problem.goodness.terms[t]
            if kind == "target":
                assert isinstance(term, (TargetDistance, LandingTerm))
                block = TargetBlock(st.dim, K, st.m, name=f"target{t}")
                cons: list[Any] = []
                extra: dict[str, Any] = {}
                if cuts:
                    bound = None
                elif K == 0:  # nominal: the term is its squared distance, for every formulation
                    bound = cp.sum_squares(block.a(u))
                else:
                    bound, cons, extra = formulation.target_bound(block, u, st.blocks)
                self.targets[t] = block
                self.target_vars[t] = extra
                if bound is not None:
                    objective.append(term.weight * bound)
                constraints += cons
            elif kind == "repulsion" and repulsion:
                assert isinstance(term, ObstacleRepulsion)
                hs = HalfspaceBlock(1, K, st.m, st.blocks, name=f"repulsion{t}")
                h = cp.Variable(name=f"h{t}")
                self.repulsions[t] = (hs, h)
                if not cuts:
                    constraints += [*hs.at_least(u, h), h >= formulation.h_min]
                    objective.append(term.tau * cp.power(h, -2))
        return objective, constraints

    def _pair_constraints(self, elastic: bool) -> list[Any]:
        """The robust half-space slots ``pairs`` and their constraints: hard rows, or (elastic)
        rows made soft by violations ``sigma >= 0`` whose total is capped."""
        st = self.structure
        u = self.u
        self.pairs = HalfspaceBlock(self.pair_slots, int(sum(st.blocks)), st.m, st.blocks,
                                    name="pairs")
        if not elastic:
            return list(self.pairs.at_least(u))
        # sigma >= 0 as a constraint, not a variable attribute: cvxpy would substitute an
        # attributed variable, and the direct path reads variables by column
        sigma = cp.Variable(self.pair_slots, name="sigma")
        self.cap = cp.Parameter(nonneg=True, name="cap")
        constraints = [*self.pairs.at_least(u, -sigma), sigma >= 0]
        if st.advisory:
            self.soft = cp.Parameter(self.pair_slots, nonneg=True, name="soft")
            self.soft_cap = cp.Parameter(nonneg=True, name="soft_cap")
            constraints += [(1.0 - self.soft) @ sigma <= self.cap,
                            self.soft @ sigma <= self.soft_cap]
        else:
            constraints.append(cp.sum(sigma) <= self.cap)
        return constraints

    def assign(self, problem: Problem, reference: FloatArray, prune: bool = True,
               rows: PairRows | None = None) -> int:
        """Write every parameter for ``problem``, linearising at ``reference``.

        ``rows``: the robust half-space rows at ``reference`` if already computed
        (else :func:`~.rows.pair_rows` with ``prune``). Returns 0, or the number of
        robust half-space rows needed when they do not fit the slots (nothing is then
        written to the slots).
        """
        self.box.assign(problem.decision_set.lower, problem.decision_set.upper)
        if self.state is not None and problem.state_rows is not None:
            self.state.assign_rows(problem.state_rows)
        tp = problem.term_points
        for t, block in self.targets.items():
            term = problem.goodness.terms[t]
            assert isinstance(term, (TargetDistance, LandingTerm))
            block.assign(tp.c0[t] - term.target, tp.C[t], tp.E0[t], tp.E1[t])
        self.assign_repulsions(problem, reference)
        if self.pairs is not None:
            pairs = rows if rows is not None else pair_rows(problem, reference, prune)
            self.pair_halfspaces = (pairs.A, pairs.b)
            self.pair_rows = pairs.rows
            self.pair_index = pairs.index
            if pairs.index.size > self.pair_slots:
                return int(pairs.index.size)
            self.pairs.assign_rows(held_rows(pairs, self.pair_slots))
        return 0

    def assign_repulsions(self, problem: Problem, reference: FloatArray) -> None:
        """Write the repulsion terms' directions ``a_t(reference)``: the only parameters
        besides the robust half-space rows that depend on the linearisation point."""
        tp = problem.term_points
        ref_terms = tp.center(reference[None])[0]
        for t, (hs, _) in self.repulsions.items():
            term = problem.goodness.terms[t]
            assert isinstance(term, ObstacleRepulsion)
            rel = ref_terms[t] - term.center
            norm = float(np.linalg.norm(rel))
            a = rel / norm if norm > 1e-12 else np.eye(rel.size)[0]
            hs.assign(a[None], np.array([float(a @ term.center)]), tp.c0[t : t + 1],
                      tp.C[t : t + 1], tp.E0[t : t + 1], tp.E1[t : t + 1])

    def copy_values_from(self, other: Compiled) -> None:
        """Write ``other``'s parameter values (same structure and slots) into this problem."""
        self.box.copy_from(other.box)
        pairs: list[tuple[Any, Any]] = []
        for t, block in self.targets.items():
            src = other.targets[t]
            pairs += [(block.a0, src.a0), (block.A1, src.A1), (block.B0, src.B0),
                      (block.B1, src.B1)]
        blocks = [(hs, other.repulsions[t][0]) for t, (hs, _) in self.repulsions.items()]
        if self.state is not None and other.state is not None:
            blocks.append((self.state, other.state))
        if self.pairs is not None and other.pairs is not None:
            blocks.append((self.pairs, other.pairs))
        for dst, src_hs in blocks:
            pairs += [(dst.g0, src_hs.g0), (dst.g1, src_hs.g1), (dst.W0, src_hs.W0),
                      (dst.W1, src_hs.W1)]
        for dst_p, src_p in pairs:
            if dst_p is not None and src_p is not None:
                set_value(dst_p, src_p.value)
        self.pair_halfspaces, self.pair_rows = other.pair_halfspaces, other.pair_rows
        self.pair_index = other.pair_index

    def state_slack(self, u: FloatArray) -> FloatArray:
        """Numpy slack of every state row at ``u`` (empty without state constraints)."""
        if self.state is None:
            return np.zeros(0)
        return self.state.evaluate(u)

    def pair_slack(self, u: FloatArray) -> FloatArray:
        """Numpy slack of every robust half-space row at ``u`` (all rows, not only the slots)."""
        if self.pair_rows is None:
            return np.zeros(0)
        return self.pair_rows.evaluate(u, block_slices(self.structure.blocks))
