"""What a conic decision applies when no start gives a certified optimum.

``"elastic"`` (default): two solves — the least total violation
``v* = min_u Σ_k max(0, -slack_k(u))`` of the robust half-spaces over the decision
box (a convex program in ``u`` and the violations; an LP for box sets), then the
formulation's own problem with the rows made soft and the total violation capped at
``v*`` (plus 1e-6 relative). Unlike the max-clearance input, a check point violated
whatever the input (e.g. the current state's image) does not dictate the input: the
violations the inputs can remove are removed and the goal is pursued with the rest.
Rows of *advisory* pieces (the approach guard's wedges, ``Polytope(advisory=True)``)
have their own cap: their violation at the least-violation input plus
:data:`ADVISORY_HOLD` (one half) of the previous input's excess over it, or all of an
excess up to :data:`ADVISORY_TOL` (:func:`advisory_cap`) — the goal is pursued among inputs
that remove only part of the guard's violation the previous input would keep, while the
other pieces' rows keep the least violation.
When a repulsion term makes the second program infeasible (its robust distance floor
cannot hold once the set reaches the term's centre), that program is solved again without the
repulsion terms.
``"max_clearance"``: the input maximising the worst robust slack (also the elastic
one's backup). Both see every row, not only the slots of the main problem
(``formulations/conic-common.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import cvxpy as cp
import numpy as np

from ..._validate import FloatArray
from ...decision import Fallback, Status
from ...halfspace_rows import HalfspaceRows
from ...problem import Problem
from ...uncertainty import block_slices
from .compiled import Compiled, CompiledFor
from .direct import SOLVED, Program
from .parameters import BoxBlock, HalfspaceBlock, Structure
from .reuse import Chain
from .rows import SAFETY_TOL, STATE_TOL


class FallbackFor(CompiledFor, Protocol):
    """What the fallback programs need of their formulation
    (:class:`~robust_myopic.solvers.conic.base.ConicFormulation` provides it)."""

    fallback: str
    solver: str

    def run(self, program: Program) -> tuple[str, float, int]:
        """Solve one of its compiled programs: ``(status, solver time, iterations)``."""
        ...

__all__ = ["ADVISORY_HOLD", "ADVISORY_TOL", "FALLBACKS", "FallbackFor", "Fallbacks", "SlackProgram",
           "advisory_cap"]

#: Fallbacks of a decision with no certified optimum (option ``fallback``).
FALLBACKS = ("elastic", "max_clearance")

#: How much of the previous input's excess violation of advisory rows the elastic input may
#: keep: their cap is ``least + ADVISORY_HOLD × max(0, previous - least)``.
ADVISORY_HOLD = 0.5

#: Advisory excess (m, summed over the rows) the elastic input may keep whole: halving an
#: excess of a few centimetres moves the input toward the least-violation program's corner
#: (full climb on the guard) for no safety gain.
ADVISORY_TOL = 0.1


def advisory_cap(least: float, before: float, tol: float = ADVISORY_TOL) -> float:
    """The elastic input's cap on the total violation of advisory rows.

    Parameters
    ----------
    least : float
        Their total violation at the least-violation input (m).
    before : float
        Their total violation at the previous input (m).
    tol : float, optional
        Excess over ``least`` kept whole when it is at most ``tol``
        (default :data:`ADVISORY_TOL`; the sampling grid's rule uses 0).

    Returns
    -------
    float
        ``least + max(ADVISORY_HOLD * excess, min(excess, tol))`` with
        ``excess = max(0, before - least)``: never below ``least``, never above ``before``
        when ``before >= least``.
    """
    excess = max(0.0, before - least)
    return least + max(ADVISORY_HOLD * excess, min(excess, tol))


@dataclass(frozen=True)
class SlackProgram:
    """A program over ``u`` and the robust half-space rows ``hs`` (every row)."""

    program: Program
    u: cp.Variable
    hs: HalfspaceBlock
    box: BoxBlock
    state: HalfspaceBlock | None = None

    @classmethod
    def build(cls, st: Structure, n: int, kind: str) -> SlackProgram:
        """``"clearance"``: max ``s`` s.t. every slack >= ``s``; ``"violation"``: min ``Σ σ``
        s.t. ``slack + σ >= 0``, ``σ >= 0`` (σ by constraint: the direct path reads
        variables by column, and cvxpy substitutes attributed ones)."""
        u = cp.Variable(st.m)
        hs = HalfspaceBlock(n, int(sum(st.blocks)), st.m, st.blocks)
        bounds = BoxBlock(st.m)
        box = bounds.constraints(u)
        state = None
        if st.n_state:  # the state constraints stay hard in every fallback
            state = HalfspaceBlock(st.n_state, int(sum(st.blocks)), st.m, st.blocks,
                                   name="state")
            box += state.at_least(u, STATE_TOL)
        if kind == "clearance":
            s = cp.Variable()
            prob = cp.Problem(cp.Maximize(s), [*hs.at_least(u, s), *box])
        else:
            sigma = cp.Variable(n)
            prob = cp.Problem(cp.Minimize(cp.sum(sigma)),
                              [*hs.at_least(u, -sigma), sigma >= 0, *box])
        return cls(Program(prob), u, hs, bounds, state)


class Fallbacks:
    """The fallback programs of one compiled problem, each built on first use."""

    def __init__(self, formulation: FallbackFor, comp: Compiled) -> None:
        self.formulation = formulation
        self.comp = comp
        self.clearance: SlackProgram | None = None
        self.least: SlackProgram | None = None
        self.joint: SlackProgram | None = None
        self.elastic: Compiled | None = None
        self.elastic_plain: Compiled | None = None
        #: From the last :meth:`input`: positive iff the robust half-space rows cannot all
        #: hold on the decision box — their least total violation (elastic), or minus the
        #: best worst slack (max clearance); None when neither program solved.
        self.infeasibility: float | None = None

    def input(self, problem: Problem) -> tuple[FloatArray, Fallback]:
        """The fallback input and its name (``"previous"`` when every program fails), inside
        ``problem.fallback_box``."""
        self.infeasibility = None
        if self.formulation.fallback == "elastic":
            u = self.elastic_input(problem)
            if u is not None:
                return u, "elastic"
        u = self.max_clearance(problem)
        if u is not None:
            return u, "max_clearance"
        u = self.joint_clearance(problem)
        if u is not None:
            return u, "max_clearance"
        return problem.fallback_box.clip(problem.reference_u), "previous"

    def joint_clearance(self, problem: Problem) -> FloatArray | None:
        """With state constraints that cannot hold with the others: the input maximising the
        worst slack of every row, the state rows and the obstacle's (None without state
        constraints or when it fails)."""
        if problem.state_rows is None:
            return None
        rows = problem.state_rows
        pairs = self.comp.pair_rows
        if pairs is not None:
            rows = HalfspaceRows.concatenate([pairs, rows])
        if self.joint is None or self.joint.hs.n != rows.n:
            self.joint = SlackProgram.build(replace(self.comp.structure, n_state=0), rows.n,
                                            "clearance")
        prog = self.joint
        prog.hs.assign_rows(rows)
        prog.box.assign(problem.fallback_box.lower, problem.fallback_box.upper)
        status, _, _ = self.formulation.run(prog.program)
        if status not in SOLVED or prog.u.value is None:
            return None
        found = problem.fallback_box.clip(np.asarray(prog.u.value, dtype=float))
        if self.infeasibility is None:
            slack = rows.evaluate(found, block_slices(self.comp.structure.blocks))
            self.infeasibility = max(0.0, -float(np.min(slack)))
        return found if np.all(np.isfinite(found)) else None

    def outcome(self, chains: list[Chain]) -> tuple[Status, str]:
        """The status and ``fallback_reason`` of a decision whose ``chains`` (every start's
        passes) hold no certified candidate; call it after :meth:`input`.

        ``"uncertified"`` when every solve returned a solution and the certificate rejected
        each (the reason says what it found, e.g. the worst robust slack against its
        margin); otherwise ``"infeasible"`` (the first solve's status, or, for the generated
        solver, which has no infeasibility certificate, a positive least violation of the
        fallback program) or ``"solver_error"``, with the failed statuses as the reason.
        """
        statuses = [s for c in chains for s in c.statuses]
        rejected = [r for c in chains for r in c.rejected]
        failed = [s for s in statuses if s not in SOLVED]
        if not statuses:
            return "solver_error", "no solve"
        if not failed:
            found = "; ".join(rejected) or "the solver set no solution values"
            return "uncertified", (f"uncertified: every solve ({len(statuses)}) returned a "
                                   f"solution, none passed the certificate: {found}")
        infeasible = statuses[0] in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE) or (
            self.formulation.solver == "CODEGEN" and self.infeasibility is not None
            and self.infeasibility > SAFETY_TOL)  # QOCO has no infeasibility certificate
        reason = "; ".join(dict.fromkeys(failed))
        if rejected:
            reason += "; solved but uncertified: " + "; ".join(rejected)
        return ("infeasible" if infeasible else "solver_error"), reason

    def _solve_rows(self, kind: str, problem: Problem) -> SlackProgram | None:
        """Solve the slack program ``kind`` on the current rows (None if it fails)."""
        rows = self.comp.pair_rows
        assert rows is not None
        attr = "clearance" if kind == "clearance" else "least"
        prog = getattr(self, attr)
        if prog is None:
            prog = SlackProgram.build(self.comp.structure, rows.n, kind)
            setattr(self, attr, prog)
        prog.hs.assign_rows(rows)
        prog.box.assign(problem.fallback_box.lower, problem.fallback_box.upper)
        if prog.state is not None and problem.state_rows is not None:
            prog.state.assign_rows(problem.state_rows)
        status, _, _ = self.formulation.run(prog.program)
        return prog if status in SOLVED and prog.u.value is not None else None

    def max_clearance(self, problem: Problem) -> FloatArray | None:
        """The input maximising the worst robust half-space slack (None without one)."""
        if self.comp.pairs is None or self.comp.pair_rows is None:
            return None
        prog = self._solve_rows("clearance", problem)
        if prog is None:
            return None
        found = problem.fallback_box.clip(np.asarray(prog.u.value, dtype=float))
        if self.infeasibility is None:
            self.infeasibility = max(0.0, -float(np.min(self.comp.pair_slack(found))))
        return found

    def elastic_input(self, problem: Problem) -> FloatArray | None:
        """The goal's optimum among the inputs of least total violation (None if it fails)."""
        comp = self.comp
        if comp.pairs is None or comp.pair_rows is None:
            return None
        prog = self._solve_rows("violation", problem)
        if prog is None:
            return None
        # the total violation at the solution, in numpy (the direct path sets no problem.value)
        at = problem.fallback_box.clip(np.asarray(prog.u.value, dtype=float))
        violation = np.maximum(0.0, -comp.pair_slack(at))
        self.infeasibility = float(np.sum(violation))
        st = comp.structure
        held = soft_cap = None
        if st.advisory:
            # rows piece-major: row r belongs to piece r // n_checks
            soft = np.isin(np.arange(violation.size) // st.n_checks, st.advisory)
            held = np.zeros(comp.pair_slots)
            held[: comp.pair_index.size] = soft[comp.pair_index]
            previous = problem.fallback_box.clip(problem.reference_u)
            before = float(np.sum(np.maximum(0.0, -comp.pair_slack(previous))[soft]))
            soft_cap = advisory_cap(float(np.sum(violation[soft])), before) * (1.0 + 1e-5) + 1e-7
            violation = violation[~soft]
        # the cap sits above the least violation by more than the solvers' tolerance: on the
        # edge (1e-6 relative) Clarabel reported borderline programs infeasible or failed
        cap = float(np.sum(violation)) * (1.0 + 1e-5) + 1e-7
        # with the repulsion terms, then without: once the set reaches a repulsion centre no
        # input gives its robust distance the floor h_min, and the program is infeasible
        for plain in (False, True) if "repulsion" in st.terms else (False,):
            elastic = self._elastic_program(problem, plain)
            assert elastic.cap is not None
            elastic.cap.value = cap
            if elastic.soft is not None and elastic.soft_cap is not None:
                elastic.soft.value = held
                elastic.soft_cap.value = soft_cap
            status, _, _ = self.formulation.run(elastic.program)
            if status in SOLVED and elastic.u.value is not None:
                found = problem.fallback_box.clip(np.asarray(elastic.u.value, dtype=float))
                if np.all(np.isfinite(found)):
                    return found
        return None

    def _elastic_program(self, problem: Problem, plain: bool) -> Compiled:
        """The elastic program (``plain``: without the repulsion terms), built once, with the
        main problem's values and the fallback box written."""
        elastic = self.elastic_plain if plain else self.elastic
        if elastic is None:
            elastic = Compiled(self.formulation, problem, self.comp.pair_slots, elastic=True,
                               repulsion=not plain)
            if plain:
                self.elastic_plain = elastic
            else:
                self.elastic = elastic
        elastic.copy_values_from(self.comp)
        elastic.box.assign(problem.fallback_box.lower, problem.fallback_box.upper)
        return elastic
