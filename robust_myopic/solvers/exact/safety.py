"""Exact robust hard-constraint test: can any consistent trajectory come within ρ of B?

For a check point ``p(u, z) = c(u) + E(u) z`` and a convex obstacle piece
``O = ∩ balls ∩ half-spaces``, the candidate ``u`` is unsafe iff the affine image
``S = {p(u, z) : z ∈ Z}`` comes within the check radius ρ (margin plus tube) of
``O`` — a true Minkowski inflation. That is decided exactly by the small
convex program (an SOCP)::

    s* = min s  s.t.  ‖c + E z - q‖ <= ρ + s,   q ∈ O,   z ∈ Z,

i.e. ``s* = dist(S, O) - ρ``; unsafe iff ``s* <= 0``. Because it is solved with
Clarabel per (candidate, point, piece), certified shortcuts come first,
vectorised over all candidates (:func:`constituent_slacks`):

* **safe certificates** — separating half-spaces: for a ball constituent the
  direction ``a`` from its centre to the nominal point,
  ``a·(c - o) - h_Z(E^T a) > R + ρ`` (``h_Z`` the support function of ``Z``); for
  a half-space constituent ``n·c + h_Z(E^T n) < b - ρ``; and the distance
  bound ``sd_O(c) - Σ_blocks ‖E_block‖_F > ρ`` (the signed distance is
  1-Lipschitz). Any one proves the piece is never approached within ρ;
* **unsafe certificate** — the nominal point ``c`` (``z = 0``), or the image
  point deepest along a constituent's normal, is within ρ of the piece.

Only candidates no certificate decides go to the SOCP. With ``K = 0``
(nominal) the distance bound is exact, so the certificates always decide.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from ..._validate import FloatArray
from ...obstacles import ConvexObstacle
from ...problem import Problem

__all__ = [
    "AMBIGUOUS",
    "SAFE",
    "UNSAFE",
    "SafetyScreen",
    "closest_points",
    "constituent_slacks",
    "exact_clearance",
    "exact_piece_clearance",
    "min_distance",
    "robust_halfspaces",
    "screen",
    "socp_clearance",
    "support",
    "support_frobenius",
]

SAFE = 1
UNSAFE = -1
AMBIGUOUS = 0

#: An SOCP optimum ``s*`` at or below this counts as a collision (solver tolerance).
UNSAFE_TOL = 1e-7


def support(w: FloatArray, slices: list[slice]) -> FloatArray:
    """Support function of the unit-ball product at ``w`` (last axis = z)."""
    if not slices:
        return np.zeros(w.shape[:-1])
    return np.sum(np.stack([np.linalg.norm(w[..., s], axis=-1) for s in slices]), axis=0)


def _worst_direction(w: FloatArray, slices: list[slice]) -> FloatArray:
    """``argmax_z w·z`` over the unit-ball product (last axis = z)."""
    z = np.zeros_like(w)
    for s in slices:
        norm = np.linalg.norm(w[..., s], axis=-1, keepdims=True)
        z[..., s] = np.where(norm > 0, w[..., s] / np.where(norm > 0, norm, 1.0), 0.0)
    return z


@dataclass(frozen=True, eq=False)
class SafetyScreen:
    """Result of the vectorised screen of N candidates.

    Attributes
    ----------
    status : ndarray of int, shape (N,)
        :data:`SAFE`, :data:`UNSAFE` or :data:`AMBIGUOUS`.
    pending : ndarray of bool, shape (N, P, Q)
        (point, piece) pairs that still need the exact SOCP.
    slack : ndarray, shape (N,)
        Worst robust separating-half-space slack over points and pieces (a
        lower bound of the robust clearance where positive; used to rank
        fallbacks).
    pair_slack : ndarray, shape (N, P, Q)
        That slack per (point, piece).
    constituent : ndarray of int, shape (N, P, Q)
        Index of the constituent (balls first, then half-spaces) giving it.
    """

    status: FloatArray
    pending: FloatArray
    slack: FloatArray
    pair_slack: FloatArray
    constituent: FloatArray


def constituent_slacks(
    problem: Problem, U: FloatArray
) -> tuple[FloatArray, list[list[FloatArray]]]:
    """Certified robust slacks of every (point, piece), and the deepest points.

    Returns
    -------
    slack : ndarray, shape (N, P, Q, C)
        Column ``j < len(balls)``: ``a·(c - o) - h_Z(E^T a) - (R + ρ)`` for ball
        ``j`` with ``a`` the unit direction from its centre to the nominal
        point; then for each half-space ``(b - ρ) - (n·c + h_Z(E^T n))``; last
        column ``sd(c) - Σ_blocks ‖E_block‖_F - ρ``. A positive entry proves
        the point never comes within ρ of the piece. Padded with ``-inf``.
    deepest : list (per piece) of lists of ndarray (N, P, d)
        The nominal point and, per constituent, the image point deepest
        along its normal (candidates for the unsafe certificate).
    """
    obstacle = problem.goodness.obstacle
    pts = problem.check_points
    assert obstacle is not None
    slices = problem.block_slices()
    c = pts.center(U)  # (N, P, d)
    E = pts.generators(U)  # (N, P, d, K)
    rho = problem.check_radius[None, :]  # (1, P)
    pieces = obstacle.pieces
    width = max(len(p.balls) + len(p.halfspaces) for p in pieces) + 1
    slack = np.full((U.shape[0], pts.n_points, len(pieces), width), -np.inf)
    spread = support_frobenius(E, slices)  # (N, P): bound on max_z ‖E z‖
    deepest: list[list[FloatArray]] = []
    for q, piece in enumerate(pieces):
        points = [c]
        index = 0
        for center, radius in piece.balls:
            rel = c - center
            norm = np.linalg.norm(rel, axis=-1, keepdims=True)
            a = np.where(norm > 0, rel / np.where(norm > 0, norm, 1.0), 0.0)
            a[..., 0] = np.where(norm[..., 0] > 0, a[..., 0], 1.0)
            w = np.einsum("npdk,npd->npk", E, a)
            slack[:, :, q, index] = (
                np.einsum("npd,npd->np", a, rel) - support(w, slices) - (radius + rho)
            )
            points.append(c - np.einsum("npdk,npk->npd", E, _worst_direction(w, slices)))
            index += 1
        for normal, offset in piece.halfspaces:
            w = np.einsum("npdk,d->npk", E, normal)
            slack[:, :, q, index] = (offset - rho) - (c @ normal + support(w, slices))
            points.append(c + np.einsum("npdk,npk->npd", E, _worst_direction(w, slices)))
            index += 1
        slack[:, :, q, width - 1] = piece.signed_distance(c) - spread - rho
        deepest.append(points)
    return slack, deepest


def _lmo(c: FloatArray, E: FloatArray, g: FloatArray, slices: list[slice]) -> FloatArray:
    """``argmin_{p ∈ S} g·p`` over the image ``S = {c + E z}`` (vectorised over points)."""
    w = np.einsum("pdk,pd->pk", E, g)
    return c - np.einsum("pdk,pk->pd", E, _worst_direction(w, slices))


def robust_halfspaces(
    piece: ConvexObstacle, c: FloatArray, E: FloatArray, slices: list[slice],
    iterations: int = 30, refine_below: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The best separating half-space of each image ``S_k = {c_k + E_k z}`` from the piece.

    Candidates: the geometric ones of :meth:`ConvexObstacle.candidate_halfspaces`
    at the nominal points, plus the direction between the closest points of
    ``S_k`` and the piece (Frank–Wolfe with exact line search on
    ``min ‖x - y‖²`` over ``S_k × piece``) with ``b`` the piece's support in that
    direction. Where Frank–Wolfe has not converged (duality gap above 1e-4 of
    the squared distance) and the pair is near-active (distance minus spread
    below ``refine_below``), the exact closest points from the SOCP replace it.
    Every candidate is disjoint from the piece, so any choice is valid; the one
    with the largest robust slack ``a·c - h_Z(Eᵀa) - b`` is returned.

    Returns
    -------
    a : ndarray, shape (P, d)
    b : ndarray, shape (P,)
    slack : ndarray, shape (P,)
        The robust slack of the chosen half-space.
    """
    A, B = piece.candidate_halfspaces(c)
    w = np.einsum("cpd,pdk->cpk", A, E)
    slack = np.einsum("cpd,pd->cp", A, c) - support(w, slices) - B
    slack = np.where(np.isfinite(B), slack, -np.inf)
    best = np.argmax(slack, axis=0)
    idx = np.arange(c.shape[0])
    a_out, b_out, s_out = A[best, idx].copy(), B[best, idx].copy(), slack[best, idx].copy()
    if not (slices and piece.balls):
        return a_out, b_out, s_out
    # pairs a better direction could matter for: the best geometric separator is within twice
    # the uncertainty spread of the activity threshold (its conservatism is at most that)
    spread = support_frobenius(E, slices)
    limit = (0.0 if refine_below is None else refine_below) + 2.0 * spread
    sub = np.flatnonzero(s_out < limit)
    if sub.size == 0:
        return a_out, b_out, s_out
    cs, Es = c[sub], E[sub]
    if E.shape[-1] == 1 and len(slices) == 1:
        # one uncertain scalar: S_k is a segment; the signed distance is convex along it, so
        # its minimiser (the closest point) is found exactly by golden section
        x = _segment_closest(piece, cs, Es[:, :, 0])
        return _keep_better(piece, a_out, b_out, s_out, sub, x - piece.project(x), cs, Es,
                            slices)
    # Frank–Wolfe on f = ½‖x - y‖² over x ∈ S_k, y ∈ piece (both LMOs closed form);
    # the direction y -> x gives the half-space a·p >= max_{y in piece} a·y
    x = cs.copy()
    y = piece.project(cs)
    fw_gap = np.zeros(sub.size)
    for _ in range(iterations):
        g = x - y
        sx = _lmo(cs, Es, g, slices)
        sy = piece.extreme_point(g)
        dx, dy = sx - x, sy - y
        fw_gap = -np.einsum("pd,pd->p", g, dx - dy)
        dd = np.einsum("pd,pd->p", dx - dy, dx - dy)
        gamma = np.clip(fw_gap / np.where(dd > 0, dd, 1.0), 0, 1)
        x = x + gamma[:, None] * dx
        y = y + gamma[:, None] * dy
        if np.all(fw_gap <= 1e-6 * np.maximum(np.einsum("pd,pd->p", g, g), 1e-300)):
            break
    rel = x - y
    dist2 = np.einsum("pd,pd->p", rel, rel)
    if refine_below is not None:
        # exact closest points where FW has not converged and the pair is near-active
        near = (np.sqrt(dist2) - spread[sub] < refine_below) & (fw_gap > 1e-4 * dist2)
        blocks = tuple(sl.stop - sl.start for sl in slices)
        for j in np.flatnonzero(near):
            pair = closest_points(cs[j], Es[j], piece, blocks)
            if pair is not None:
                rel[j] = pair[0] - pair[1]
    return _keep_better(piece, a_out, b_out, s_out, sub, rel, cs, Es, slices)


def _segment_closest(piece: ConvexObstacle, c: FloatArray, e: FloatArray) -> FloatArray:
    """Point of each segment ``c + t e``, ``|t| <= 1``, closest to the piece (golden section)."""
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    lo = np.full(c.shape[0], -1.0)
    hi = np.ones(c.shape[0])
    x1 = hi - ratio * (hi - lo)
    x2 = lo + ratio * (hi - lo)
    f1 = piece.signed_distance(c + x1[:, None] * e)
    f2 = piece.signed_distance(c + x2[:, None] * e)
    for _ in range(26):  # bracket 2 * 0.618^26 ≈ 7e-6 of the segment: ample for a direction
        left = f1 <= f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x2, x1 = np.where(left, x1, lo + ratio * (hi - lo)), np.where(left, hi - ratio * (hi - lo),
                                                                          x2)
        f1 = piece.signed_distance(c + x1[:, None] * e)
        f2 = piece.signed_distance(c + x2[:, None] * e)
    t = 0.5 * (lo + hi)
    ends = np.stack([np.full_like(t, -1.0), t, np.ones_like(t)])
    vals = np.stack([piece.signed_distance(c + tt[:, None] * e) for tt in ends])
    best = ends[np.argmin(vals, axis=0), np.arange(t.size)]
    return np.asarray(c + best[:, None] * e)


def _keep_better(
    piece: ConvexObstacle, a_out: FloatArray, b_out: FloatArray, s_out: FloatArray,
    sub: np.ndarray, rel: FloatArray, cs: FloatArray, Es: FloatArray, slices: list[slice],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Replace the chosen half-spaces of ``sub`` by direction ``rel`` where its slack is larger."""
    norm = np.linalg.norm(rel, axis=-1, keepdims=True)
    a = np.where(norm > 1e-12, rel / np.where(norm > 0, norm, 1.0), a_out[sub])
    b = piece.support_value(a)
    s_new = (np.einsum("pd,pd->p", a, cs)
             - support(np.einsum("pd,pdk->pk", a, Es), slices) - b)
    better = s_new > s_out[sub]
    a_out[sub[better]] = a[better]
    b_out[sub[better]] = b[better]
    s_out[sub[better]] = s_new[better]
    return a_out, b_out, s_out


def support_frobenius(E: FloatArray, slices: list[slice]) -> FloatArray:
    """``Σ_blocks ‖E_block‖_F`` over the last two axes (an upper bound of ``max_z ‖E z‖``)."""
    if not slices:
        return np.zeros(E.shape[:-2])
    return np.sum(
        np.stack([np.sqrt(np.einsum("...dk,...dk->...", E[..., s], E[..., s])) for s in slices]),
        axis=0,
    )


def screen(problem: Problem, U: FloatArray) -> SafetyScreen:
    """Certified vectorised safety classification of candidates ``U`` ``(N, m)``."""
    N = U.shape[0]
    obstacle = problem.goodness.obstacle
    pts = problem.check_points
    if obstacle is None or pts.n_points == 0:
        return SafetyScreen(
            np.full(N, SAFE), np.zeros((N, 0, 0), dtype=bool), np.full(N, np.inf),
            np.zeros((N, 0, 0)), np.zeros((N, 0, 0), dtype=int),
        )
    slack, deepest = constituent_slacks(problem, U)
    rho = problem.check_radius[None, :]
    best_slack = slack.max(axis=3)
    which = slack.argmax(axis=3)
    safe = best_slack > 0
    unsafe = np.zeros_like(safe)
    for q, piece in enumerate(obstacle.pieces):
        for p in deepest[q]:
            unsafe[:, :, q] |= piece.signed_distance(p) <= rho
    pending = ~safe & ~unsafe
    status = np.where(
        unsafe.any(axis=(1, 2)), UNSAFE, np.where(safe.all(axis=(1, 2)), SAFE, AMBIGUOUS)
    )
    return SafetyScreen(status, pending, best_slack.min(axis=(1, 2)), best_slack, which)


def _settings() -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = 1e-10
    settings.tol_gap_rel = 1e-10
    settings.tol_feas = 1e-10
    settings.max_iter = 100
    return settings


def _solve_socp(
    q: FloatArray, A_blocks: list[FloatArray], b_blocks: list[FloatArray], cones: list[object]
) -> tuple[FloatArray, bool]:
    """Solve ``min qᵀx`` s.t. ``b - A x ∈ cones`` with Clarabel (direct call).

    Returns ``(x, solved)``; any exception Clarabel raises (bad data, for
    example) is ``solved=False``, which every caller treats as unsafe.
    """
    n = q.size
    A = sp.csc_matrix(np.vstack(A_blocks))
    b = np.concatenate(b_blocks)
    try:
        solver = clarabel.DefaultSolver(sp.csc_matrix((n, n)), q, A, b, cones, _settings())
        sol = solver.solve()
    except Exception:  # a failed solve is "not certified", never a crash
        return np.zeros(n), False
    x = np.asarray(sol.x, dtype=float)
    ok = str(sol.status) in ("Solved", "AlmostSolved") and bool(np.all(np.isfinite(x)))
    return x, ok


def _z_cones(blocks: tuple[int, ...], nvar: int) -> tuple[list[FloatArray], list[FloatArray],
                                                            list[object]]:
    """``(1, z_block) ∈ SOC`` rows for every block of ``z`` (the first variables)."""
    rows_A: list[FloatArray] = []
    rows_b: list[FloatArray] = []
    cones: list[object] = []
    start = 0
    for size in blocks:
        block = np.zeros((size + 1, nvar))
        block[1:, start : start + size] = -np.eye(size)
        rows_A.append(block)
        rows_b.append(np.concatenate([[1.0], np.zeros(size)]))
        cones.append(clarabel.SecondOrderConeT(size + 1))
        start += size
    return rows_A, rows_b, cones


def socp_clearance(
    c: FloatArray,
    E: FloatArray,
    balls: tuple[tuple[FloatArray, float], ...],
    halfspaces: tuple[tuple[FloatArray, float], ...],
    rho: float,
    blocks: tuple[int, ...],
) -> tuple[float, FloatArray, bool]:
    """``s* = dist(S, O) - ρ`` (see :func:`_socp_clearance`, which also returns ``q*``)."""
    s_star, z, _, ok = _socp_clearance(c, E, balls, halfspaces, rho, blocks)
    return s_star, z, ok


def _socp_clearance(
    c: FloatArray,
    E: FloatArray,
    balls: tuple[tuple[FloatArray, float], ...],
    halfspaces: tuple[tuple[FloatArray, float], ...],
    rho: float,
    blocks: tuple[int, ...],
) -> tuple[float, FloatArray, FloatArray, bool]:
    """``s* = dist(S, O) - ρ`` for the image ``S = {c + E z}`` and ``O = ∩ balls ∩ half-spaces``.

    Parameters
    ----------
    c : ndarray, shape (d,)
    E : ndarray, shape (d, K)
    balls : tuple of (center, radius)
    halfspaces : tuple of (unit normal, offset)
        Constituents ``n·q >= b``.
    rho : float
        Inflation (the check radius).
    blocks : tuple of int
        Unit-ball block sizes of ``z``.

    Returns
    -------
    s_star : float
        ``<= 0`` iff some consistent point is within ``rho`` of ``O``.
    z : ndarray, shape (K,)
        A minimiser (the most dangerous consistent perturbation).
    q : ndarray, shape (d,)
        The obstacle point closest to the image.
    solved : bool
        False if Clarabel did not report a solution (callers treat it as unsafe).
    """
    d, K = E.shape
    nvar = K + d + 1  # z, q, s
    A_blocks, b_blocks, cones = _z_cones(blocks, nvar)
    # (ρ + s, c + E z - q) ∈ SOC
    block = np.zeros((d + 1, nvar))
    block[0, -1] = -1.0
    block[1:, :K] = -E
    block[1:, K : K + d] = np.eye(d)
    A_blocks.append(block)
    b_blocks.append(np.concatenate([[rho], c]))
    cones.append(clarabel.SecondOrderConeT(d + 1))
    if halfspaces:
        lin = np.zeros((len(halfspaces), nvar))
        for r, (normal, _) in enumerate(halfspaces):
            lin[r, K : K + d] = -normal
        A_blocks.append(lin)
        b_blocks.append(np.array([-offset for _, offset in halfspaces]))
        cones.append(clarabel.NonnegativeConeT(len(halfspaces)))
    for center, radius in balls:
        block = np.zeros((d + 1, nvar))
        block[1:, K : K + d] = -np.eye(d)
        A_blocks.append(block)
        b_blocks.append(np.concatenate([[radius], -center]))
        cones.append(clarabel.SecondOrderConeT(d + 1))
    q = np.zeros(nvar)
    q[-1] = 1.0
    x, ok = _solve_socp(q, A_blocks, b_blocks, cones)
    if not ok:
        return -np.inf, np.zeros(K), np.zeros(d), False
    return float(x[-1]), x[:K], x[K : K + d], True


def closest_points(
    c: FloatArray, E: FloatArray, piece: ConvexObstacle, blocks: tuple[int, ...]
) -> tuple[FloatArray, FloatArray] | None:
    """Closest points ``(p*, q*)`` of the image ``{c + E z}`` and the piece (exact SOCP).

    None if the solve fails or the two sets intersect.
    """
    s_star, z, q, ok = _socp_clearance(c, E, piece.balls, piece.halfspaces, 0.0, blocks)
    if not ok or s_star <= 1e-9:
        return None
    return c + E @ z, q


def min_distance(
    c: FloatArray, E: FloatArray, point: FloatArray, blocks: tuple[int, ...]
) -> tuple[float, FloatArray, bool]:
    """``min_z ‖c + E z - point‖`` over the unit-ball product (exact SOCP)."""
    d, K = E.shape
    nvar = K + 1
    A_blocks, b_blocks, cones = _z_cones(blocks, nvar)
    block = np.zeros((d + 1, nvar))
    block[0, -1] = -1.0
    block[1:, :K] = -E
    A_blocks.append(block)
    b_blocks.append(np.concatenate([[0.0], c - point]))
    cones.append(clarabel.SecondOrderConeT(d + 1))
    q = np.zeros(nvar)
    q[-1] = 1.0
    x, ok = _solve_socp(q, A_blocks, b_blocks, cones)
    if not ok:
        return 0.0, np.zeros(K), False
    return max(float(x[-1]), 0.0), x[:K], True


def exact_piece_clearance(
    c: FloatArray, E: FloatArray, piece: ConvexObstacle, rho: float, blocks: tuple[int, ...]
) -> tuple[float, FloatArray, bool]:
    """:func:`socp_clearance` for one convex obstacle piece."""
    return socp_clearance(c, E, piece.balls, piece.halfspaces, rho, blocks)


def exact_clearance(problem: Problem, u: FloatArray, pending: FloatArray | None = None) -> float:
    """Exact robust clearance of candidate ``u``: ``min`` of ``s*`` over points and pieces.

    Only the (point, piece) pairs flagged in ``pending`` (shape ``(P, Q)``) are
    solved; the others are taken as certified safe (``+inf``). Returns ``-inf``
    if a solve fails (treated as unsafe).
    """
    obstacle = problem.goodness.obstacle
    pts = problem.check_points
    if obstacle is None or pts.n_points == 0:
        return float("inf")
    pieces = obstacle.pieces
    mask = np.ones((pts.n_points, len(pieces)), dtype=bool) if pending is None else pending
    if not np.any(mask):
        return float("inf")
    c = pts.center(u[None])[0]
    E = pts.generators(u[None])[0]
    worst = float("inf")
    for k, q in zip(*np.nonzero(mask), strict=True):
        s_star, _, ok = exact_piece_clearance(
            c[k], E[k], pieces[q], float(problem.check_radius[k]), problem.blocks
        )
        if not ok:
            return float("-inf")
        worst = min(worst, s_star)
        if worst <= UNSAFE_TOL:
            return worst
    return worst
