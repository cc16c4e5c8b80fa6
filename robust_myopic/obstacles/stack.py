"""Several bounded polytopes queried at once: one vectorised call for many (piece, point) pairs.

:class:`PolytopeStack` holds the facets, vertices and boundary segments of ``Q``
:class:`~robust_myopic.obstacles.Polytope` pieces, padded to common sizes by repeating
each piece's first facet, vertex and segment (a repeated entry changes no maximum,
minimum or first arg-extremum, so every query equals the piece's own). Each query takes
``piece`` (an index per row) and one point or direction per row, so a solver can treat
every pair of a union of polytopes (an approach guard's wedges) in one pass instead of a
Python loop over the pieces. The queries are the pieces' own, written for rows:
:meth:`Polytope.violation`, :meth:`Polytope.project`, :meth:`Polytope.signed_distance`,
:meth:`Polytope.support_value`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._validate import FloatArray
from ..errors import DimensionError, InvalidParameterError
from .polytope import Polytope

__all__ = ["PolytopeStack", "stack_of"]

#: Stacks built by :func:`stack_of`, by the identities of their pieces (most recent last).
_CACHE: dict[tuple[int, ...], tuple[tuple[Polytope, ...], PolytopeStack]] = {}
_CACHE_SIZE = 16


def _pad(arrays: Sequence[FloatArray]) -> FloatArray:
    """Stack ``(n_i, ...)`` arrays along a new first axis, each padded with its first row."""
    size = max(a.shape[0] for a in arrays)
    return np.stack([np.concatenate([a, np.repeat(a[:1], size - a.shape[0], axis=0)])
                     for a in arrays])


@dataclass(frozen=True)
class PolytopeStack:
    """Facets, vertices and boundary segments of several polytopes, padded to common sizes.

    Build it with :meth:`of`. Arrays: ``normals`` ``(Q, F, d)`` (unit), ``offsets``
    ``(Q, F)``, ``vertices`` ``(Q, V, d)``, segment ``starts`` / ``alongs`` ``(Q, K, d)``
    and squared lengths ``lengths2`` ``(Q, K)``, ``scales`` ``(Q,)``.
    """

    normals: FloatArray
    offsets: FloatArray
    vertices: FloatArray
    starts: FloatArray
    alongs: FloatArray
    lengths2: FloatArray
    scales: FloatArray

    @classmethod
    def of(cls, pieces: Sequence[Polytope]) -> PolytopeStack:
        """The stack of ``pieces`` (one or more polytopes of the same dimension).

        Raises
        ------
        InvalidParameterError
            If ``pieces`` is empty or holds something other than a :class:`Polytope`.
        DimensionError
            If the pieces live in different dimensions.
        """
        if not pieces or not all(isinstance(p, Polytope) for p in pieces):
            raise InvalidParameterError("pieces must be one or more Polytope objects")
        if len({p.dim for p in pieces}) != 1:
            raise DimensionError("all pieces of a PolytopeStack must have the same dimension")
        return cls(
            normals=_pad([p._normals for p in pieces]),
            offsets=_pad([p._offsets for p in pieces]),
            vertices=_pad([p.vertices for p in pieces]),
            starts=_pad([p._segments[0] for p in pieces]),
            alongs=_pad([p._segments[1] for p in pieces]),
            lengths2=_pad([p._segments[2] for p in pieces]),
            scales=np.array([p._scale for p in pieces]),
        )

    def violation(self, piece: np.ndarray, points: FloatArray) -> FloatArray:
        """``max_i (b_i - n_i·p)`` of row ``k``'s point for piece ``piece[k]``, ``(n,)``."""
        N = self.normals[piece]
        return np.asarray(np.max(self.offsets[piece] - np.einsum("nd,nfd->nf", points, N),
                                 axis=-1))

    def project(self, piece: np.ndarray, points: FloatArray) -> FloatArray:
        """Closest point of piece ``piece[k]`` to row ``k``'s point (the point if inside)."""
        p = np.asarray(points, dtype=float)
        N, b = self.normals[piece], self.offsets[piece]
        inner = np.einsum("nd,nfd->nf", p, N)
        q = p[:, None, :] + (b - inner)[:, :, None] * N  # facet-plane projections (n, F, d)
        tol = (1e-9 * self.scales[piece])[:, None, None]
        valid = np.all(q @ N.transpose(0, 2, 1) >= b[:, None, :] - tol, axis=-1)
        dist = np.where(valid, np.linalg.norm(q - p[:, None], axis=-1), np.inf)
        a, d, dd = self.starts[piece], self.alongs[piece], self.lengths2[piece]
        t = np.clip(np.einsum("nkd,nkd->nk", p[:, None] - a, d) / dd, 0.0, 1.0)
        s = a + t[..., None] * d  # closest points of the boundary segments (n, K, d)
        cand = np.concatenate([q, s], axis=1)
        dist = np.concatenate([dist, np.linalg.norm(s - p[:, None], axis=-1)], axis=1)
        best = cand[np.arange(p.shape[0]), np.argmin(dist, axis=1)]
        inside = np.all(inner >= b, axis=1)
        return np.asarray(np.where(inside[:, None], p, best))

    def signed_distance(self, piece: np.ndarray, points: FloatArray) -> FloatArray:
        """Exact signed distance of row ``k``'s point to piece ``piece[k]``, ``(n,)``."""
        lower = self.violation(piece, points)
        out = lower.copy()
        need = lower > 0.0
        if np.any(need):
            sub = points[need]
            out[need] = np.linalg.norm(sub - self.project(piece[need], sub), axis=-1)
        return out

    def support_value(self, piece: np.ndarray, directions: FloatArray) -> FloatArray:
        """``max_{y in piece[k]} a_k·y`` (the best vertex), ``(n,)``."""
        scores = np.einsum("nd,nvd->nv", directions, self.vertices[piece])
        return np.asarray(np.max(scores, axis=1))


def stack_of(pieces: Sequence[Polytope]) -> PolytopeStack:
    """:meth:`PolytopeStack.of`, built once per tuple of pieces (cached by identity; pieces
    are immutable) — a controller queries the same obstacle every cycle."""
    key = tuple(id(p) for p in pieces)
    hit = _CACHE.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], pieces, strict=True)):
        return hit[1]
    stack = PolytopeStack.of(pieces)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (tuple(pieces), stack)
    return stack
