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
"""

from __future__ import annotations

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
        Field points evaluated per vectorised batch.
    """

    def __init__(
        self, shape: ShapeModel, GM: float | None = None, density: float | None = None,
        chunk: int = 128,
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
        self.chunk = int(chunk)
        V = shape.vertices
        tri = shape.triangles
        self._face_vertex = tri[:, 0]
        self._tri = tri
        self._n_f = shape.face_normals
        i, j = shape.edges[:, 0], shape.edges[:, 1]
        self._edge_i = V[i]
        self._edge_j = V[j]
        self._edge_len = np.linalg.norm(V[j] - V[i], axis=1)
        fa, fb = shape.edge_faces[:, 0], shape.edge_faces[:, 1]
        n_a, n_b = self._n_f[fa], self._n_f[fb]
        d = V[j] - V[i]  # direction of the edge in face A's winding; reversed in face B
        e_a = np.cross(d, n_a)
        e_b = np.cross(-d, n_b)
        e_a /= np.linalg.norm(e_a, axis=1, keepdims=True)
        e_b /= np.linalg.norm(e_b, axis=1, keepdims=True)
        self._n_a, self._n_b, self._e_a, self._e_b = n_a, n_b, e_a, e_b

    def evaluate(self, points: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(U, ∇U, ∇²U)`` at ``(N, 3)`` points (m²/s², m/s², 1/s²)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        U = np.empty(p.shape[0])
        acc = np.empty((p.shape[0], 3))
        lap = np.empty(p.shape[0])
        for s in range(0, p.shape[0], self.chunk):
            U[s : s + self.chunk], acc[s : s + self.chunk], lap[s : s + self.chunk] = (
                self._evaluate(p[s : s + self.chunk])
            )
        return U, acc, lap

    def _evaluate(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        # edges
        r_e = self._edge_i[None] - x[:, None, :]  # (N, E, 3)
        a = np.linalg.norm(r_e, axis=-1)
        b = np.linalg.norm(self._edge_j[None] - x[:, None, :], axis=-1)
        e = self._edge_len[None]
        L = np.log1p(2.0 * e / (a + b - e))
        ra = np.einsum("nei,ei->ne", r_e, self._n_a)
        rea = np.einsum("nei,ei->ne", r_e, self._e_a)
        rb = np.einsum("nei,ei->ne", r_e, self._n_b)
        reb = np.einsum("nei,ei->ne", r_e, self._e_b)
        edge_quad = (ra * rea + rb * reb) * L  # r_eᵀ E_e r_e L_e
        edge_vec = (self._n_a[None] * (rea * L)[..., None]
                    + self._n_b[None] * (reb * L)[..., None])  # E_e r_e L_e
        # faces
        rel = self._tri[None] - x[:, None, None, :]  # (N, F, 3, 3)
        r1, r2, r3 = rel[:, :, 0], rel[:, :, 1], rel[:, :, 2]
        n1, n2, n3 = (np.linalg.norm(v, axis=-1) for v in (r1, r2, r3))
        num = np.einsum("nfi,nfi->nf", r1, np.cross(r2, r3))
        den = (n1 * n2 * n3 + n1 * np.einsum("nfi,nfi->nf", r2, r3)
               + n2 * np.einsum("nfi,nfi->nf", r3, r1) + n3 * np.einsum("nfi,nfi->nf", r1, r2))
        omega = 2.0 * np.arctan2(num, den)
        rn = np.einsum("nfi,fi->nf", r1, self._n_f)  # n_f·r_f
        face_quad = rn * rn * omega
        face_vec = self._n_f[None] * (rn * omega)[..., None]
        g = self.G_rho
        U = 0.5 * g * (edge_quad.sum(axis=1) - face_quad.sum(axis=1))
        acc = -g * edge_vec.sum(axis=1) + g * face_vec.sum(axis=1)
        lap = -g * omega.sum(axis=1)
        return U, acc, lap

    def potential(self, points: ArrayLike) -> FloatArray:
        """``U`` at ``(N, 3)`` points."""
        return self.evaluate(points)[0]

    def acceleration(self, points: ArrayLike) -> FloatArray:
        """``∇U`` at ``(N, 3)`` points."""
        return self.evaluate(points)[1]

    def laplacian(self, points: ArrayLike) -> FloatArray:
        """``∇²U`` (``-4πGρ`` inside, 0 outside) at ``(N, 3)`` points."""
        return self.evaluate(points)[2]
