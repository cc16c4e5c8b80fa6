"""Robust separating half-spaces of an obstacle piece from a consistent-point image.

For a check point's image ``S = {c + E z : z ∈ Z}`` and a convex piece, a
half-space ``a·p >= b`` containing ``S`` and disjoint from the piece proves the
pair safe; its robust slack is ``a·c - h_Z(Eᵀa) - b``. The conic formulations
use these as their hard constraints; the reference solver uses their slack to
rank fallbacks. Candidates are the piece's geometric half-spaces, improved by
the exact closest points (on a segment image: exact for a polytope piece, golden
section otherwise; Frank–Wolfe for larger images, the exact SOCP where that has not
converged near activity).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..._validate import FloatArray
from ...errors import InvalidParameterError
from ...geometry import golden_section
from ...obstacles import ConvexObstacle, Polytope
from ...obstacles.stack import PolytopeStack, stack_of
from ...uncertainty import support, support_frobenius, worst_direction
from .socp import closest_points

__all__ = ["robust_halfspaces", "robust_halfspaces_stack", "segment_polytope_closest",
           "segment_stack_closest"]


def _lmo(c: FloatArray, E: FloatArray, g: FloatArray, slices: list[slice]) -> FloatArray:
    """``argmin_{p ∈ S} g·p`` over the image ``S = {c + E z}`` (vectorised over points)."""
    w = np.einsum("pdk,pd->pk", E, g)
    return c - np.einsum("pdk,pk->pd", E, worst_direction(w, slices))


def robust_halfspaces(
    piece: ConvexObstacle, c: FloatArray, E: FloatArray, slices: list[slice],
    iterations: int = 30, refine_below: float | None = None,
    redundant: Callable[[FloatArray, FloatArray, np.ndarray], np.ndarray] | None = None,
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
    ``redundant(a, b, index)``, if given, marks the points ``index`` whose best
    geometric half-space ``(a, b)`` can never be active (e.g. it holds over the
    whole decision set): those are not refined, as no better direction could
    change a problem in which they are redundant.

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
    if not (slices and (piece.balls or len(piece.halfspaces) > 1)):
        return a_out, b_out, s_out  # one half-space: its complement is the best separator
    sub, spread = _to_refine(a_out, b_out, s_out, E, slices, refine_below, redundant)
    if sub.size == 0:
        return a_out, b_out, s_out
    cs, Es = c[sub], E[sub]
    if E.shape[-1] == 1 and len(slices) == 1:
        # one uncertain scalar: S_k is a segment; its closest point to a polytope in closed
        # form, otherwise golden section on the signed distance (convex along it)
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


def _to_refine(
    a_out: FloatArray, b_out: FloatArray, s_out: FloatArray, E: FloatArray,
    slices: list[slice], refine_below: float | None,
    redundant: Callable[[FloatArray, FloatArray, np.ndarray], np.ndarray] | None,
) -> tuple[np.ndarray, FloatArray]:
    """The rows a better direction than the chosen geometric one could matter for, and the
    uncertainty spread of every row: the chosen separator is within twice the spread of the
    activity threshold (its conservatism is at most that) and not ``redundant``."""
    spread = support_frobenius(E, slices)
    limit = (0.0 if refine_below is None else refine_below) + 2.0 * spread
    sub = np.flatnonzero(s_out < limit)
    if redundant is not None and sub.size:
        sub = sub[~redundant(a_out[sub], b_out[sub], sub)]
    return sub, spread


def _segment_closest(piece: ConvexObstacle, c: FloatArray, e: FloatArray) -> FloatArray:
    """Point of each segment ``c + t e``, ``|t| <= 1``, closest to the piece (exact for a
    polytope, :func:`segment_polytope_closest`; golden section otherwise)."""
    if isinstance(piece, Polytope):
        return segment_polytope_closest(piece, c, e)

    def f(t: FloatArray) -> FloatArray:
        return piece.signed_distance(c + t[:, None] * e)

    # bracket 2 * 0.618^26 ≈ 7e-6 of the segment: ample for a direction
    lo, hi, *_ = golden_section(f, np.full(c.shape[0], -1.0), np.ones(c.shape[0]), 26)
    t = 0.5 * (lo + hi)
    ends = np.stack([np.full_like(t, -1.0), t, np.ones_like(t)])
    vals = np.stack([f(tt) for tt in ends])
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


def segment_polytope_closest(piece: Polytope, c: FloatArray, e: FloatArray) -> FloatArray:
    """The point of each segment ``c + t e``, ``|t| <= 1``, nearest a bounded polytope.

    Exact where the segment misses the polytope: the distance between two disjoint
    polytopes (the segment is one) is attained by an endpoint of one and the other, or
    by an edge of each. So the nearest point is at ``t = ±1``, at the point of the
    segment nearest a vertex, or at the segment's point of the closest pair with an edge
    (the interior stationary point of ``‖c + t e - a - s d‖²``); the signed distance is
    evaluated exactly at all those candidates and the smallest is kept. Where the
    segment meets the polytope the point returned has the least signed distance among
    the candidates (any choice of direction gives a valid half-space,
    :func:`robust_halfspaces`). :func:`segment_stack_closest` for one piece.
    """
    return segment_stack_closest(stack_of((piece,)), np.zeros(c.shape[0], dtype=int), c, e)


def segment_stack_closest(stack: PolytopeStack, piece: np.ndarray, c: FloatArray,
                          e: FloatArray) -> FloatArray:
    """:func:`segment_polytope_closest` of row ``k``'s segment and polytope ``piece[k]`` of
    ``stack``, every row in one vectorised pass."""
    V = stack.vertices[piece]  # (P, V, d)
    A, D, C = stack.starts[piece], stack.alongs[piece], stack.lengths2[piece]
    ee = np.einsum("pd,pd->p", e, e)[:, None]  # (P, 1)
    safe_ee = np.where(ee > 0, ee, 1.0)
    # nearest the vertices: t = e·(v - c) / e·e
    t_vert = np.einsum("pd,pvd->pv", e, V - c[:, None, :]) / safe_ee
    # segment-edge stationary points: A t - B s = -Dr, B t - C s = -Er with r = c - a
    r = c[:, None, :] - A  # (P, K, d)
    B = np.einsum("pd,pkd->pk", e, D)
    Dr = np.einsum("pd,pkd->pk", e, r)
    Er = np.einsum("pkd,pkd->pk", D, r)
    det = ee * C - B * B
    ok = det > 1e-12 * np.maximum(ee * C, 1e-300)
    t_edge = np.where(ok, (B * Er - C * Dr) / np.where(ok, det, 1.0), -1.0)
    ends = np.ones((c.shape[0], 2)) * np.array([-1.0, 1.0])
    t = np.clip(np.concatenate([ends, t_vert, t_edge], axis=1), -1.0, 1.0)  # (P, M)
    pts = c[:, None, :] + t[..., None] * e[:, None, :]
    # the exact signed distance is at least the largest half-space violation (exact inside):
    # evaluated at each row's candidate of least violation first, it rules out every
    # candidate whose violation is larger (such a candidate can never be the least)
    rows = np.arange(t.shape[0])
    cand_piece = np.broadcast_to(piece[:, None], t.shape)
    lower = stack.violation(cand_piece.reshape(-1), pts.reshape(-1, c.shape[1])).reshape(t.shape)
    first = np.argmin(lower, axis=1)
    bound = stack.signed_distance(piece, pts[rows, first])
    need = lower <= bound[:, None]
    need[rows, first] = False
    vals = np.full(t.shape, np.inf)
    vals[rows, first] = bound
    if np.any(need):
        vals[need] = stack.signed_distance(cand_piece[need], pts[need])
    best = t[rows, np.argmin(vals, axis=1)]
    return np.asarray(c + best[:, None] * e)


def robust_halfspaces_stack(
    stack: PolytopeStack, piece: np.ndarray, c: FloatArray, E: FloatArray,
    slices: list[slice], refine_below: float | None = None,
    redundant: Callable[[FloatArray, FloatArray, np.ndarray], np.ndarray] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`robust_halfspaces` for rows ``(piece[k], c[k], E[k])`` of polytopes and one
    uncertain scalar (``E`` of shape ``(P, d, 1)``, one block), all rows in one pass.

    The same candidates (the facets' complements, the supporting half-space at the
    projection of an outside point, then the exact nearest point of the segment image)
    and the same choice (the largest robust slack) as the per-piece function.
    ``redundant(a, b, rows)`` marks rows whose best geometric half-space can never be
    active (not refined).
    """
    if E.shape[-1] != 1 or len(slices) != 1:
        raise InvalidParameterError("robust_halfspaces_stack needs one uncertain scalar "
                                    "(E of shape (P, d, 1), one block); use robust_halfspaces")
    n = c.shape[0]
    N, Bf = stack.normals[piece], stack.offsets[piece]
    q = stack.project(piece, c)
    rel = c - q
    norm = np.linalg.norm(rel, axis=-1, keepdims=True)
    outside = (stack.violation(piece, c) > 0.0) & (norm[:, 0] > 1e-12)
    a_proj = np.where(norm > 0, rel / np.where(norm > 0, norm, 1.0), -N[:, 0])
    A = np.concatenate([-N, a_proj[:, None]], axis=1)  # (P, F + 1, d)
    B = np.concatenate([-Bf, np.where(outside, np.einsum("pd,pd->p", a_proj, q),
                                      -np.inf)[:, None]], axis=1)
    e = E[:, :, 0]
    slack = (np.einsum("pcd,pd->pc", A, c) - np.abs(np.einsum("pcd,pd->pc", A, e)) - B)
    slack = np.where(np.isfinite(B), slack, -np.inf)
    best = np.argmax(slack, axis=1)
    idx = np.arange(n)
    a_out, b_out, s_out = A[idx, best].copy(), B[idx, best].copy(), slack[idx, best].copy()
    sub, _ = _to_refine(a_out, b_out, s_out, E, slices, refine_below, redundant)
    if sub.size == 0:
        return a_out, b_out, s_out
    cs, es, ps = c[sub], e[sub], piece[sub]
    x = segment_stack_closest(stack, ps, cs, es)
    rel = x - stack.project(ps, x)
    norm = np.linalg.norm(rel, axis=-1, keepdims=True)
    a = np.where(norm > 1e-12, rel / np.where(norm > 0, norm, 1.0), a_out[sub])
    b = stack.support_value(ps, a)
    s_new = np.einsum("pd,pd->p", a, cs) - np.abs(np.einsum("pd,pd->p", a, es)) - b
    better = s_new > s_out[sub]
    a_out[sub[better]] = a[better]
    b_out[sub[better]] = b[better]
    s_out[sub[better]] = s_new[better]
    return a_out, b_out, s_out
