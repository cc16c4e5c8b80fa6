"""Bounded convex polytopes as obstacle pieces, and the glideslope guard built from them.

A :class:`Polytope` is a :class:`~robust_myopic.obstacles.ConvexObstacle` made of
half-spaces only, bounded. Its vertices come from
:class:`scipy.spatial.HalfspaceIntersection` once, at construction; with them the
queries the solvers need are exact and vectorised: the support function and
extreme points (the best vertex), and the Euclidean projection (the closest of
the facet-plane projections that lie in the polytope and the closest points of
the boundary segments between vertices that share ``d - 1`` facets). The
signed distance is the projection distance outside and the depth
``max_i (b_i - n_i·p)`` inside (exact for a polytope).

:func:`glideslope_guard` is the approach guard of ``formulations/landing.md``:
a funnel about a landing site, above its local plane and below a glideslope
profile, as a union of one polytope (wedge) per azimuth sector.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection

from .._validate import FloatArray, flag
from ..errors import InvalidParameterError
from .convex import ConvexObstacle

__all__ = ["Polytope"]

#: A vertex lies on a facet when its residual is below this (relative to the polytope's size).
_TIGHT = 1e-9


class Polytope(ConvexObstacle):
    """The bounded polytope ``{p : n_i·p >= b_i for all i}``.

    Parameters
    ----------
    halfspaces : sequence of (normal, offset)
        At least ``d + 1`` constituents; normals are normalised (offsets with them).
    advisory : bool, optional
        True for a piece that shapes the approach rather than bounding a real
        obstacle (the approach guard's wedges): the exact and conic safety tests
        treat it as every piece, but when no input is certified the elastic
        fallback may keep its violation at the previous input's level instead
        of the least achievable (``formulations/conic-common.md``). Default False.

    Raises
    ------
    InvalidParameterError
        The intersection is empty, has no interior, or is unbounded.
    """

    vertices: FloatArray
    edges: FloatArray
    _normals: FloatArray
    _offsets: FloatArray
    _scale: float
    _segments: tuple[FloatArray, FloatArray, FloatArray]

    def __init__(self, halfspaces: Sequence[tuple[ArrayLike, float]],
                 advisory: bool = False) -> None:
        super().__init__(halfspaces=halfspaces)
        object.__setattr__(self, "advisory", flag(advisory, "advisory"))
        N = np.array([n for n, _ in self.halfspaces])
        b = np.array([o for _, o in self.halfspaces])
        d = N.shape[1]
        # Chebyshev centre: max r s.t. n_i·x - r >= b_i (unit normals)
        res = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.c_[-N, np.ones(len(b))], b_ub=-b,
                      bounds=[(None, None)] * d + [(0, None)], method="highs")
        if res.status == 3 or (res.status == 0 and not _bounded(N, b)):
            raise InvalidParameterError("the polytope's half-spaces leave it unbounded; add "
                                        "half-spaces that close it")
        if res.status != 0 or res.x[-1] <= 1e-9:
            raise InvalidParameterError("the polytope's half-spaces have no common interior; "
                                        "check their normals and offsets")
        hs = HalfspaceIntersection(np.c_[-N, b], res.x[:d])
        V = np.asarray(hs.intersections, dtype=float)
        scale = max(1.0, float(np.abs(V).max()))
        tight = np.abs(V @ N.T - b) <= _TIGHT * scale * 1e3
        keep = np.sort(np.unique(np.round(V / scale, 9), axis=0, return_index=True)[1])
        V, tight = V[keep], tight[keep]
        pairs = [(i, j) for i, j in combinations(range(len(V)), 2)
                 if int(np.sum(tight[i] & tight[j])) >= d - 1
                 and np.linalg.norm(V[i] - V[j]) > 1e-9 * scale]
        edges = np.array(pairs, dtype=int).reshape(-1, 2)
        object.__setattr__(self, "vertices", V)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "_normals", N)
        object.__setattr__(self, "_offsets", b)
        # the projection's fixed data: size scale, boundary segments' starts, directions and
        # squared lengths
        start = V[edges[:, 0]]
        along = V[edges[:, 1]] - start
        object.__setattr__(self, "_scale", max(1.0, float(np.abs(V).max())))
        object.__setattr__(self, "_segments", (start, along, np.einsum("kd,kd->k", along, along)))

    def project(self, points: ArrayLike) -> FloatArray:
        """Closest point of the polytope to each point (the point itself if inside)."""
        p = np.asarray(points, dtype=float)
        self._check_points(p)
        flat = p.reshape(-1, self.dim)
        N, b = self._normals, self._offsets
        # facet-plane projections that lie in the polytope
        q = flat[:, None, :] + (b - flat @ N.T)[:, :, None] * N[None]  # (P, F, d)
        valid = np.all(q @ N.T >= b - 1e-9 * self._scale, axis=-1)
        dist = np.where(valid, np.linalg.norm(q - flat[:, None], axis=-1), np.inf)
        # boundary segments between vertices (covers edges and vertices)
        a, d, dd = self._segments
        t = np.clip(np.einsum("pkd,kd->pk", flat[:, None] - a, d) / dd, 0.0, 1.0)
        s = a + t[..., None] * d  # (P, K, d)
        cand = np.concatenate([q, s], axis=1)
        dist = np.concatenate([dist, np.linalg.norm(s - flat[:, None], axis=-1)], axis=1)
        best = cand[np.arange(flat.shape[0]), np.argmin(dist, axis=1)]
        inside = self._in_constituents(flat, 0.0)
        return np.where(inside[:, None], flat, best).reshape(p.shape)

    def signed_distance(self, points: ArrayLike) -> FloatArray:
        """Exact signed distance: projection distance outside, minus the depth inside."""
        return self.distance_lower_bound(points)

    def violation(self, points: ArrayLike) -> FloatArray:
        """The largest half-space violation ``max_i (b_i - n_i·p)`` of each point: a lower
        bound of the signed distance, equal to it inside (the depth is minus it)."""
        p = np.asarray(points, dtype=float)
        self._check_points(p)
        return np.asarray(np.max(self._offsets - p @ self._normals.T, axis=-1))

    def distance_lower_bound(self, points: ArrayLike, exact_below: ArrayLike = np.inf
                             ) -> FloatArray:
        """The largest half-space violation ``max_i (b_i - n_i·p)`` — a lower bound of the
        signed distance, exact inside — replaced by the exact distance (projection) wherever
        it is at most ``exact_below``, so the result is exact wherever the distance is."""
        p = np.asarray(points, dtype=float)
        lower = self.violation(p)
        need = (lower > 0.0) & (lower <= np.broadcast_to(exact_below, lower.shape))
        if np.any(need):
            sub = p[need]
            lower = lower.copy()
            lower[need] = np.linalg.norm(sub - self.project(sub), axis=-1)
        return lower

    def _own_candidates(self, ref: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The facets' complements ``-n_i·p >= -b_i`` at every reference, ``(F, P, d)``,
        ``(F, P)`` (as :class:`ConvexObstacle`'s, built without a loop)."""
        F, P = self._offsets.size, ref.shape[0]
        return (np.broadcast_to(-self._normals[:, None, :], (F, P, self.dim)).copy(),
                np.broadcast_to(-self._offsets[:, None], (F, P)).copy())

    def _outside_projection(self, ref: FloatArray) -> tuple[np.ndarray, FloatArray]:
        """:meth:`ConvexObstacle._outside_projection` with one projection: the signed
        distance outside is the projection distance."""
        outside = np.max(self._offsets - ref @ self._normals.T, axis=-1) > 0.0
        if not np.any(outside):
            return outside, ref
        q = self.project(ref)
        return outside & (np.linalg.norm(ref - q, axis=-1) > 1e-12), q

    def contains(self, points: ArrayLike, inflate: float | FloatArray = 0.0) -> FloatArray:
        """Is each point within distance ``inflate`` of the polytope (exact; the projection
        is only computed where the half-space violations leave it open)."""
        p = np.asarray(points, dtype=float)
        self._check_points(p)
        rho = np.broadcast_to(np.asarray(inflate, dtype=float), p.shape[:-1])
        return np.asarray(self.distance_lower_bound(p, exact_below=rho) <= rho)

    def extreme_point(self, directions: FloatArray) -> FloatArray:
        """``argmax_{y in piece} a·y``: the best vertex for each row ``a``."""
        a = np.asarray(directions, dtype=float)
        return self.vertices[np.argmax(a @ self.vertices.T, axis=-1)]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        out: dict[str, object] = {
            "type": "polytope",
            "halfspaces": [{"normal": n.tolist(), "offset": b} for n, b in self.halfspaces]}
        if self.advisory:
            out["advisory"] = True
        return out


def _bounded(N: FloatArray, b: FloatArray) -> bool:
    """Is ``{x : N x >= b}`` (non-empty) bounded: every coordinate bounded both ways (LPs)."""
    for row in np.vstack([np.eye(N.shape[1]), -np.eye(N.shape[1])]):
        res = linprog(-row, A_ub=-N, b_ub=-b, bounds=[(None, None)] * N.shape[1],
                      method="highs")
        if res.status == 3:
            return False
    return True
