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

import numpy as np

from ..._validate import FloatArray
from ...problem import Problem
from ...uncertainty import support, support_frobenius, worst_direction

__all__ = ["AMBIGUOUS", "SAFE", "UNSAFE", "UNSAFE_TOL", "SafetyScreen", "constituent_slacks",
           "screen"]

#: Screen statuses: certified safe, certified unsafe, undecided (needs the exact SOCP).
SAFE = 1
UNSAFE = -1
AMBIGUOUS = 0

#: An SOCP optimum ``s*`` at or below this counts as a collision (solver tolerance).
UNSAFE_TOL = 1e-7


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
            points.append(c - np.einsum("npdk,npk->npd", E, worst_direction(w, slices)))
            index += 1
        if piece.halfspaces:  # all half-spaces of the piece at once (leading axis f)
            normals = np.array([n for n, _ in piece.halfspaces])
            offsets = np.array([b for _, b in piece.halfspaces])
            w = np.einsum("npdk,fd->fnpk", E, normals)
            F = len(offsets)
            slack[:, :, q, index : index + F] = np.moveaxis(
                (offsets[:, None, None] - rho[None]) - (np.einsum("npd,fd->fnp", c, normals)
                                                        + support(w, slices)), 0, -1)
            deep = c[None] + np.einsum("npdk,fnpk->fnpd", E, worst_direction(w, slices))
            points.extend(list(deep))
            index += F
        # a certified lower bound of sd(c) (exact for balls and half-balls; a polytope's
        # largest half-space violation — its exact distance only adds a certificate near
        # its edges, where the per-face certificates above and the SOCP decide)
        slack[:, :, q, width - 1] = (piece.distance_lower_bound(c, exact_below=0.0)
                                     - spread - rho)
        deepest.append(points)
    return slack, deepest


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
    radius = np.broadcast_to(rho, safe.shape[:2])
    for q, piece in enumerate(obstacle.pieces):
        open_ = ~safe[:, :, q]  # a certified-safe pair needs no unsafe test
        if not open_.any():
            continue
        hit = np.zeros(int(open_.sum()), dtype=bool)
        for p in deepest[q]:
            hit |= piece.contains(p[open_], inflate=radius[open_])
        unsafe[:, :, q][open_] = hit
    pending = ~safe & ~unsafe
    status = np.where(
        unsafe.any(axis=(1, 2)), UNSAFE, np.where(safe.all(axis=(1, 2)), SAFE, AMBIGUOUS)
    )
    return SafetyScreen(status, pending, best_slack.min(axis=(1, 2)), best_slack, which)
