"""Where each consistent trajectory touches down: the landing error per trajectory.

The landing term (:class:`~robust_myopic.goodness.LandingTerm`) is evaluated at
one time ``t_go`` resolved on the reference input's nominal path; the worst
case over the uncertainty set is then the error *at that time*. The paper's G
is taken over every consistent trajectory, each with its own path and its own
touchdown. Under a constant base input the predicted path of a consistent
trajectory is quadratic in the look-ahead time ``s``,

    p(s; u, z) = c0 + c1 s + c2 s²,

with ``c0, c1, c2`` affine in ``z`` from its samples at ``s = 0, 1, 2``
(:attr:`~robust_myopic.problem.Problem.landing_paths`). Its touchdown is the
first descending crossing of the local surface plane ``n·(p - r_f) = 0`` in
``(0, t_max]`` — a root of a quadratic, in closed form — or, with the term's map
surface, the first crossing of that surface (a segment query on the sampled
path). A trajectory that does not cross is scored at its closest approach on
``[t_min, t_max]``, as the term does.

What is exact: the touchdown of each given perturbation. What is not: the worst
case over the set, which :func:`landing_worst_case` takes over the set's
vertices (all of them up to a cap) and the nominal point; the touchdown point is
not affine in ``z``, so the true worst case may lie elsewhere, and the value
returned is an *upper* bound of the true worst-case goodness (an optimistic
landing error) — it says so (``exhaustive=False``) unless the problem is
nominal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..._validate import FloatArray
from ...errors import InvalidParameterError
from ...goodness import LandingTerm
from ...problem import Problem
from .inner import DEFAULT_VERTEX_CAP, InnerMinimizer

__all__ = ["LandingWorstCase", "landing_worst_case", "path_touchdown", "touchdown_points"]

#: Largest number of vertices enumerated (beyond it, vertices are sampled): the inner solver's.
VERTEX_CAP = DEFAULT_VERTEX_CAP


def _touchdown(
    p0: FloatArray, p1: FloatArray, p2: FloatArray, term: LandingTerm
) -> tuple[FloatArray, FloatArray]:
    """Touchdown points and times of the quadratic paths through samples at ``s = 0, 1, 2``
    (rows), by :meth:`LandingTerm.touchdown_time`."""
    times = np.array([term.touchdown_time(a, b, c) for a, b, c in zip(p0, p1, p2, strict=True)])
    c2 = 0.5 * (p2 - 2.0 * p1 + p0)
    c1 = p1 - p0 - c2
    s = times[:, None]
    return p0 + c1 * s + c2 * s * s, times


def path_touchdown(
    c0: ArrayLike, c1: ArrayLike, c2: ArrayLike, term: LandingTerm,
) -> tuple[FloatArray, FloatArray]:
    """Touchdown points and times of paths ``c0 + c1 s + c2 s²`` (leading axes broadcast)."""
    a, b, c = (np.asarray(v, dtype=float) for v in (c0, c1, c2))
    shape = np.broadcast_shapes(a.shape, b.shape, c.shape)
    a, b, c = (np.broadcast_to(v, shape).reshape(-1, shape[-1]) for v in (a, b, c))
    points, times = _touchdown(a, a + b + c, a + 2.0 * b + 4.0 * c, term)
    return points.reshape(shape), times.reshape(shape[:-1])


def touchdown_points(
    problem: Problem, term_index: int, u: FloatArray, Z: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Touchdown points ``(V, d)`` and times ``(V,)`` of the trajectories ``z`` (rows of ``Z``)
    consistent with the observations, under base input ``u``, for landing term ``term_index``."""
    term = problem.goodness.terms[term_index]
    if not isinstance(term, LandingTerm):
        raise InvalidParameterError(f"term_index {term_index} is not a LandingTerm; give the "
                                    f"index of one of {sorted(problem.landing_paths)}")
    p0, p1, p2 = problem.landing_paths[term_index].points(np.asarray(u, dtype=float)[None],
                                                           np.atleast_2d(Z))[0]  # (3, V, d)
    return _touchdown(p0, p1, p2, term)


@dataclass(frozen=True)
class LandingWorstCase:
    """The per-trajectory landing error at one input.

    Attributes
    ----------
    error_m : float
        Largest touchdown distance from the site over the perturbations tried.
    value : float
        The landing term's worst value ``-w error²`` over them.
    z : ndarray
        The perturbation giving it.
    nominal_error_m : float
        Touchdown distance of the nominal trajectory (``z = 0``).
    fixed_time_error_m : float
        What the fixed-time model assigns: the largest distance at ``t_go``, in the term's
        frame (the oblique one of ``LandingTerm.axis`` when it has an axis: the problem's term
        points).
    exhaustive : bool
        True only when the worst case is proven (a nominal problem).
    """

    error_m: float
    value: float
    z: FloatArray
    nominal_error_m: float
    fixed_time_error_m: float
    exhaustive: bool


def landing_worst_case(problem: Problem, u: FloatArray, term_index: int | None = None,
                       seed: int = 0) -> LandingWorstCase:
    """The largest per-trajectory landing error at ``u`` (see the module docstring)."""
    if term_index is None:
        term_index = next(iter(problem.landing_paths))
    term = problem.goodness.terms[term_index]
    assert isinstance(term, LandingTerm)
    inner = InnerMinimizer(problem, vertex_cap=VERTEX_CAP, seed=seed)
    Z = np.vstack([np.zeros((1, problem.n_uncertain)), inner.candidates])
    points, _ = touchdown_points(problem, term_index, u, Z)
    errors = np.linalg.norm(points - term.target, axis=1)
    worst = int(np.argmax(errors))
    fixed = problem.term_points.points(np.asarray(u, dtype=float)[None], Z)[0, term_index]
    fixed_errors = np.linalg.norm(fixed - term.target, axis=1)
    return LandingWorstCase(
        error_m=float(errors[worst]), value=float(-term.weight * errors[worst] ** 2),
        z=Z[worst], nominal_error_m=float(errors[0]),
        fixed_time_error_m=float(fixed_errors.max()), exhaustive=problem.n_uncertain == 0,
    )


