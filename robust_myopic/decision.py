"""Decision: the one record every solver returns, and its vocabulary.

``status`` (:data:`Status`) says what the decision is; ``fallback``
(:data:`Fallback`) says which input was applied when it is not the
formulation's optimum; ``exhaustive`` has the same keys
(:data:`EXHAUSTIVE_KEYS`) for every solver:

============  ==================================================================
``outer``     the search over ``u`` is a proven optimum of the solver's own
              problem (a convex program's optimum; never for the grid search)
``inner``     the worst case over the uncertainty set at ``u`` is exact (not a
              bound and not sampled)
``vertices``  every vertex of a box-type set was enumerated
``safety``    the hard-constraint test is exact (not an inner approximation)
============  ==================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from ._validate import FloatArray
from .errors import InvalidParameterError

__all__ = ["EXHAUSTIVE_KEYS", "Decision", "Fallback", "Status", "exhaustive_flags"]

#: What a decision is: a certified optimum; no input satisfies the hard constraints; the
#: numerical solver failed; every solve returned a solution but none passed the numpy
#: certificate (e.g. a robust half-space met only to a solver tolerance looser than the
#: certificate's margin; ``details["fallback_reason"]`` says by how much); the decision raised
#: (kept the previous input); a cycle's observation was not finite (kept the previous input).
Status = Literal["optimal", "infeasible", "solver_error", "uncertified", "decision_error",
                 "observation_nan"]

#: The input applied when it is not the formulation's optimum: the conic formulation's optimum
#: with its robust half-spaces made soft (violation penalised); the input maximising the worst
#: robust clearance; or the previous cycle's input.
Fallback = Literal["elastic", "max_clearance", "previous"]

#: Keys of :attr:`Decision.exhaustive`, the same for every solver (see the module docstring).
EXHAUSTIVE_KEYS = ("outer", "inner", "vertices", "safety")


def exhaustive_flags(*, outer: bool = False, inner: bool = False, vertices: bool = False,
                     safety: bool = False) -> dict[str, bool]:
    """The ``exhaustive`` dictionary with every key of :data:`EXHAUSTIVE_KEYS`."""
    return {"outer": bool(outer), "inner": bool(inner), "vertices": bool(vertices),
            "safety": bool(safety)}


@dataclass(frozen=True, eq=False)
class Decision:
    """The outcome of one decision, whichever formulation produced it.

    Attributes
    ----------
    u : ndarray, shape (m,)
        Chosen base input (always finite and inside the decision set).
    value : float
        Worst-case goodness the formulation assigns to ``u``: the exact value
        for the sampling solver, a certified lower bound for conservative conic
        formulations; ``-inf`` if no admissible input was found.
    lower_bound : float
        Certified lower bound of the worst-case goodness at ``u``.
    status : Status
        ``"optimal"``, ``"infeasible"`` (no input satisfies the hard
        constraints), ``"solver_error"``, ``"uncertified"`` (solutions found, none
        certified), ``"decision_error"`` or ``"observation_nan"`` (see :data:`Status`).
    formulation : str
        Registry name of the formulation.
    fallback : Fallback or None
        None if ``u`` is the formulation's optimum, else the fallback used
        (``"elastic"``, ``"max_clearance"``, ``"previous"``).
    wall_time_s : float
        Wall time of the whole decision (``time.perf_counter``).
    compile_time_s : float
        Time spent building/compiling the formulation for this decision
        (0 for per-cycle updates of a compiled problem).
    solve_time_s : float
        Time reported by the numerical solver (or the search time of the
        sampling solver).
    iterations : int
        Solver iterations (or candidate evaluations of the sampling solver).
    exhaustive : dict of str to bool
        Which parts of the search were exhaustive; keys :data:`EXHAUSTIVE_KEYS`.
    details : dict
        Formulation-specific counters (grid points, QP solves, solver status).
    """

    u: FloatArray
    value: float
    lower_bound: float
    status: Status
    formulation: str
    fallback: Fallback | None = None
    wall_time_s: float = 0.0
    compile_time_s: float = 0.0
    solve_time_s: float = 0.0
    iterations: int = 0
    exhaustive: dict[str, bool] = field(default_factory=exhaustive_flags)
    details: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in get_args(Status):
            raise InvalidParameterError(
                f"unknown decision status {self.status!r}; valid: {list(get_args(Status))}")
        if self.fallback is not None and self.fallback not in get_args(Fallback):
            raise InvalidParameterError(
                f"unknown fallback {self.fallback!r}; valid: {list(get_args(Fallback))} or None")
        if set(self.exhaustive) != set(EXHAUSTIVE_KEYS):
            raise InvalidParameterError(
                f"exhaustive keys must be {list(EXHAUSTIVE_KEYS)}, got {sorted(self.exhaustive)}; "
                "build them with exhaustive_flags()")

    @classmethod
    def keep_previous(
        cls, previous: FloatArray, formulation: str, status: Status, reason: str,
        wall_time_s: float = 0.0,
    ) -> Decision:
        """The decision that keeps the previous input (``fallback="previous"``, value ``-inf``)."""
        return cls(u=np.array(previous, dtype=float, copy=True), value=-np.inf,
                   lower_bound=-np.inf, status=status, formulation=formulation,
                   fallback="previous", wall_time_s=wall_time_s,
                   exhaustive=exhaustive_flags(), details={"error": reason})

    @property
    def feasible(self) -> bool:
        """True if the formulation found an input satisfying every hard constraint."""
        return self.status == "optimal" and bool(np.isfinite(self.value))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``-inf`` values become None)."""

        def num(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        return {
            "u": self.u.tolist(),
            "value": num(self.value),
            "lower_bound": num(self.lower_bound),
            "status": self.status,
            "formulation": self.formulation,
            "fallback": self.fallback,
            "wall_time_s": self.wall_time_s,
            "compile_time_s": self.compile_time_s,
            "solve_time_s": self.solve_time_s,
            "iterations": self.iterations,
            "exhaustive": dict(self.exhaustive),
            "details": dict(self.details),
        }
