"""Shared machinery of the conic formulations (see ``formulations/conic-common.md``).

A conic formulation maximises a concave lower bound of the worst-case goodness

    max_u  - Σ_t w_t U_t(u) - Σ_r τ_r / h_r(u)²
    s.t.   U_t(u) >= max_z ‖c_t(u) + E_t(u) z - r_f‖²        (target terms; formulation-specific)
           h_r(u) <= a_rᵀ(c_r(u) - r_B) - h_Z(E_r(u)ᵀ a_r)    (repulsion terms)
           a_kᵀ c_k(u) - h_Z(E_k(u)ᵀ a_k) >= b_k + ρ_k        (every check point and piece)
           u in the decision box

where ``h_Z`` is the support function of the uncertainty set (exact: a sum of
absolute values over box scalars, of norms over ellipsoid blocks) and
``(a_k, b_k)`` a half-space separating the obstacle piece from the nominal
prediction at the reference input (an inner approximation of the free space:
feasible ⇒ safe). Every product of data is folded into a cvxpy Parameter in
numpy, so the problem is DPP: it is compiled once per controller and each cycle
only writes parameter values.

The value reported is *certified*: recomputed in numpy at the returned ``u``
from the formulation's bound (not read from the solver), so it is a lower bound
of the true worst case at that ``u`` up to floating point.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any

import cvxpy as cp
import numpy as np

from ..._validate import FloatArray, check_options, flag, positive_float, positive_int
from ...decision import Decision, exhaustive_flags
from ...errors import InvalidParameterError
from ...problem import Problem
from .backends import BACKENDS, backend_options, check_backend
from .certify import Certification
from .compiled import Compiled
from .direct import Program, solve_cvxpy, solve_direct
from .fallback import FALLBACKS, Fallbacks
from .parameters import Structure, TargetBlock
from .passes import pass_chain
from .reuse import Chain, Reuse, fingerprint
from .rows import SAFETY_TOL, PairRows, pair_rows

if TYPE_CHECKING:
    from ..codegen.backend import GeneratedSolver

__all__ = ["FALLBACKS", "MIN_SLOTS", "SAFETY_TOL", "SLOT_STEP", "SOLVERS", "ConicFormulation"]

#: The supported numerical solvers (backends, :data:`.backends.BACKENDS`): Clarabel (the
#: default), SCS, MOSEK when installed (each solves every conic formulation, SDP included;
#: each with the default options of :data:`.backends.DEFAULT_OPTIONS`, under which they give
#: the same decisions), and ``"CODEGEN"``, the generated C solver of an export (option
#: ``codegen_dir``). Tests skip the ones not installed.
SOLVERS = tuple(BACKENDS)

#: Robust half-space slots of a compiled problem at least (see the ``prune`` option), and the
#: step they grow by (twice the rows needed, rounded up to it).
MIN_SLOTS = 128
SLOT_STEP = 32


class ConicFormulation(Certification, ABC):
    """A conic formulation of the robust step (abstract; see module docstring).

    Parameters
    ----------
    options : dict, optional
        ``passes`` (int, default 2): solves per start at most, each re-linearising
        the obstacle half-spaces and repulsion directions at the previous pass's
        solution, a further one only when it may pay (:mod:`.passes`); ``starts``
        (int, default 1): linearisation points, the best candidates of the exact
        start search over a grid of the decision set and the previous decision
        (:mod:`.starts`; 0: the previous decision alone, no search); ``ambiguous_start`` (bool,
        default off, on for ``cutting-set``): a second start at the best ambiguous candidate;
        ``start_budget`` (int, default 1024): points of that grid; ``h_min`` (float,
        default 1e-3): lower bound of the repulsion distance variable;
        ``solver_options`` (dict): passed to the solver over its defaults
        (:data:`.backends.DEFAULT_OPTIONS`), key by key; ``direct`` (bool,
        default True): with Clarabel, re-solve through the cached parametric
        program and a direct Clarabel call instead of ``Problem.solve``;
        ``prune`` (bool, default True): hold only the robust half-space rows
        that may be active on the decision set (a row whose lower bound over the
        whole box is positive is redundant: the feasible set, so the decision,
        is the same), in slots that grow (one recompilation) when more are needed;
        redundant pairs are also not refined. Certification always checks every row;
        ``fallback`` (``"elastic"``, default, or ``"max_clearance"``): the input
        of a decision with no certified optimum — the goal's optimum among the
        inputs of least total robust half-space violation, or the input
        maximising the worst robust slack (also the elastic one's backup);
        ``codegen_dir`` (path, with ``solver="CODEGEN"`` only): an export directory of
        ``robust-myopic export`` for this controller — the main problem of every pass
        is solved by its generated C solver (``solver_options`` are then its QOCO
        settings), the fallback programs by Clarabel on the host.
    solver : str, optional
        ``"CLARABEL"`` (default), ``"SCS"``, ``"MOSEK"`` (when installed) or
        ``"CODEGEN"`` (:data:`SOLVERS`).
    """

    #: Registry name.
    name: str
    OPTIONS: tuple[str, ...] = ("passes", "h_min", "solver_options", "starts", "start_budget",
                                "direct", "prune", "fallback", "codegen_dir", "ambiguous_start")
    #: The ``ambiguous_start`` default (on in ``cutting-set``, which reaches the robust optimum).
    AMBIGUOUS_START = False

    def __init__(self, options: dict[str, Any] | None = None, solver: str | None = None) -> None:
        check_options(options, self.OPTIONS, f"the {self.name} formulation")
        opts = dict(options or {})
        self.passes = positive_int(opts.get("passes", 2), "passes")
        self.h_min = positive_float(opts.get("h_min", 1e-3), "h_min")
        self.solver_options: dict[str, Any] = dict(opts.get("solver_options") or {})
        self.starts = positive_int(opts.get("starts", 1), "starts", minimum=0)
        self.start_budget = positive_int(opts.get("start_budget", 1024), "start_budget",
                                        minimum=2)
        name = check_backend(solver, f"the {self.name} formulation")
        self.solver = name
        #: The solver of the programs the generated code does not hold (all of them unless
        #: ``solver="CODEGEN"``).
        self.host_solver = "CLARABEL" if name == "CODEGEN" else name
        #: Options of the host solver: its defaults (:data:`.backends.DEFAULT_OPTIONS`) under
        #: ``solver_options`` key by key (with CODEGEN those go to the generated code instead).
        self.host_options = backend_options(self.host_solver,
                                            None if name == "CODEGEN" else self.solver_options)
        self._generated: GeneratedSolver | None = None
        if name == "CODEGEN" or opts.get("codegen_dir") is not None:  # the optional extra
            from ..codegen.backend import load_backend

            self._generated = load_backend(self.name, name, opts.get("codegen_dir"),
                                           self.solver_options)
        #: The direct Clarabel path; only the rows that may be active; the ambiguous start.
        self.direct, self.prune, self.ambiguous_start = (
            flag(opts.get(k, d), k) for k, d in (("direct", True), ("prune", True),
                                                  ("ambiguous_start", self.AMBIGUOUS_START)))
        fallback = opts.get("fallback", "elastic")
        if fallback not in FALLBACKS:
            raise InvalidParameterError(f"fallback must be one of {list(FALLBACKS)}, got "
                                        f"{fallback!r}")
        #: What an infeasible decision applies (see :mod:`.fallback`).
        self.fallback = str(fallback)
        self.last_solver_time = 0.0
        self._compiled: Compiled | None = None
        self._fallbacks: Fallbacks | None = None
        self.compilations = self.solves = 0
        self._reuse = Reuse()

    def forget_reuse(self) -> None:
        """Forget the passes kept for reuse (:mod:`.reuse`; benchmarks: a whole decision)."""
        self._reuse.begin(None)

    # -- formulation-specific ----------------------------------------------------------------
    @abstractmethod
    def target_bound(
        self, block: TargetBlock, u: cp.Variable, blocks: tuple[int, ...]
    ) -> tuple[Any, list[Any], dict[str, Any]]:
        """Return (expression U ≥ max_z ‖a(u) + B(u) z‖², constraints, named variables).

        Called only with uncertain scalars (``block.K > 0``); the nominal case
        is the squared distance for every formulation.
        """

    @abstractmethod
    def certify_target(
        self, a: FloatArray, B: FloatArray, blocks: tuple[int, ...], extra: dict[str, Any]
    ) -> float:
        """A numpy upper bound of ``max_z ‖a + B z‖²`` valid at the returned point."""

    # -- compile / update -------------------------------------------------------------------
    @property
    def compiled_problem(self) -> cp.Problem | None:
        """The compiled cvxpy problem (None before the first decision)."""
        return None if self._compiled is None else self._compiled.problem

    @property
    def compiled(self) -> Compiled | None:
        """The compiled problem with its parameters, at the last linearisation (None before
        the first decision or :meth:`compile`)."""
        return self._compiled

    @property
    def fallbacks(self) -> Fallbacks | None:
        """The fallback programs of the compiled problem (None before it exists)."""
        return self._fallbacks

    def compile(self, problem: Problem, need: int | None = None) -> float:
        """Compile for ``problem``'s structure, with room for ``need`` robust half-space rows
        (default: those that may be active at the problem's reference input); returns the
        seconds spent. :meth:`solve` calls it when the structure changes."""
        start = time.perf_counter()
        slots, rows = None, None
        st = Structure.of(problem)
        total = st.n_checks * st.pieces
        if self._generated is not None:  # the export's fixed slots
            slots = self._generated.slots_for(total, need)
        elif self.prune and total:
            if need is None:
                rows = pair_rows(problem, problem.reference_u, self.prune)
                need = rows.index.size
            # headroom so that the rows of the next cycles fit without another compilation
            # (problems of up to MIN_SLOTS rows hold them all: compiled once)
            slots = min(total, max(MIN_SLOTS, -(-2 * need // SLOT_STEP) * SLOT_STEP))
        self._build(problem, slots, rows)
        assert self._compiled is not None
        if self._generated is None:  # canonicalise now: the generated code needs none
            self._compiled.problem.get_problem_data(self.host_solver, enforce_dpp=True)
        return time.perf_counter() - start

    def _build(self, problem: Problem, slots: int | None, rows: PairRows | None = None) -> int:
        """A new compiled problem with ``slots`` robust half-space slots, checked against the
        export (``solver="CODEGEN"``) and linearised at the reference input; returns the rows
        that did not fit (0 when they all did)."""
        self._compiled = self._new_compiled(problem, slots)
        if self._generated is not None:
            self._generated.check(self._compiled.problem, self.name, self._compiled.pair_slots)
        self._fallbacks = Fallbacks(self, self._compiled)
        self.compilations += 1
        return self._assign(problem, problem.reference_u, rows)

    def compile_exact(self, problem: Problem, slots: int | None = None) -> Compiled:
        """Compile for ``problem`` with exactly ``slots`` robust half-space slots (default:
        every row), linearised at its reference input; returns the compiled problem.

        What ``robust-myopic export`` generates C code for: a fixed-size problem whose
        slots hold the rows that may be active on every cycle.

        Raises
        ------
        InvalidParameterError
            ``slots`` is below 1 or below the rows that may be active on ``problem``.
        """
        st = Structure.of(problem)
        total = st.n_checks * st.pieces
        chosen = None if not total else total if slots is None else int(slots)
        if chosen is not None and not 1 <= chosen <= total:
            raise InvalidParameterError(
                f"slots must be between 1 and the {total} robust half-space rows, got {slots}")
        need = self._build(problem, chosen)
        if need:
            raise InvalidParameterError(
                f"slots={slots} is below the {need} robust half-space rows that may be active "
                f"at the first decision; pass slots >= {need} (or None: all {total})")
        assert self._compiled is not None
        return self._compiled

    def _new_compiled(self, problem: Problem, slots: int | None) -> Compiled:
        """The compiled problem of this formulation (hook: the cutting set adds cut slots)."""
        return Compiled(self, problem, slots)

    def linearise(self, problem: Problem, reference: FloatArray) -> float:
        """Write the compiled problem's parameters for ``problem`` linearised at
        ``reference`` (one pass's update), recompiling with more slots if the rows that
        may be active do not fit; returns the compile time spent (0 without one)."""
        need = self._assign(problem, reference)
        if need == 0:
            return 0.0
        spent = self.compile(problem, need)
        self._assign(problem, reference)
        return spent

    def _assign(self, problem: Problem, reference: FloatArray,
                rows: PairRows | None = None) -> int:
        """:meth:`Compiled.assign` with this formulation's ``prune`` option."""
        assert self._compiled is not None
        return self._compiled.assign(problem, reference, self.prune, rows)

    # -- solve ------------------------------------------------------------------------------
    def run(self, program: Program) -> tuple[str, float, int]:
        """Solve a compiled program of this formulation (the main one or a fallback's):
        ``(status, solver time, iterations)``.

        Any exception of the modelling layer or the numerical solver becomes a
        ``"solver_error: ..."`` status (the decision then falls back), never a
        traceback.
        """
        try:
            found = None
            comp = self._compiled
            if self._generated is not None and comp is not None and program is comp.program:
                found = self._generated.solve(program.problem)
            elif self.host_solver == "CLARABEL" and self.direct:
                found = solve_direct(program, self.host_options)
            if found is None:
                found = solve_cvxpy(program.problem, self.host_solver, self.host_options)
            self.solves += 1
            self.last_solver_time = found[1]
            return found
        except Exception as exc:  # any solver failure is a recorded fallback
            for var in program.problem.variables():
                var.value = None
            return f"solver_error: {type(exc).__name__}: {exc}", 0.0, 0

    def solve(self, problem: Problem) -> Decision:
        """One decision: solve, re-linearise (``passes``), certify, fall back if needed."""
        start = time.perf_counter()
        compile_time = 0.0
        recompiled = False
        if self._compiled is None or self._compiled.structure != Structure.of(problem):
            recompiled = self._compiled is not None
            compile_time = self.compile(problem)
        comp = self._compiled
        assert comp is not None
        best: tuple[float, FloatArray, FloatArray] | None = None
        solver_time = 0.0
        iterations = 0
        statuses: list[str] = []
        self._reuse.begin(fingerprint(problem, id(self._compiled), self.compilations))
        generated_before = self._generated.solves if self._generated is not None else 0
        reused = 0
        chains: list[Chain] = []  # every start's passes, reused ones too
        previous = problem.decision_set.clip(problem.reference_u)
        starts = self._reuse.starts(problem, previous, self.starts, self.start_budget,
                                     self.ambiguous_start)
        for start_u in starts:  # (a list the loop may append to)
            chain = self._reuse.chains.get(start_u.tobytes())
            if chain is not None:  # the same problem from the same start: the same passes
                reused += 1
            else:
                chain, spent = self._chain(problem, start_u)
                self._reuse.chains[start_u.tobytes()] = chain
                compile_time += spent
                recompiled = recompiled or spent > 0
                solver_time += chain.solver_time
                iterations += chain.iterations
                statuses.extend(chain.statuses)
            chains.append(chain)
            for value, u, terms in chain.candidates:
                if best is None or value > best[0]:
                    best = (value, u, terms)
            if start_u is starts[-1] and self._reuse.previous_too(problem, previous, starts,
                                                                  best):
                starts.append(previous)  # the previous decision's basin too
        details: dict[str, Any] = {
            "solver": self.solver, "statuses": statuses, "recompiled": recompiled,
            "compilations": self.compilations, "reused_starts": reused,
            "grid_starts": sum(not np.array_equal(u, previous) for u in starts),
        }
        if self._generated is not None:  # solves of the generated C code in this decision
            details["generated_solves"] = self._generated.solves - generated_before
        if best is not None:
            value, u, terms = best
            details["certified_terms"] = [float(v) for v in terms]
            return Decision(
                u=u, value=value, lower_bound=value, status="optimal", formulation=self.name,
                wall_time_s=time.perf_counter() - start, compile_time_s=compile_time,
                solve_time_s=solver_time, iterations=iterations,
                exhaustive=exhaustive_flags(outer=True), details=details,
            )
        assert self._fallbacks is not None
        u_fb, how = self._fallbacks.input(problem)
        status, details["fallback_reason"] = self._fallbacks.outcome(chains)
        return Decision(
            u=u_fb, value=-np.inf, lower_bound=-np.inf, status=status, formulation=self.name,
            fallback=how, wall_time_s=time.perf_counter() - start, compile_time_s=compile_time,
            solve_time_s=solver_time, iterations=iterations,
            exhaustive=exhaustive_flags(outer=True), details=details,
        )

    def _consider(self, chain: Chain, value: float, u: FloatArray, terms: FloatArray,
                  safe: bool) -> None:
        """:meth:`Chain.consider` with the compiled problem's every-row slack."""
        comp = self._compiled
        slack = comp.pair_slack if comp is not None and comp.pairs is not None else None
        chain.consider(value, u, terms, safe, slack)

    def _chain(self, problem: Problem, start_u: FloatArray) -> tuple[Chain, float]:
        """Up to ``passes`` solves from one linearisation point (and the compile time spent):
        :func:`.passes.pass_chain`."""
        return pass_chain(self, problem, start_u)
