"""Decision: the one record every solver returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._validate import FloatArray

__all__ = ["Decision"]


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
    status : str
        ``"optimal"``, ``"infeasible"`` (no input satisfies the hard
        constraints) or ``"solver_error"``.
    formulation : str
        Registry name of the formulation.
    fallback : str or None
        None if ``u`` is the formulation's optimum, else the fallback used
        (``"max_clearance"``, ``"previous"``).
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
        Which parts of the search were exhaustive (see the formulation docs).
    details : dict
        Formulation-specific counters (grid points, QP solves, solver status).
    """

    u: FloatArray
    value: float
    lower_bound: float
    status: str
    formulation: str
    fallback: str | None = None
    wall_time_s: float = 0.0
    compile_time_s: float = 0.0
    solve_time_s: float = 0.0
    iterations: int = 0
    exhaustive: dict[str, bool] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)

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
