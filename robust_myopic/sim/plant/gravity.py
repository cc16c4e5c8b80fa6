"""Gravity fields of small bodies (truth side): constant-density polyhedron and point mass.

:class:`PolyhedronGravity` implements Werner & Scheeres (1997), *Exterior
gravitation of a polyhedron derived and compared with harmonic and mascon
gravitation representations of asteroid 4769 Castalia*, vectorised over field
points:

.. math::

    U = \\tfrac12 Gρ \\sum_e r_e^T E_e r_e L_e - \\tfrac12 Gρ \\sum_f r_f^T F_f r_f ω_f,\\quad
    ∇U = -Gρ \\sum_e E_e r_e L_e + Gρ \\sum_f F_f r_f ω_f,\\quad
    ∇^2 U = -Gρ \\sum_f ω_f,

with ``r_e``, ``r_f`` vectors from the field point to a vertex of edge ``e`` /
face ``f``, ``F_f = n_f n_fᵀ``, ``E_e = n_A n_{A,e}ᵀ + n_B n_{B,e}ᵀ`` (face and
edge normals of the two faces at the edge), ``L_e = ln((a + b + e)/(a + b - e))``
and ``ω_f`` the signed solid angle of face ``f``. ``U`` is positive (the
acceleration is ``+∇U``); the Laplacian is ``-4πGρ`` inside and 0 outside.

How it is evaluated. The dyads ``E_e`` and ``F_f`` are built once, with the
point-independent products ``E_e v_e`` and ``v_eᵀ E_e v_e`` (``v_e`` a vertex
of the edge, so ``r_e = v_e - x``) and ``F_f v_f``, ``v_fᵀ F_f v_f``. Then for
field points ``x`` only the scalars ``L_e`` and ``ω_f`` depend on ``x``, and

.. math::

    \\sum_e L_e E_e r_e = \\sum_e L_e E_e v_e - \\Big(\\sum_e L_e E_e\\Big) x,

(likewise for the quadratic forms and the faces), so every sum over edges and
faces is one matrix product of the ``(points, edges + faces)`` weights
``[L | ω]`` with a fixed ``(edges + faces, 14)`` table. Per point the work is
the distances to the vertices (exact differences ``v - x``), ``L_e`` from the
two distances of each edge, the dot products ``r_i·r_j = (a_i² + a_j² - e²)/2``
once per edge, and the solid angles (van Oosterom–Strackee) from those, with
the triple product ``r_1·(r_2 × r_3) = v_1·N_f - x·N_f`` (``N_f`` the
unnormalised face normal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..._validate import FloatArray, positive_float
from ...errors import InvalidParameterError
from .shape import ShapeModel

__all__ = ["BENNU_GM", "G", "PointMassGravity", "PolyhedronGravity"]

#: Gravitational constant (m³ kg⁻¹ s⁻²), CODATA 2018.
G = 6.67430e-11
#: Bennu's GM (m³/s²) measured by OSIRIS-REx.
BENNU_GM = 4.892

#: Elements per ``(points, edges)`` work array of one chunk when ``chunk`` is automatic.
_CHUNK_ELEMENTS = 1 << 15


class PointMassGravity:
    """``U = GM/‖r‖``, acceleration ``-GM r/‖r‖³``."""

    def __init__(self, GM: float) -> None:
        self.GM = positive_float(GM, "GM")

    def evaluate(self, points: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(U, ∇U, ∇²U)`` at ``(N, 3)`` points."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        r = np.linalg.norm(p, axis=1)
        return self.GM / r, -self.GM * p / r[:, None] ** 3, np.zeros(p.shape[0])

    def potential(self, points: ArrayLike) -> FloatArray:
        """``U`` at ``(N, 3)`` points."""
        return self.evaluate(points)[0]

    def acceleration(self, points: ArrayLike) -> FloatArray:
        """``∇U`` at ``(N, 3)`` points."""
        return self.evaluate(points)[1]


@dataclass(frozen=True)
class _Tables:
    """Point-independent data of a polyhedron, built once.

    Attributes
    ----------
    vertices_t : (3, V) vertex coordinates, one row per axis.
    edge_ends : (2E,) the first vertices of every edge, then the second ones.
    edge_len : (E,) edge lengths.
    face_vertices : (3F,) first, second, then third vertex of every face.
    face_edges : (3F,) edge index of the pairs (2, 3), (3, 1), (1, 2) of every face.
    normals_t : (3, F) unnormalised face normals ``N_f = (v_2 - v_1) × (v_3 - v_1)``.
    triple : (F,) ``v_1·N_f``.
    table_t : (14, E + F) rows ``[s, c (3), M (9), 1_faces]``: for an edge
        ``s = v_eᵀE_e v_e``, ``c = E_e v_e``, ``M = E_e``; for a face the
        negated ``v_fᵀF_f v_f``, ``F_f v_f``, ``F_f`` and a 1 (Laplacian).
    """

    vertices_t: FloatArray
    edge_ends: np.ndarray
    edge_len: FloatArray
    face_vertices: np.ndarray
    face_edges: np.ndarray
    normals_t: FloatArray
    triple: FloatArray
    table_t: FloatArray

    @property
    def n_edges(self) -> int:
        """Number of edges ``E``."""
        return int(self.edge_len.size)

    @property
    def n_faces(self) -> int:
        """Number of faces ``F``."""
        return int(self.triple.size)


def _edge_dyads(shape: ShapeModel) -> FloatArray:
    """``E_e = n_A n_{A,e}ᵀ + n_B n_{B,e}ᵀ`` of every edge, shape ``(E, 3, 3)``, symmetrised."""
    V = shape.vertices
    i, j = shape.edges[:, 0], shape.edges[:, 1]
    normals = shape.face_normals
    n_a, n_b = normals[shape.edge_faces[:, 0]], normals[shape.edge_faces[:, 1]]
    d = V[j] - V[i]  # direction of the edge in face A's winding; reversed in face B
    e_a = np.cross(d, n_a)
    e_b = np.cross(-d, n_b)
    e_a /= np.linalg.norm(e_a, axis=1, keepdims=True)
    e_b /= np.linalg.norm(e_b, axis=1, keepdims=True)
    dyad = np.einsum("ei,ej->eij", n_a, e_a) + np.einsum("ei,ej->eij", n_b, e_b)
    return 0.5 * (dyad + dyad.transpose(0, 2, 1))  # symmetric in exact arithmetic


def _face_edge_index(shape: ShapeModel) -> np.ndarray:
    """Edge index of the vertex pairs (2, 3), (3, 1), (1, 2) of every face, shape ``(3F,)``."""
    n_v = shape.vertices.shape[0]
    edges = shape.edges
    key = np.minimum(edges[:, 0], edges[:, 1]) * n_v + np.maximum(edges[:, 0], edges[:, 1])
    order = np.argsort(key)
    f = shape.faces
    out = []
    for p, q in ((f[:, 1], f[:, 2]), (f[:, 2], f[:, 0]), (f[:, 0], f[:, 1])):
        k = np.minimum(p, q) * n_v + np.maximum(p, q)
        out.append(order[np.searchsorted(key[order], k)])
    return np.concatenate(out)


def _tables(shape: ShapeModel) -> _Tables:
    """Build the :class:`_Tables` of ``shape``."""
    V = shape.vertices
    edges, faces = shape.edges, shape.faces
    n_e, n_f = edges.shape[0], faces.shape[0]
    dyad = _edge_dyads(shape)
    c_e = np.einsum("eij,ej->ei", dyad, V[edges[:, 0]])
    n_unit = shape.face_normals
    d_f = np.einsum("fi,fi->f", n_unit, V[faces[:, 0]])  # n_f·v_f
    table = np.zeros((n_e + n_f, 14))
    table[:n_e, 0] = np.einsum("ei,ei->e", V[edges[:, 0]], c_e)
    table[:n_e, 1:4] = c_e
    table[:n_e, 4:13] = dyad.reshape(n_e, 9)
    table[n_e:, 0] = -d_f * d_f
    table[n_e:, 1:4] = -n_unit * d_f[:, None]
    table[n_e:, 4:13] = -np.einsum("fi,fj->fij", n_unit, n_unit).reshape(n_f, 9)
    table[n_e:, 13] = 1.0
    tri = shape.triangles
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return _Tables(
        vertices_t=np.ascontiguousarray(V.T),
        edge_ends=np.concatenate([edges[:, 0], edges[:, 1]]),
        edge_len=np.linalg.norm(V[edges[:, 1]] - V[edges[:, 0]], axis=1),
        face_vertices=np.ascontiguousarray(faces.T).reshape(-1),
        face_edges=_face_edge_index(shape),
        normals_t=np.ascontiguousarray(normals.T),
        triple=np.einsum("fi,fi->f", tri[:, 0], normals),
        table_t=np.ascontiguousarray(table.T),
    )


class _Workspace:
    """Work arrays for chunks of up to ``rows`` points (allocated once per evaluation)."""

    def __init__(self, rows: int, tables: _Tables) -> None:
        n_v, n_e, n_f = tables.vertices_t.shape[1], tables.n_edges, tables.n_faces
        self.diff = np.empty((rows, 3, n_v))
        self.dist = np.empty((rows, n_v))
        self.ends = np.empty((rows, 2 * n_e))
        self.edge = np.empty((rows, 2, n_e))
        self.weights = np.empty((rows, n_e + n_f))
        self.corner = np.empty((rows, 3 * n_f))
        self.pair = np.empty((rows, 3 * n_f))
        self.face = np.empty((rows, 2, n_f))


def _weights(x: FloatArray, t: _Tables, ws: _Workspace) -> FloatArray:
    """``[L_e | ω_f]`` at the ``(m, 3)`` points ``x``: a view of ``ws.weights``, ``(m, E + F)``."""
    m, n_e, n_f = x.shape[0], t.n_edges, t.n_faces
    diff = np.subtract(t.vertices_t[None], x[:, :, None], out=ws.diff[:m])
    np.multiply(diff, diff, out=diff)
    dist = np.sum(diff, axis=1, out=ws.dist[:m])
    np.sqrt(dist, out=dist)
    ends = np.take(dist, t.edge_ends, axis=1, out=ws.ends[:m])
    a, b = ends[:, :n_e], ends[:, n_e:]
    w = ws.weights[:m]
    sm, sp = ws.edge[:m, 0], ws.edge[:m, 1]
    np.add(a, b, out=sm)
    np.add(sm, t.edge_len, out=sp)
    np.subtract(sm, t.edge_len, out=sm)
    L = w[:, :n_e]
    np.divide(t.edge_len, sm, out=L)
    L *= 2.0
    np.log1p(L, out=L)  # ln((a + b + e)/(a + b - e)), accurate far from the edge
    # r_i·r_j = ((a + b)² - e²)/2 - a b, kept in sm
    np.multiply(sm, sp, out=sm)
    sm *= 0.5
    np.multiply(a, b, out=a)
    np.subtract(sm, a, out=sm)
    corner = np.take(dist, t.face_vertices, axis=1, out=ws.corner[:m])
    pair = np.take(sm, t.face_edges, axis=1, out=ws.pair[:m])
    np.multiply(pair, corner, out=pair)
    den, num = ws.face[:m, 0], ws.face[:m, 1]
    np.multiply(corner[:, :n_f], corner[:, n_f : 2 * n_f], out=den)
    np.multiply(den, corner[:, 2 * n_f :], out=den)
    den += pair[:, :n_f]
    den += pair[:, n_f : 2 * n_f]
    den += pair[:, 2 * n_f :]
    np.matmul(x, t.normals_t, out=num)
    np.subtract(t.triple, num, out=num)
    omega = w[:, n_e:]
    np.arctan2(num, den, out=omega)
    omega *= 2.0
    return w


def _combine(
    x: FloatArray, sums: FloatArray, g: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(U, ∇U, ∇²U)`` from the weighted table sums ``[s, c, M, Σω]`` at points ``x``."""
    c = sums[:, 1:4]
    Mx = np.einsum("nij,nj->ni", sums[:, 4:13].reshape(-1, 3, 3), x)
    U = 0.5 * g * (sums[:, 0] - 2.0 * np.einsum("ni,ni->n", x, c)
                   + np.einsum("ni,ni->n", x, Mx))
    return U, g * (Mx - c), -g * sums[:, 13]


class PolyhedronGravity:
    """Constant-density polyhedron gravity (Werner & Scheeres 1997).

    Parameters
    ----------
    shape : ShapeModel
        Closed outward mesh (metres).
    GM : float, optional
        Gravitational parameter (m³/s²); the density is ``GM / (G · volume)``.
    density : float, optional
        Bulk density (kg/m³) instead of ``GM``.
    chunk : int, optional
        Field points evaluated per vectorised batch; by default about
        ``32768 / edges`` (work arrays that stay in cache).
    """

    def __init__(
        self, shape: ShapeModel, GM: float | None = None, density: float | None = None,
        chunk: int | None = None,
    ) -> None:
        if (GM is None) == (density is None):
            raise InvalidParameterError("give exactly one of GM (m³/s²) or density (kg/m³)")
        volume = shape.volume
        if GM is not None:
            self.GM = positive_float(GM, "GM")
            self.density = self.GM / (G * volume)
        else:
            self.density = positive_float(density, "density")
            self.GM = G * self.density * volume
        self.shape = shape
        self.G_rho = self.GM / volume
        self._tables = _tables(shape)
        self.chunk = (max(1, _CHUNK_ELEMENTS // self._tables.n_edges) if chunk is None
                      else max(1, int(chunk)))

    def _sums(self, p: FloatArray) -> FloatArray:
        """The weighted table sums ``[s, c, M, Σω]`` at ``(N, 3)`` points."""
        n = p.shape[0]
        table_t = self._tables.table_t
        if n == 1:  # one matrix-vector product over contiguous rows
            w = _weights(p, self._tables, _Workspace(1, self._tables))
            return (table_t @ w[0])[None]
        sums = np.empty((n, 14))
        ws = _Workspace(min(n, self.chunk), self._tables)
        for s in range(0, n, self.chunk):
            x = p[s : s + self.chunk]
            np.matmul(_weights(x, self._tables, ws), table_t.T, out=sums[s : s + len(x)])
        return sums

    def evaluate(self, points: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(U, ∇U, ∇²U)`` at ``(N, 3)`` points (m²/s², m/s², 1/s²)."""
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        return _combine(p, self._sums(p), self.G_rho)

    def hessian(self, points: ArrayLike) -> FloatArray:
        """The gravity gradient ``∇∇U`` at ``(N, 3)`` points, shape ``(N, 3, 3)`` (1/s²).

        Werner & Scheeres (1997) eq. 16: ``Gρ Σ_e E_e L_e - Gρ Σ_f F_f ω_f`` — the matrix
        ``M`` of the acceleration ``Gρ (M x - c)`` (the derivative terms of ``L_e`` and
        ``ω_f`` cancel). Finite off the edges; it grows like ``log(1/distance)`` at an edge.
        """
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        return self.G_rho * self._sums(p)[:, 4:13].reshape(-1, 3, 3)

    def potential(self, points: ArrayLike) -> FloatArray:
        """``U`` at ``(N, 3)`` points."""
        return self.evaluate(points)[0]

    def acceleration(self, points: ArrayLike) -> FloatArray:
        """``∇U`` at ``(N, 3)`` points."""
        return self.evaluate(points)[1]

    def laplacian(self, points: ArrayLike) -> FloatArray:
        """``∇²U`` (``-4πGρ`` inside, 0 outside) at ``(N, 3)`` points."""
        return self.evaluate(points)[2]
