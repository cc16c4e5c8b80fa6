"""Exact inner minimum of the real-valued goodness over the uncertainty set.

For fixed ``u`` the goodness terms are functions of the predicted points
``p(u, z) = c + E z``, ``z`` in a product of unit balls (intervals for boxes):

* a sum of :class:`~robust_myopic.goodness.TargetDistance` terms is concave in
  ``z``, so over a box its minimum is at a vertex: all ``2^K`` vertices are
  enumerated while ``2^K <= vertex_cap`` (exhaustive), else ``vertex_cap``
  random vertices are used (sampled, said so in the result). Over a single
  ball block the minimum of one target term is a trust-region problem solved
  exactly (secular equation); with several blocks, block-coordinate ascent
  (not exhaustive).
* an :class:`~robust_myopic.goodness.ObstacleRepulsion` term is minimised at
  the consistent point closest to its centre — an exact SOCP.

The minimum of the sum is not the sum of the minima, and with repulsion terms
the sum is not concave in ``z`` (the worst perturbation may lie inside an edge
or a face of the box). Over a box whose vertices are all enumerated, a
branch and bound with a certified concave underestimator
(:mod:`.box_inner`) then proves the minimum to a relative tolerance of 1e-9:
the result is exhaustive when that proof closes. Otherwise (ball sets, boxes
beyond the vertex cap) the found value (minimum over vertices and the repulsion
minimisers) is an upper bound of the true worst case and the sum of per-term
minima a certified lower bound; both are reported, and the result is flagged
exhaustive only when they coincide.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..._validate import FloatArray
from ...goodness import LandingTerm, ObstacleRepulsion, TargetDistance
from ...problem import Problem
from .box_inner import DEFAULT_MAX_BOXES, DEFAULT_TOL, BoxMinimum, RepulsionPart, box_minimum
from .socp import min_distance

__all__ = ["InnerMinimizer", "InnerResult", "max_norm_on_ball"]

#: Default cap on the number of enumerated vertices.
DEFAULT_VERTEX_CAP = 4096


def max_norm_on_ball(a: FloatArray, B: FloatArray) -> tuple[float, FloatArray]:
    """``max_{‖z‖<=1} ‖a + B z‖²`` and a maximiser (exact trust-region solution).

    The maximiser lies on the sphere and satisfies ``(μ I - BᵀB) z = Bᵀa``
    with ``μ >= λ_max(BᵀB)``; ``μ`` solves the secular equation (hard case
    handled).
    """
    k = B.shape[1]
    if k == 0:
        return float(a @ a), np.zeros(0)
    M = B.T @ B
    g = B.T @ a
    lam, Q = np.linalg.eigh(M)
    gt = Q.T @ g
    lmax = float(lam[-1])
    scale = max(1.0, lmax, float(np.abs(gt).max()))
    top = lam >= lmax - 1e-12 * scale
    if np.linalg.norm(gt[top]) > 1e-12 * scale:
        # secular equation in x = log(mu - lmax): relative precision however close mu is to lmax
        def secular(x: float) -> float:
            return float(np.sum(gt**2 / (np.exp(x) + lmax - lam) ** 2) - 1.0)

        lo = np.log(max(float(np.linalg.norm(gt[top])), 1e-300)) - 1.0
        hi = np.log(float(np.linalg.norm(g)) + 1.0) + 1.0
        while secular(lo) < 0:
            lo -= 5.0
        while secular(hi) > 0:
            hi += 5.0
        x = brentq(secular, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=500)
        zt = gt / (np.exp(x) + lmax - lam)
    else:
        zt = np.zeros(k)
        rest = ~top
        zt[rest] = gt[rest] / (lmax - lam[rest])
        left = 1.0 - float(zt @ zt)
        zt[np.flatnonzero(top)[0]] = np.sqrt(max(left, 0.0))
    z = Q @ zt
    # the maximiser is on the sphere
    z /= float(np.linalg.norm(z)) if np.linalg.norm(z) > 0 else 1.0
    r = a + B @ z
    return float(r @ r), z


@dataclass(frozen=True)
class InnerResult:
    """Worst case of the real-valued goodness at one ``u``.

    Attributes
    ----------
    value : float
        Smallest goodness found over the candidates (upper bound of the worst case;
        equal to it when ``exhaustive``).
    lower : float
        Certified lower bound (sum of per-term minima).
    exhaustive : bool
        True if ``value`` is the exact worst case.
    z : ndarray
        The perturbation attaining ``value``.
    """

    value: float
    lower: float
    exhaustive: bool
    z: FloatArray


class InnerMinimizer:
    """Inner minimisation ``min_z G(u, z)`` of the real-valued terms of a problem.

    Parameters
    ----------
    problem : Problem
    vertex_cap : int, optional
        Largest number of box vertices enumerated (default 4096).
    seed : int, optional
        Seed of the vertex / boundary sampling when the cap is exceeded.
    tol : float, optional
        Relative tolerance of the branch-and-bound proof over a box (default 1e-9).
    max_boxes : int, optional
        Boxes the branch and bound may examine per input (default 20000; beyond it the
        result is not exhaustive).
    """

    def __init__(
        self, problem: Problem, vertex_cap: int = DEFAULT_VERTEX_CAP, seed: int = 0,
        tol: float = DEFAULT_TOL, max_boxes: int = DEFAULT_MAX_BOXES,
    ) -> None:
        self.problem = problem
        self.tol = float(tol)
        self.max_boxes = int(max_boxes)
        K = problem.n_uncertain
        rng = np.random.default_rng(seed)
        self.slices = problem.block_slices()
        self.vertices_complete = False
        if K == 0:
            Z = np.zeros((1, 0))
            self.vertices_complete = True
        elif problem.is_box:
            if 2**K <= vertex_cap:
                Z = np.array(list(itertools.product((-1.0, 1.0), repeat=K)))
                self.vertices_complete = True
            else:
                Z = rng.choice([-1.0, 1.0], size=(vertex_cap, K))
        else:
            Z = self._ball_samples(rng, max(64, min(vertex_cap, 512)))
        self.candidates = Z
        self.concave_only = all(
            isinstance(t, (TargetDistance, LandingTerm)) for t in problem.goodness.terms
        )

    def _ball_samples(self, rng: np.random.Generator, count: int) -> FloatArray:
        K = self.problem.n_uncertain
        Z = np.zeros((count, K))
        for s in self.slices:
            size = s.stop - s.start
            raw = rng.normal(size=(count, size))
            axes = np.vstack([np.eye(size), -np.eye(size)])
            raw[: min(count, 2 * size)] = axes[: min(count, 2 * size)]
            Z[:, s] = raw / np.linalg.norm(raw, axis=1, keepdims=True)
        return Z

    def values(self, U: FloatArray, Z: FloatArray) -> FloatArray:
        """Real-valued goodness at every ``(u, z)``: shape ``(N, V)``."""
        pts = self.problem.term_points.points(U, Z)  # (N, T, V, d)
        return self.problem.goodness.value(np.swapaxes(pts, 1, 2))

    def upper(self, U: FloatArray, chunk: int = 2_000_000) -> FloatArray:
        """``min`` over the candidate set of ``z`` for each ``u`` (upper bound), shape ``(N,)``."""
        N = U.shape[0]
        V = self.candidates.shape[0]
        T = self.problem.term_points.n_points
        step = max(1, chunk // max(1, V * T))
        out = np.empty(N)
        for start in range(0, N, step):
            out[start : start + step] = self.values(U[start : start + step], self.candidates).min(
                axis=1
            )
        return out

    def exact(self, u: FloatArray, cutoff: float = -np.inf) -> InnerResult:
        """Worst case at ``u`` with its certified lower bound.

        ``cutoff``: the caller only needs the worst case if it exceeds ``cutoff``; the
        search may stop (not exhaustive) once a perturbation with value ``<= cutoff`` is found.
        """
        problem = self.problem
        terms = problem.goodness.terms
        c = problem.term_points.center(u[None])[0]  # (T, d)
        E = problem.term_points.generators(u[None])[0]  # (T, d, K)
        cands = [self.candidates]
        lower = 0.0
        term_exact = True
        for t, term in enumerate(terms):
            if isinstance(term, (TargetDistance, LandingTerm)):
                lo, z_t, exact = self._target_min(c[t] - term.target, E[t], term.weight)
                lower += lo
                term_exact &= exact
                cands.append(z_t[None])
            elif isinstance(term, ObstacleRepulsion):
                if problem.is_nominal:
                    lower += float(term.value(c[t]))
                    continue
                dist, z_r, ok = min_distance(c[t], E[t], term.center, problem.blocks)
                if ok:
                    cands.append(z_r[None])
                    lower += -np.inf if dist <= 0 else -term.tau / max(dist, 0.0) ** 2
                else:
                    lower = -np.inf
                term_exact = False
        if not problem.is_box and problem.n_uncertain and len(terms) > 1:
            cands.append(self._coordinate_ascent(u, c, E)[None])
        Z = np.vstack(cands)
        vals = self.values(u[None], Z)[0]
        i = int(np.argmin(vals))
        value = float(vals[i])
        tol = 1e-9 * (1.0 + abs(value))
        exhaustive = (
            (self.concave_only and problem.is_box and self.vertices_complete)
            or (len(terms) == 1 and term_exact)
            or (np.isfinite(lower) and value - lower <= tol)
            or problem.is_nominal
            or value == -np.inf
        )
        if not exhaustive and problem.is_box and self.vertices_complete and value > cutoff:
            found = self._box_bnb(c, E, Z, cutoff)
            if found.value < value:
                value, i_z = found.value, found.z
            else:
                i_z = Z[i]
            lower = max(min(lower, value), min(found.lower, value))
            exhaustive = found.proved
            return InnerResult(value=value, lower=value if exhaustive else lower,
                               exhaustive=bool(exhaustive), z=i_z)
        lower = value if exhaustive else min(lower, value)
        return InnerResult(value=value, lower=lower, exhaustive=bool(exhaustive), z=Z[i])

    def _box_bnb(self, c: FloatArray, E: FloatArray, start: FloatArray,
                 cutoff: float) -> BoxMinimum:
        """Branch and bound of the whole real-valued goodness over the box (:mod:`.box_inner`)."""
        K = self.problem.n_uncertain
        b_parts: list[FloatArray] = [np.zeros(0)]
        a_parts: list[FloatArray] = [np.zeros((0, K))]
        reps: list[RepulsionPart] = []
        for t, term in enumerate(self.problem.goodness.terms):
            if isinstance(term, (TargetDistance, LandingTerm)):
                w = np.sqrt(term.weight)
                b_parts.append(w * (c[t] - term.target))
                a_parts.append(w * E[t])
            elif isinstance(term, ObstacleRepulsion) and term.tau > 0:
                reps.append(RepulsionPart(c[t] - term.center, E[t], float(term.tau)))
        return box_minimum(np.concatenate(b_parts), np.vstack(a_parts), reps, start=start,
                           tol=self.tol, max_boxes=self.max_boxes, cutoff=cutoff)

    def _target_min(
        self, a: FloatArray, E: FloatArray, weight: float
    ) -> tuple[float, FloatArray, bool]:
        """Minimum of ``-w ‖a + E z‖²``: (certified lower bound, maximiser of ‖·‖, exact?)."""
        if E.shape[1] == 0:
            return -weight * float(a @ a), np.zeros(0), True
        if self.problem.is_box:
            r = a[None, :] + self.candidates @ E.T
            sq = np.einsum("vd,vd->v", r, r)
            i = int(np.argmax(sq))
            if self.vertices_complete:
                return -weight * float(sq[i]), self.candidates[i], True
            bound = float(np.linalg.norm(a) + np.linalg.norm(E, axis=0).sum())
            return -weight * bound**2, self.candidates[i], False
        if len(self.slices) == 1:
            val, z = max_norm_on_ball(a, E)
            return -weight * val, z, True
        z = self._block_ascent(a, E)
        bound = float(np.linalg.norm(a) + sum(np.linalg.norm(E[:, s], 2) for s in self.slices))
        return -weight * bound**2, z, False

    def _block_ascent(self, a: FloatArray, E: FloatArray, sweeps: int = 20) -> FloatArray:
        """Block-coordinate ascent on ``‖a + E z‖²`` over the ball product."""
        z = np.zeros(E.shape[1])
        for _ in range(sweeps):
            old = z.copy()
            for s in self.slices:
                rest = a + E @ z - E[:, s] @ z[s]
                _, z[s] = max_norm_on_ball(rest, E[:, s])
            if np.allclose(z, old, atol=1e-12):
                break
        return z

    def _coordinate_ascent(self, u: FloatArray, c: FloatArray, E: FloatArray) -> FloatArray:
        """Block ascent on the summed target terms (heuristic candidate for ball sets)."""
        terms = self.problem.goodness.terms
        a_parts = []
        e_parts = []
        for t, term in enumerate(terms):
            if isinstance(term, (TargetDistance, LandingTerm)):
                w = np.sqrt(term.weight)
                a_parts.append(w * (c[t] - term.target))
                e_parts.append(w * E[t])
        if not a_parts:
            return np.zeros(self.problem.n_uncertain)
        return self._block_ascent(np.concatenate(a_parts), np.vstack(e_parts))
