"""Validation of conic formulations against the exact sampling solver.

For each problem and each formulation:

1. **conservativeness** — the formulation's certified value at its own ``u``
   is at most the exact worst-case goodness there (``+1e-6`` relative);
2. **optimality gap** — the exact worst case at the formulation's ``u``
   against the exact max-min. The max-min is estimated by the best exact worst
   case known for the problem: the sampling solver's optimum, or a
   formulation's ``u`` when that is better (the sampling solver is a grid plus
   local search, not a certificate). ``gap = (best - W(u_f)) / |best|``; the gap
   to the sampling optimum alone is reported beside it;
3. **safety** — no consistent trajectory under the formulation's ``u`` comes
   within the check radius of B (decided exactly): an ``optimal`` decision
   whose exact worst case is ``-inf`` is a violation.

For a problem with a landing term, also against the **per-trajectory touchdown**
(:func:`~robust_myopic.solvers.exact.touchdown.landing_worst_case`): ``G_td(u)``
is the exact worst case with the landing term's fixed-time value replaced by
``-w e_td(u)²``, ``e_td`` the largest touchdown distance of the consistent
trajectories (each its own predicted path and crossing; over the vertices of
the uncertainty set and the nominal trajectory — a lower bound of the true
largest distance, so ``G_td`` is an upper bound of the true per-trajectory
value). ``touchdown_conservative``: the certified value is at most ``G_td``;
``touchdown_gap``: ``(G_td(u_ref) - G_td(u_f)) / |G_td(u_ref)|`` against the
exact solver's decision ``u_ref``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..errors import InvalidParameterError
from ..goodness import LandingTerm
from ..problem import Problem
from ..solvers import Formulation, make_formulation
from ..solvers.exact.sampling import SamplingSolver
from ..solvers.exact.touchdown import landing_worst_case
from ..solvers.exact.touchdown_bound import touchdown_bound

__all__ = ["FormulationOutcome", "InstanceResult", "summarize", "touchdown_certified_value",
           "touchdown_value", "validate_problems"]

#: Relative tolerance of the conservativeness check.
CONSERVATIVE_RTOL = 1e-6


@dataclass
class FormulationOutcome:
    """One formulation on one problem."""

    status: str
    certified: float
    exact: float
    exact_lower: float
    exhaustive: bool
    wall_time_s: float
    u: FloatArray
    touchdown: float | None = None
    touchdown_error_m: float | None = None
    touchdown_certified: float | None = None
    touchdown_bound_m: float | None = None

    def _at_most(self, value: float, reference: float | None) -> bool | None:
        """``value <= reference`` (+1e-6 relative) for an optimal decision; True if not
        optimal; False when the reference is not finite; None without a reference."""
        if reference is None:
            return None
        if self.status != "optimal":
            return True
        if not np.isfinite(reference):
            return False
        return bool(value <= reference + CONSERVATIVE_RTOL * max(1.0, abs(reference)))

    @property
    def touchdown_certified_conservative(self) -> bool | None:
        """Per-trajectory certified value (:func:`touchdown_certified_value`) <= ``G_td``
        (+1e-6 relative); None without a landing term or a per-trajectory certificate."""
        if self.touchdown_certified is None:
            return None
        return self._at_most(self.touchdown_certified, self.touchdown)

    @property
    def touchdown_conservative(self) -> bool | None:
        """Certified value <= ``G_td`` (+1e-6 relative); None without a landing term."""
        return self._at_most(self.certified, self.touchdown)

    @property
    def conservative(self) -> bool:
        """Certified value <= exact worst case (+1e-6 relative); True if not optimal."""
        return bool(self._at_most(self.certified, self.exact))

    @property
    def unsafe(self) -> bool:
        """An ``optimal`` decision some consistent trajectory makes collide."""
        return self.status == "optimal" and not np.isfinite(self.exact)


@dataclass
class InstanceResult:
    """All formulations on one problem."""

    source: str
    index: int
    reference_value: float
    reference_status: str
    reference_time_s: float
    outcomes: dict[str, FormulationOutcome] = field(default_factory=dict)
    reference_touchdown: float | None = None
    reference_touchdown_error_m: float | None = None
    #: The reference decision's worst case is exact (``exhaustive["inner"]``).
    reference_exact: bool = True
    #: The uncertainty set is a box (box or bias sets), where the reference must be exact.
    box: bool = False

    def exact_pair(self, name: str) -> bool:
        """Both the reference value and formulation ``name``'s evaluation are exact."""
        return self.reference_exact and self.outcomes[name].exhaustive

    def touchdown_gap(self, name: str) -> float | None:
        """``(G_td(u_ref) - G_td(u_f)) / |G_td(u_ref)|`` (None if undefined)."""
        ref, mine = self.reference_touchdown, self.outcomes[name].touchdown
        if ref is None or mine is None or not (np.isfinite(ref) and np.isfinite(mine)):
            return None
        return float((ref - mine) / max(abs(ref), 1e-12))

    @property
    def best_known(self) -> float:
        """Best exact worst case known (reference optimum or a formulation's u)."""
        values = [self.reference_value] + [
            o.exact for o in self.outcomes.values() if np.isfinite(o.exact) and o.exhaustive
        ]
        return float(max(values))

    def gap(self, name: str, against: str = "best") -> float | None:
        """Relative gap of formulation ``name`` (None if undefined, or if the reference or
        the evaluation is not exact: :meth:`exact_pair`)."""
        if not self.exact_pair(name):
            return None
        ref = self.best_known if against == "best" else self.reference_value
        exact = self.outcomes[name].exact
        if not (np.isfinite(ref) and np.isfinite(exact)):
            return None
        return float((ref - exact) / max(abs(ref), 1e-12))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready row."""
        return {
            "source": self.source,
            "index": self.index,
            "reference_value": self.reference_value,
            "reference_status": self.reference_status,
            "reference_exact": self.reference_exact,
            "box": self.box,
            "best_known": self.best_known,
            "formulations": {
                name: {
                    "status": o.status, "certified": o.certified, "exact": o.exact,
                    "exhaustive": o.exhaustive,
                    "gap": self.gap(name), "conservative": o.conservative, "unsafe": o.unsafe,
                    "wall_time_s": o.wall_time_s, "u": o.u.tolist(),
                    "touchdown": o.touchdown, "touchdown_error_m": o.touchdown_error_m,
                    "touchdown_conservative": o.touchdown_conservative,
                    "touchdown_gap": self.touchdown_gap(name),
                    "touchdown_certified": o.touchdown_certified,
                    "touchdown_bound_m": o.touchdown_bound_m,
                    "touchdown_certified_conservative": o.touchdown_certified_conservative,
                }
                for name, o in self.outcomes.items()
            },
            "reference_touchdown": self.reference_touchdown,
            "reference_touchdown_error_m": self.reference_touchdown_error_m,
        }


def touchdown_value(problem: Problem, u: FloatArray, exact: float) -> tuple[float, float] | None:
    """``(G_td(u), e_td(u))`` from the exact worst case ``exact`` at ``u`` (module docstring);
    None when the problem has no landing term."""
    if not problem.landing_paths:
        return None
    if not np.isfinite(exact):  # unsafe: no touchdown value
        return float(exact), float("nan")
    value = float(exact)
    error = 0.0
    for t in problem.landing_paths:
        term = problem.goodness.terms[t]
        assert isinstance(term, LandingTerm)
        worst = landing_worst_case(problem, u, t)
        value += term.weight * (worst.fixed_time_error_m ** 2 - worst.error_m ** 2)
        error = max(error, worst.error_m)
    return value, error


def touchdown_certified_value(
    problem: Problem, u: FloatArray, certified_terms: Sequence[float]
) -> tuple[float, float] | None:
    """A certified lower bound of the per-trajectory worst-case goodness at ``u``.

    ``certified_terms``: a formulation's certified lower bound of each term's own worst case
    (``Decision.details["certified_terms"]``). Each landing term's fixed-time bound is
    replaced by ``-w U²``, ``U`` the certified bound of every consistent trajectory's own
    touchdown distance (:func:`~robust_myopic.solvers.exact.touchdown.touchdown_bound`).
    Returns ``(value, largest U)``; None without a landing term or when a map offers no
    signed distance.
    """
    if not problem.landing_paths:
        return None
    terms = [float(v) for v in certified_terms]
    if len(terms) != len(problem.goodness.terms):
        raise InvalidParameterError(
            f"certified_terms has {len(terms)} values for {len(problem.goodness.terms)} "
            "goodness terms; pass Decision.details['certified_terms'] of this problem")
    worst = 0.0
    for t in problem.landing_paths:
        bound = touchdown_bound(problem, u, t)
        if bound is None:
            return None
        terms[t] = bound.value
        worst = max(worst, bound.error_m)
    return float(sum(terms, 0.0)), worst


def validate_problems(
    problems: Iterable[tuple[str, int, Problem]],
    formulations: Sequence[str],
    reference: SamplingSolver | None = None,
    solver: str | None = None,
    progress: Any = None,
    options: dict[str, Any] | None = None,
) -> list[InstanceResult]:
    """Solve every problem with the reference and each formulation; evaluate exactly.

    Parameters
    ----------
    problems : iterable of (source, index, Problem)
    formulations : sequence of str
        Registered formulation names (conic ones).
    reference : SamplingSolver, optional
        The exact reference (default options).
    solver : str, optional
        Numerical solver of the conic formulations.
    progress : callable, optional
        Called with no argument after each problem (e.g. a tqdm ``update``).
    options : dict, optional
        Options of every conic formulation (e.g. ``{"codegen_dir": ...}`` with
        ``solver="CODEGEN"``).
    """
    ref = reference or SamplingSolver({"time_limit": None})
    solvers: dict[str, Formulation] = {f: make_formulation(f, options, solver)
                                       for f in formulations}
    results: list[InstanceResult] = []
    for source, index, problem in problems:
        start = time.perf_counter()
        decision = ref.solve(problem)
        result = InstanceResult(
            source=source, index=index, reference_value=float(decision.value),
            reference_status=decision.status,
            reference_time_s=time.perf_counter() - start,
            reference_exact=bool(decision.exhaustive.get("inner", False)),
            box=bool(problem.is_box),
        )
        td = touchdown_value(problem, decision.u, float(decision.value))
        if td is not None:
            result.reference_touchdown, result.reference_touchdown_error_m = td
        for name, s in solvers.items():
            d = s.solve(problem)
            exact, lower, exhaustive = ref.evaluate(problem, d.u)
            td = touchdown_value(problem, np.asarray(d.u), float(exact))
            cert = None
            if td is not None and d.status == "optimal" and "certified_terms" in d.details:
                cert = touchdown_certified_value(problem, np.asarray(d.u),
                                                 d.details["certified_terms"])
            result.outcomes[name] = FormulationOutcome(
                status=d.status, certified=float(d.value), exact=float(exact),
                exact_lower=float(lower), exhaustive=bool(exhaustive),
                wall_time_s=d.wall_time_s, u=np.asarray(d.u),
                touchdown=None if td is None else td[0],
                touchdown_error_m=None if td is None else td[1],
                touchdown_certified=None if cert is None else cert[0],
                touchdown_bound_m=None if cert is None else cert[1],
            )
        results.append(result)
        if progress is not None:
            progress()
    return results


def _quantile(values: list[float], q: float) -> float | None:
    return float(np.quantile(values, q)) if values else None


def summarize(results: Sequence[InstanceResult], formulations: Sequence[str]) -> dict[str, Any]:
    """Per-formulation figures of ``validation.json`` (fields documented in ``docs/outputs.md``)."""
    out: dict[str, Any] = {}
    for name in formulations:
        outcomes = [r.outcomes[name] for r in results]
        optimal = [o for o in outcomes if o.status == "optimal"]
        gaps = [g for r in results if (g := r.gap(name)) is not None]
        raw = [g for r in results if (g := r.gap(name, "sampling")) is not None]
        times = [o.wall_time_s for o in outcomes]
        out[name] = {
            "instances": len(outcomes),
            "optimal_count": len(optimal),
            "conservative_fraction": (
                sum(o.conservative for o in optimal) / len(optimal) if optimal else 1.0
            ),
            "unsafe_count": sum(o.unsafe for o in outcomes),
            "infeasible_count": sum(o.status != "optimal" for o in outcomes),
            "gap_median": _quantile(gaps, 0.5),
            "gap_p95": _quantile(gaps, 0.95),
            "gap_max": max(gaps) if gaps else None,
            "gap_vs_sampling_median": _quantile(raw, 0.5),
            "beats_sampling_count": sum(1 for g in raw if g < -1e-9),
            "reference_feasible_but_infeasible": sum(
                1 for r in results
                if np.isfinite(r.reference_value) and r.outcomes[name].status != "optimal"
            ),
            "wall_time_median_s": _quantile(times, 0.5),
            "reference_inexact_count": sum(1 for r in results if not r.reference_exact),
            "reference_inexact_box_count": sum(1 for r in results
                                               if r.box and not r.reference_exact),
            "evaluation_inexact_count": sum(1 for o in outcomes if not o.exhaustive),
            "gap_instances": len(gaps),
        }
        landing = [(r, r.outcomes[name]) for r in results if r.outcomes[name].touchdown is not None]
        if landing:
            opt = [o for _, o in landing if o.status == "optimal"]
            td_gaps = [g for r, _ in landing if (g := r.touchdown_gap(name)) is not None]
            errs = [o.touchdown_error_m for _, o in landing
                    if o.touchdown_error_m is not None and np.isfinite(o.touchdown_error_m)]
            ref_errs = [r.reference_touchdown_error_m for r, _ in landing
                        if r.reference_touchdown_error_m is not None
                        and np.isfinite(r.reference_touchdown_error_m)]
            out[name].update({
                "touchdown_instances": len(landing),
                "touchdown_conservative_fraction": (
                    sum(bool(o.touchdown_conservative) for o in opt) / len(opt) if opt else 1.0),
                "touchdown_gap_median": _quantile(td_gaps, 0.5),
                "touchdown_gap_p95": _quantile(td_gaps, 0.95),
                "touchdown_error_median_m": _quantile(errs, 0.5),
                "touchdown_error_p95_m": _quantile(errs, 0.95),
                "reference_touchdown_error_median_m": _quantile(ref_errs, 0.5),
            })
            cert = [o for o in opt if o.touchdown_certified is not None]
            excess = [o.touchdown_bound_m - o.touchdown_error_m for o in cert
                      if o.touchdown_bound_m is not None and o.touchdown_error_m is not None
                      and np.isfinite(o.touchdown_error_m)]
            out[name].update({
                "touchdown_certified_instances": len(cert),
                "touchdown_certified_conservative_fraction": (
                    sum(bool(o.touchdown_certified_conservative) for o in cert) / len(cert)
                    if cert else None),
                "touchdown_bound_median_m": _quantile(
                    [o.touchdown_bound_m for o in cert if o.touchdown_bound_m is not None], 0.5),
                "touchdown_bound_excess_median_m": _quantile(excess, 0.5),
                "touchdown_bound_excess_p95_m": _quantile(excess, 0.95),
            })
    return out
