"""Certified minimum over a box of target terms plus true-distance repulsion (branch and bound).

At a fixed input the goodness is a function of the perturbation ``z`` in the box
``[-1, 1]^K``::

    G(z) = -‖b + A z‖² - Σ_r τ_r / ‖q_r + E_r z‖²

(the target terms stacked with ``√w`` folded in; ``q_r`` the predicted point minus the
repulsion centre). The first part is concave, but ``-τ/ρ²`` is not (its curvature is
positive across the direction to the centre), so the minimum need not be at a vertex
(``formulations/sampling.md``, "Exact inner minimum").

Lower bound on a sub-box ``Q`` with centre ``z0`` and half-widths ``r``: with
``ρ_Q = ‖q + E z0‖ - Σ_j ‖E_j‖ r_j`` (a lower bound of the distance over ``Q``) the
Hessian of ``-τ/‖q + E z‖²`` in ``z`` is ``Eᵀ H E`` with ``H ⪰ -6τ/ρ⁴ I`` (eigenvalues
``2τ/ρ⁴`` across and ``-6τ/ρ⁴`` along ``q + E z``), so by Taylor's theorem::

    -τ/‖q + E z‖² >= g(z0) + ∇g(z0)·(z - z0) - (3τ/ρ_Q⁴) ‖E (z - z0)‖²

on ``Q``. The sum of this and the target part is concave, so its minimum over ``Q`` is at
one of the ``2^K`` vertices of ``Q`` — a certified lower bound whose error is second order
in the size of ``Q``. Boxes are split (widest weighted edge) best-first until the smallest
lower bound is within ``tol`` of the best value found (evaluated at feasible points, then
polished by L-BFGS-B): the returned value is the minimum to within ``tol``, with the
bracket to prove it.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear, minimize

from ..._validate import FloatArray

__all__ = ["BoxMinimum", "RepulsionPart", "box_minimum"]

#: Default relative tolerance of the bracket: ``value - lower <= tol · (1 + |value|)``.
DEFAULT_TOL = 1e-9
#: A consistent point closer than this (relative to the data's scale) to a repulsion centre
#: counts as reaching it: the worst case is ``-inf``.
CENTRE_TOL = 1e-9
#: Default cap on the number of boxes examined.
DEFAULT_MAX_BOXES = 20_000


@dataclass(frozen=True)
class RepulsionPart:
    """One repulsion term at fixed ``u``: ``-tau / ‖q + E z‖²``."""

    q: FloatArray
    E: FloatArray
    tau: float


@dataclass(frozen=True)
class BoxMinimum:
    """Result of :func:`box_minimum`.

    Attributes
    ----------
    value : float
        ``G`` at ``z`` (an upper bound of the minimum; within ``tol`` of it when ``proved``).
    lower : float
        Certified lower bound of the minimum over the box.
    z : ndarray
        The best perturbation found.
    proved : bool
        ``value - lower <= tol · (1 + |value|)``.
    boxes : int
        Boxes examined.
    """

    value: float
    lower: float
    z: FloatArray
    proved: bool
    boxes: int


class _Goodness:
    """``G`` and its concave underestimators for one input."""

    def __init__(self, b: FloatArray, A: FloatArray, reps: list[RepulsionPart]) -> None:
        self.b, self.A, self.reps = b, A, reps
        self.col = [np.linalg.norm(r.E, axis=0) for r in reps]

    def value(self, Z: FloatArray) -> FloatArray:
        r = self.b[None, :] + Z @ self.A.T
        out = -np.einsum("vi,vi->v", r, r)
        for rep in self.reps:
            d = rep.q[None, :] + Z @ rep.E.T
            sq = np.einsum("vi,vi->v", d, d)
            with np.errstate(divide="ignore"):
                out = out - np.where(sq > 0, rep.tau / np.where(sq > 0, sq, 1.0), np.inf)
        return out

    def gradient(self, z: FloatArray) -> FloatArray:
        r = self.b + self.A @ z
        g = -2.0 * self.A.T @ r
        for rep in self.reps:
            d = rep.q + rep.E @ z
            sq = float(d @ d)
            g = g + 2.0 * rep.tau * (rep.E.T @ d) / sq**2
        return g

    def lower(self, lo: FloatArray, hi: FloatArray, P: FloatArray,
              near: FloatArray) -> tuple[float, FloatArray]:
        """Certified lower bound of ``G`` on a polytope inside ``[lo, hi]`` and the vertex
        attaining it.

        ``P``: the polytope's vertices (rows; the box's own, or its part inside the
        zonotope): the underestimator is concave, so its minimum is at one. The repulsion terms are
        expanded at the point of the box nearest ``near`` (the incumbent minimiser): the
        bound is exact there, so a box holding a strict local minimum at a vertex closes
        once it is small compared with the gradient, not with the tolerance.
        """
        z0 = np.clip(near, lo, hi)
        centre = 0.5 * (lo + hi)
        half = 0.5 * (hi - lo)
        r = self.b[None, :] + P @ self.A.T
        L = -np.einsum("vi,vi->v", r, r)
        separate = float(L.min())  # zero-order bound: each part's own minimum
        D = P - z0[None, :]
        for rep, col in zip(self.reps, self.col, strict=True):
            rho = _distance_floor(rep, centre, half, col)
            if rho <= 0.0:
                return -np.inf, P[0]
            separate -= rep.tau / rho**2
            d0 = rep.q + rep.E @ z0
            sq0 = float(d0 @ d0)
            if sq0 <= 0.0:
                return -np.inf, P[0]
            grad = 2.0 * rep.tau * (rep.E.T @ d0) / sq0**2
            ED = D @ rep.E.T
            L = L - rep.tau / sq0 + D @ grad - (3.0 * rep.tau / rho**4) * np.einsum(
                "vi,vi->v", ED, ED)
        i = int(np.argmin(L))
        # rounding of the sums above: a relative margin keeps the bound certified
        scale = float(np.abs(L).max()) if L.size else 0.0
        return max(float(L[i]), separate) - 1e-13 * (1.0 + scale + abs(separate)), P[i]


def _distance_floor(rep: RepulsionPart, centre: FloatArray, half: FloatArray,
                    col: FloatArray | None = None) -> float:
    """A lower bound of ``‖q + E z‖`` on the box ``centre ± half``: the larger of the triangle
    bound and the tangent bound of the convex ``‖·‖²`` at the centre."""
    col = np.linalg.norm(rep.E, axis=0) if col is None else col
    dc = rep.q + rep.E @ centre
    return max(float(np.linalg.norm(dc)) - float(col @ half),
               float(np.sqrt(max(0.0, float(dc @ dc) - 2.0 * float(
                   np.abs(rep.E.T @ dc) @ half)))))


def _polish(g: _Goodness, z: FloatArray) -> tuple[float, FloatArray]:
    K = z.size
    res = minimize(lambda x: float(g.value(x[None])[0]), z, jac=g.gradient, method="L-BFGS-B",
                   bounds=[(-1.0, 1.0)] * K, options={"maxiter": 50, "ftol": 1e-13,
                                                     "gtol": 1e-10})
    x = np.clip(np.asarray(res.x, dtype=float), -1.0, 1.0)
    return float(g.value(x[None])[0]), x


class _Zonotope:
    """The image ``{R z : z ∈ [-1, 1]^K}`` of the box (generators: the columns of ``R``).

    Its facets: the normals orthogonal to ``r - 1`` generators, with support
    ``h(a) = Σ_j |a·g_j|`` — an exact H-representation (redundant rows included).
    """

    def __init__(self, R: FloatArray) -> None:
        r, K = R.shape
        self.R = R
        self.box = np.abs(R).sum(axis=1)
        if r == 1:
            normals = np.ones((1, 1))
        else:
            subsets = np.array(list(itertools.combinations(range(K), r - 1)))
            Gs = np.transpose(R[:, subsets], (1, 2, 0))  # (S, r-1, r)
            _, sv, Vt = np.linalg.svd(Gs, full_matrices=True)
            keep = sv[:, -1] > 1e-12 * max(1.0, float(np.abs(R).max()))  # independent subsets
            normals = Vt[keep, -1, :]
        self.normals = np.vstack([normals, np.eye(r)])
        self.h = np.abs(self.normals @ R).sum(axis=1)

    def contains(self, W: FloatArray) -> np.ndarray:
        """Which rows of ``W`` lie in the zonotope (to rounding)."""
        return np.asarray(np.all(np.abs(W @ self.normals.T) <= self.h * (1 + 1e-12) + 1e-14,
                                 axis=1))

    def misses(self, lo: FloatArray, hi: FloatArray) -> bool:
        """True if the box ``[lo, hi]`` certainly does not meet the zonotope."""
        c, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        mid = self.normals @ c
        spread = np.abs(self.normals) @ half
        return bool(np.any(mid - spread > self.h * (1 + 1e-12) + 1e-14)
                    or np.any(mid + spread < -self.h * (1 + 1e-12) - 1e-14))

    def clip(self, P: FloatArray) -> FloatArray:
        """The vertices of the part of the rectangle ``P`` (its four corners, any order)
        inside a plane zonotope (Sutherland-Hodgman clipping by each facet)."""
        if bool(np.all(self.contains(P))):
            return P
        c = P.mean(axis=0)
        poly = P[np.argsort(np.arctan2(P[:, 1] - c[1], P[:, 0] - c[0]))]
        for a, h in zip(np.vstack([self.normals, -self.normals]),
                        np.concatenate([self.h, self.h]), strict=True):
            if poly.shape[0] == 0:
                break
            s = poly @ a - h
            if np.all(s <= 0):
                continue
            out = []
            for k in range(poly.shape[0]):
                p, q = poly[k], poly[(k + 1) % poly.shape[0]]
                sp, sq = s[k], s[(k + 1) % poly.shape[0]]
                if sp <= 0:
                    out.append(p)
                if (sp < 0 < sq) or (sq < 0 < sp):
                    out.append(p + (sp / (sp - sq)) * (q - p))
            poly = np.array(out) if out else np.zeros((0, 2))
        return poly

    def preimage(self, w: FloatArray) -> FloatArray | None:
        """A ``z`` in the box with ``R z = w`` (linear program), or None."""
        from scipy.optimize import linprog

        K = self.R.shape[1]
        res = linprog(np.zeros(K), A_eq=self.R, b_eq=w, bounds=[(-1.0, 1.0)] * K,
                      method="highs")
        return None if res.x is None else np.clip(np.asarray(res.x, dtype=float), -1.0, 1.0)


@dataclass
class _Search:
    """State of one branch and bound: the incumbent and the cells left."""

    best: float
    point: FloatArray
    tol: float
    cutoff: float

    def done(self, lower: float) -> bool:
        return self.best - lower <= self.tol * (1.0 + abs(self.best))


def _branch(
    g: _Goodness, lo0: FloatArray, hi0: FloatArray, state: _Search, weight: FloatArray,
    max_boxes: int, zon: _Zonotope | None = None, polish: bool = False,
) -> tuple[float, int]:
    """Best-first branch and bound over cells of ``[lo0, hi0]``: (certified lower bound, cells).

    With ``zon``, the cells live in the zonotope's space: a cell that misses it is
    dropped and only points inside it may become the incumbent.
    """
    dim = lo0.size
    V = np.array(list(itertools.product((0.0, 1.0), repeat=dim))) if dim else np.zeros((1, 0))
    low, _ = g.lower(lo0, hi0, lo0[None, :] + V * (hi0 - lo0)[None, :], state.point)
    heap: list[tuple[float, int, FloatArray, FloatArray]] = [(low, 0, lo0, hi0)]
    counter = boxes = 1
    polishes = 0
    while heap:
        low, _, lo, hi = heap[0]
        if state.done(low) or boxes >= max_boxes or state.best <= state.cutoff:
            break
        heapq.heappop(heap)
        j = int(np.argmax((hi - lo) * weight))
        mid = 0.5 * (lo[j] + hi[j])
        for a, c in ((lo[j], mid), (mid, hi[j])):
            clo, chi = lo.copy(), hi.copy()
            clo[j], chi[j] = a, c
            boxes += 1
            if zon is not None and zon.misses(clo, chi):
                continue
            P = clo[None, :] + V * (chi - clo)[None, :]
            if zon is not None and dim == 2:
                P = zon.clip(P)
                if P.shape[0] == 0:
                    continue
            cl, cz = g.lower(clo, chi, P, state.point)
            pts = np.vstack([cz, 0.5 * (clo + chi)])
            if zon is not None:
                pts = pts[zon.contains(pts)]
            if pts.shape[0]:
                pv = g.value(pts)
                k = int(np.argmin(pv))
                if pv[k] < state.best:
                    state.best, state.point = float(pv[k]), pts[k].copy()
                    if polish and polishes < 3:
                        polishes += 1
                        v, x = _polish(g, state.point)
                        if v < state.best:
                            state.best, state.point = v, x
            if not state.done(cl):
                heapq.heappush(heap, (cl, counter, clo, chi))
                counter += 1
    lower = heap[0][0] if heap else state.best
    return min(lower, state.best), boxes


#: The search runs in the image space when the rank of the stacked generators is at most 2
#: (cells clipped to the zonotope exactly), or 3 with at least this many scalars (cells of
#: the box overlap more in image than they gain from exact feasibility: measured).
IMAGE_RANK3_MIN_K = 8


def box_minimum(
    b: FloatArray, A: FloatArray, reps: list[RepulsionPart], start: FloatArray | None = None,
    tol: float = DEFAULT_TOL, max_boxes: int = DEFAULT_MAX_BOXES, cutoff: float = -np.inf,
) -> BoxMinimum:
    """Certified ``min_{z ∈ [-1,1]^K} -‖b + A z‖² - Σ_r τ_r/‖q_r + E_r z‖²`` (see module doc).

    ``G`` depends on ``z`` only through ``M z`` (``M``: the generators stacked); when the
    rank ``r`` of ``M`` is small (2, the usual case in the plane: every term sees the same
    point; or 3 with many scalars, see :data:`IMAGE_RANK3_MIN_K`) the search runs over the
    zonotope ``M·box`` in ``R^r`` instead of the ``K``-dimensional box, whose cells would
    overlap in image.

    Parameters
    ----------
    b, A : ndarray
        Stacked target part (``√w`` folded in), shapes ``(n,)`` and ``(n, K)``.
    reps : list of RepulsionPart
        The repulsion terms.
    start : ndarray, optional
        Candidate perturbations ``(S, K)`` evaluated first (e.g. the box vertices).
    tol : float
        Relative tolerance of the proof.
    max_boxes : int
        Cap on the boxes examined; beyond it ``proved`` is False.
    cutoff : float
        Stop as soon as a value ``<= cutoff`` is found (the caller only needs to know the
        minimum does not exceed it; ``proved`` is then False unless the proof also closed).
    """
    K = A.shape[1]
    g = _Goodness(b, A, reps)
    V = np.array(list(itertools.product((0.0, 1.0), repeat=K))) if K else np.zeros((1, 0))
    cands = [V * 2.0 - 1.0, np.zeros((1, K))]
    if start is not None and start.size:
        cands.append(np.clip(start, -1.0, 1.0))
    Z = np.vstack(cands)
    vals = g.value(Z)
    i0 = int(np.argmin(vals))
    best, best_z = float(vals[i0]), Z[i0].copy()
    if not np.isfinite(best):
        return BoxMinimum(best, best, best_z, True, 0)
    if best <= cutoff:
        return BoxMinimum(best, -np.inf, best_z, False, 0)
    for rep in reps:  # a consistent point at a repulsion centre: the worst case is -inf
        if _distance_floor(rep, np.zeros(K), np.ones(K)) > 0.0:
            continue  # certified away from the centre on the whole box
        near = np.asarray(lsq_linear(rep.E, -rep.q, bounds=(-1.0, 1.0), tol=1e-14).x)
        scale = 1.0 + float(np.linalg.norm(rep.q)) + float(np.abs(rep.E).sum())
        if float(np.linalg.norm(rep.q + rep.E @ near)) <= CENTRE_TOL * scale:
            return BoxMinimum(-np.inf, -np.inf, near, True, 0)
    v, x = _polish(g, best_z)  # local polish of the best candidate
    if v < best:
        best, best_z = v, x
    M = np.vstack([A] + [r.E for r in reps])
    _, sv, Vt = np.linalg.svd(M, full_matrices=False)
    rank = int(np.sum(sv > 1e-12 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
    if rank < K and (0 < rank <= 2 or (rank == 3 and K >= IMAGE_RANK3_MIN_K)):
        R = Vt[:rank]
        zon = _Zonotope(R)
        gw = _Goodness(b, A @ R.T, [RepulsionPart(r.q, r.E @ R.T, r.tau) for r in reps])
        state = _Search(best, R @ best_z, tol, cutoff)
        weight = np.linalg.norm(M @ R.T, axis=0)
        lower, boxes = _branch(gw, -zon.box, zon.box, state, np.where(weight > 0, weight, 1.0),
                               max_boxes, zon=zon)
        # the image of z differs from M z by the dropped singular values (rounding level)
        lower -= 1e-12 * (1.0 + abs(lower))
        if state.best < best:  # the incumbent is an image point: its perturbation by LP
            z = zon.preimage(state.point)
            if z is not None:
                best_z, best = z, float(g.value(z[None])[0])
        proved = best - lower <= tol * (1.0 + abs(best))
        return BoxMinimum(best, min(lower, best), best_z, bool(proved), boxes)
    state = _Search(best, best_z, tol, cutoff)
    # the bound is exact in the target part: split where the repulsion terms vary
    weight = sum((np.linalg.norm(r.E, axis=0) for r in reps), np.zeros(K))
    lower, boxes = _branch(g, -np.ones(K), np.ones(K), state, np.where(weight > 0, weight, 1.0),
                           max_boxes, polish=True)
    return BoxMinimum(state.best, lower, state.point, state.done(lower), boxes)
