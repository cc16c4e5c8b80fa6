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

import itertools
from dataclasses import dataclass

import numpy as np

from ..._validate import FloatArray
from ...goodness import LandingTerm
from ...problem import Problem

__all__ = ["LandingWorstCase", "landing_worst_case", "path_touchdown", "touchdown_points"]

#: Largest number of vertices enumerated (beyond it, vertices are sampled).
VERTEX_CAP = 4096


def path_touchdown(
    c0: FloatArray, c1: FloatArray, c2: FloatArray, term: LandingTerm,
) -> tuple[FloatArray, FloatArray]:
    """Touchdown points and times of paths ``c0 + c1 s + c2 s²`` (leading axes broadcast).

    The first descending crossing of the term's surface (its map if it has one,
    else the local plane at the site) in ``(0, t_max]``; where there is none,
    the closest approach to the site on ``[t_min, t_max]``.
    """
    c0, c1, c2 = (np.asarray(a, dtype=float) for a in (c0, c1, c2))
    shape = np.broadcast_shapes(c0.shape, c1.shape, c2.shape)
    c0, c1, c2 = (np.broadcast_to(a, shape).reshape(-1, shape[-1]) for a in (c0, c1, c2))
    times = np.array([_crossing_time(term, a, b, c) for a, b, c in zip(c0, c1, c2, strict=True)])
    points = c0 + c1 * times[:, None] + c2 * (times * times)[:, None]
    return points.reshape(shape), times.reshape(shape[:-1])


def _crossing_time(term: LandingTerm, c0: FloatArray, c1: FloatArray, c2: FloatArray) -> float:
    if term.surface is not None:
        s = np.linspace(0.0, term.t_max, 241)
        path = c0 + c1 * s[:, None] + c2 * (s * s)[:, None]
        index, frac, _ = term.surface.first_intersection(path[:-1], path[1:])
        if index is not None:
            return float(s[index] + frac * (s[1] - s[0]))
        return _closest(term, c0, c1, c2)
    n = term.normal
    a, b, c = float(n @ c2), float(n @ c1), float(n @ (c0 - term.target))
    roots = np.roots([a, b, c]) if (a, b) != (0.0, 0.0) else np.zeros(0)
    for r in sorted(float(r.real) for r in roots if abs(r.imag) < 1e-12):
        if 0.0 < r <= term.t_max and 2.0 * a * r + b <= 0.0:
            return r
    return _closest(term, c0, c1, c2)


def _closest(term: LandingTerm, c0: FloatArray, c1: FloatArray, c2: FloatArray) -> float:
    """Closest approach to the site on ``[t_min, t_max]`` (roots of a cubic)."""
    d0 = c0 - term.target
    cubic = [2 * float(c2 @ c2), 3 * float(c1 @ c2), float(c1 @ c1) + 2 * float(d0 @ c2),
             float(d0 @ c1)]
    cands = [term.t_min, term.t_max] + [
        float(r.real) for r in np.roots(cubic)
        if abs(r.imag) < 1e-9 and term.t_min < r.real < term.t_max
    ]
    dist = [float(np.sum((c0 + c1 * s + c2 * s * s - term.target) ** 2)) for s in cands]
    return cands[int(np.argmin(dist))]


def touchdown_points(
    problem: Problem, term_index: int, u: FloatArray, Z: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Touchdown points ``(V, d)`` and times ``(V,)`` of the trajectories ``z`` (rows of ``Z``)
    consistent with the observations, under base input ``u``, for landing term ``term_index``."""
    term = problem.goodness.terms[term_index]
    if not isinstance(term, LandingTerm):
        raise TypeError(f"term {term_index} is not a LandingTerm")
    samples = problem.landing_paths[term_index].points(np.asarray(u, dtype=float)[None],
                                                        np.atleast_2d(Z))[0]  # (3, V, d)
    p0, p1, p2 = samples
    c2 = 0.5 * (p2 - 2.0 * p1 + p0)
    c1 = p1 - p0 - c2
    return path_touchdown(p0, c1, c2, term)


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
        What the fixed-time model assigns: the largest distance at ``t_go``.
    exhaustive : bool
        True only when the worst case is proven (a nominal problem).
    """

    error_m: float
    value: float
    z: FloatArray
    nominal_error_m: float
    fixed_time_error_m: float
    exhaustive: bool


def _perturbations(problem: Problem, rng: np.random.Generator) -> FloatArray:
    """Vertices of the box part (all up to the cap, else sampled), and the origin."""
    K = problem.n_uncertain
    if K == 0:
        return np.zeros((1, 0))
    if problem.is_box and 2**K <= VERTEX_CAP:
        Z = np.array(list(itertools.product((-1.0, 1.0), repeat=K)))
    else:
        Z = rng.normal(size=(VERTEX_CAP, K))
        for s in problem.block_slices():
            norm = np.linalg.norm(Z[:, s], axis=1, keepdims=True)
            Z[:, s] = np.sign(Z[:, s]) if s.stop - s.start == 1 else Z[:, s] / norm
    return np.vstack([np.zeros((1, K)), Z])


def landing_worst_case(problem: Problem, u: FloatArray, term_index: int | None = None,
                       seed: int = 0) -> LandingWorstCase:
    """The largest per-trajectory landing error at ``u`` (see the module docstring)."""
    if term_index is None:
        term_index = next(iter(problem.landing_paths))
    term = problem.goodness.terms[term_index]
    assert isinstance(term, LandingTerm)
    Z = _perturbations(problem, np.random.default_rng(seed))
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
