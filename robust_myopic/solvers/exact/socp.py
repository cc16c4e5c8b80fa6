"""The exact robust safety test: ``s* = dist(S, O) - ρ`` as one small SOCP, solved by Clarabel.

For a check point ``p(u, z) = c(u) + E(u) z`` and a convex obstacle piece
``O = ∩ balls ∩ half-spaces``, the candidate ``u`` is unsafe iff the affine image
``S = {p(u, z) : z ∈ Z}`` comes within the check radius ρ of ``O``::

    s* = min s  s.t.  ‖c + E z - q‖ <= ρ + s,   q ∈ O,   z ∈ Z.

Unsafe iff ``s* <= 0``. A failed solve is reported (``solved=False``) and every
caller treats it as unsafe. :func:`min_distance` is the same program for one
point (the repulsion term's exact inner minimum).
"""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from ..._validate import FloatArray
from ...obstacles import ConvexObstacle
from ...problem import Problem
from .screen import UNSAFE_TOL

#: Clarabel statuses with a usable solution.
_SOLVED = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)

__all__ = ["closest_points", "exact_clearance", "exact_piece_clearance", "min_distance",
           "piece_clearance"]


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
    ok = sol.status in _SOLVED and bool(np.all(np.isfinite(x)))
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


def piece_clearance(
    c: FloatArray,
    E: FloatArray,
    piece: ConvexObstacle,
    rho: float,
    blocks: tuple[int, ...],
) -> tuple[float, FloatArray, FloatArray, bool]:
    """``s* = dist(S, O) - ρ`` for the image ``S = {c + E z}`` and the piece ``O``.

    Parameters
    ----------
    c : ndarray, shape (d,)
    E : ndarray, shape (d, K)
    piece : ConvexObstacle
        ``O = ∩ balls ∩ half-spaces`` (constituents ``n·q >= b``).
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
    balls, halfspaces = piece.balls, piece.halfspaces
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
    s_star, z, q, ok = piece_clearance(c, E, piece, 0.0, blocks)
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
    """``(s*, most dangerous z, solved)`` of :func:`piece_clearance` (without the closest point)."""
    s_star, z, _, ok = piece_clearance(c, E, piece, rho, blocks)
    return s_star, z, ok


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
