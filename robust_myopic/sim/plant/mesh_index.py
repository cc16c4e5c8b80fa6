"""Spatial index of a closed triangle mesh for the map queries of :class:`~.shape.ShapeModel`.

* :class:`MeshIndex` bins the triangles into a uniform grid of cubic cells
  (each triangle in every cell its padded bounding box meets). A segment's
  candidates are the triangles of the cells its bounding box meets (segments
  longer than a cell are split into pieces first); the exact test on the
  candidate pairs is the same vectorised Möller–Trumbore as before, so the
  first crossing of a polyline and its parameter are those of the brute-force
  test over every triangle.
* Distances: the nearest vertex bounds the distance from above; only faces
  whose bounding ball comes within that bound are tested exactly
  (point–triangle distance, Ericson 5.1.5), found with a k-d tree of the face
  centres.
* Inside/outside: the sign of ``(p - q)·N`` at the closest surface point ``q``
  with the angle-weighted pseudonormal ``N`` of the feature (face, edge or
  vertex) holding it (Bærentzen & Aanæs 2005), exact for closed, consistently
  wound meshes.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..._validate import FloatArray

__all__ = ["MeshIndex", "closest_points", "segment_hits"]

#: Determinants below this are parallel segment and triangle (no crossing), as before.
_DET_TOL = 1e-14


def segment_hits(
    a: FloatArray, d: FloatArray, v0: FloatArray, e1: FloatArray, e2: FloatArray
) -> tuple[np.ndarray, FloatArray]:
    """Möller–Trumbore for pairs: segment ``a + t d`` (t in [0, 1]) against triangle ``v0, e1, e2``.

    All arguments broadcast to ``(..., 3)``. Returns ``(hit, t)``; ``t`` is
    meaningful where ``hit``.
    """
    h = np.cross(d, e2)
    det = np.einsum("...i,...i->...", e1, h)
    ok = np.abs(det) > _DET_TOL
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = a - v0
    u = inv * np.einsum("...i,...i->...", s, h)
    q = np.cross(s, e1)
    v = inv * np.einsum("...i,...i->...", d, q)
    t = inv * np.einsum("...i,...i->...", e2, q)
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
    return hit, t


def closest_points(
    p: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray
) -> tuple[FloatArray, np.ndarray]:
    """Closest point of triangle ``abc`` to ``p`` and its region, broadcasting over ``(..., 3)``.

    Regions: 0 the face, 1/2/3 the vertices a/b/c, 4/5/6 the edges ab/ac/bc
    (Ericson, *Real-Time Collision Detection*, 5.1.5).
    """
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    dot = np.einsum
    d1, d2 = dot("...i,...i->...", ab, ap), dot("...i,...i->...", ac, ap)
    d3, d4 = dot("...i,...i->...", ab, bp), dot("...i,...i->...", ac, bp)
    d5, d6 = dot("...i,...i->...", ab, cp), dot("...i,...i->...", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    closest = a + ab * v[..., None] + ac * w[..., None]
    region = np.zeros(closest.shape[:-1], dtype=np.int8)
    # the later assignments win, in Ericson's order of precedence
    cases = (
        ((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), 6, lambda: b + (c - b) * t_bc[..., None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), 5, lambda: a + ac * t_ac[..., None]),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), 4, lambda: a + ab * t_ab[..., None]),
        ((d6 >= 0) & (d5 <= d6), 3, lambda: np.broadcast_to(c, closest.shape)),
        ((d3 >= 0) & (d4 <= d3), 2, lambda: np.broadcast_to(b, closest.shape)),
        ((d1 <= 0) & (d2 <= 0), 1, lambda: np.broadcast_to(a, closest.shape)),
    )
    for mask, code, point in cases:
        if np.any(mask):
            closest = np.where(mask[..., None], point(), closest)
            region[mask] = code
    return closest, region


def _expand(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(owner, index)`` pairs: ``starts[k] + 0 … counts[k] - 1`` for every ``k``."""
    total = int(counts.sum())
    owner = np.repeat(np.arange(counts.size), counts)
    offset = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, np.repeat(starts, counts) + offset


class MeshIndex:
    """Uniform-grid and k-d tree index of a closed mesh's triangles.

    Parameters
    ----------
    vertices : ndarray, shape (V, 3)
    faces : ndarray of int, shape (F, 3)
    edges : ndarray of int, shape (E, 2)
        Unique edges (as in :class:`~.shape.ShapeModel`).
    edge_faces : ndarray of int, shape (E, 2)
        The two faces at each edge.
    cell : float, optional
        Grid cell size (m); by default the median largest extent of a triangle
        (measured on polylines of predicted landing paths: ~10 triangles per
        non-empty cell).
    """

    def __init__(self, vertices: FloatArray, faces: np.ndarray, edges: np.ndarray,
                 edge_faces: np.ndarray, cell: float | None = None) -> None:
        tri = vertices[faces]
        self.v0 = tri[:, 0]
        self.e1 = tri[:, 1] - tri[:, 0]
        self.e2 = tri[:, 2] - tri[:, 0]
        self.faces = faces
        self.vertices = vertices
        lo, hi = tri.min(axis=1), tri.max(axis=1)
        span = float(np.max(hi.max(axis=0) - lo.min(axis=0)))
        self.pad = 1e-9 * span
        self.cell = float(cell) if cell else float(np.median((hi - lo).max(axis=1)))
        self.origin = lo.min(axis=0) - self.pad
        self.shape = np.floor((hi.max(axis=0) + self.pad - self.origin) / self.cell).astype(
            np.int64) + 1
        ilo, ihi = self._cells(lo - self.pad), self._cells(hi + self.pad)
        owner, keys = self._box_keys(ilo, ihi)
        order = np.argsort(keys, kind="stable")
        self.cell_keys, first, counts = np.unique(keys[order], return_index=True,
                                                  return_counts=True)
        self.cell_start, self.cell_count, self.cell_tris = first, counts, owner[order]
        self._distance_tables(tri, edges, edge_faces)

    def _distance_tables(self, tri: FloatArray, edges: np.ndarray,
                         edge_faces: np.ndarray) -> None:
        """k-d trees and the pseudonormals of faces, edges and vertices."""
        n = np.cross(self.e1, self.e2)
        self.normals = n / np.linalg.norm(n, axis=1, keepdims=True)
        centers = tri.mean(axis=1)
        self.face_radius = np.linalg.norm(tri - centers[:, None], axis=2).max(axis=1)
        self.center_tree = cKDTree(centers)
        self.vertex_tree = cKDTree(self.vertices)
        edge_normal = self.normals[edge_faces[:, 0]] + self.normals[edge_faces[:, 1]]
        n_v = self.vertices.shape[0]
        self._edge_key = np.minimum(edges[:, 0], edges[:, 1]) * n_v + np.maximum(
            edges[:, 0], edges[:, 1])
        self._edge_order = np.argsort(self._edge_key)
        self.edge_normals = edge_normal
        vertex_normal = np.zeros_like(self.vertices)
        for k in range(3):
            u = tri[:, (k + 1) % 3] - tri[:, k]
            w = tri[:, (k + 2) % 3] - tri[:, k]
            cos = np.einsum("fi,fi->f", u, w) / (np.linalg.norm(u, axis=1)
                                                   * np.linalg.norm(w, axis=1))
            angle = np.arccos(np.clip(cos, -1.0, 1.0))
            np.add.at(vertex_normal, self.faces[:, k], angle[:, None] * self.normals)
        self.vertex_normals = vertex_normal

    # -- grid -----------------------------------------------------------------------------------
    def _cells(self, points: FloatArray) -> np.ndarray:
        """Integer cell coordinates of points, clipped to the grid."""
        idx = np.floor((points - self.origin) / self.cell).astype(np.int64)
        return np.clip(idx, 0, self.shape - 1)

    def _box_keys(self, ilo: np.ndarray, ihi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(owner, cell key)`` for every cell of the boxes ``[ilo, ihi]`` (inclusive)."""
        ext = ihi - ilo + 1
        owner, flat = _expand(np.zeros(len(ext), dtype=np.int64), ext.prod(axis=1))
        ex, ey = ext[owner, 0], ext[owner, 1]
        ix = ilo[owner, 0] + flat % ex
        iy = ilo[owner, 1] + (flat // ex) % ey
        iz = ilo[owner, 2] + flat // (ex * ey)
        return owner, ix + self.shape[0] * (iy + self.shape[1] * iz)

    def candidates(self, a: FloatArray, b: FloatArray) -> tuple[np.ndarray, np.ndarray]:
        """``(segment, triangle)`` pairs whose cells overlap (a superset of the crossings)."""
        d = b - a
        pieces = np.maximum(1, np.ceil(np.abs(d).max(axis=1) / self.cell)).astype(np.int64)
        seg, step = _expand(np.zeros(len(a), dtype=np.int64), pieces)
        frac = 1.0 / pieces[seg]
        p0 = a[seg] + d[seg] * (step * frac)[:, None]
        p1 = a[seg] + d[seg] * np.minimum((step + 1) * frac, 1.0)[:, None]
        lo, hi = np.minimum(p0, p1) - self.pad, np.maximum(p0, p1) + self.pad
        grid_hi = self.origin + self.shape * self.cell
        inside = np.all((hi >= self.origin) & (lo <= grid_hi), axis=1)
        seg, lo, hi = seg[inside], lo[inside], hi[inside]
        owner, keys = self._box_keys(self._cells(lo), self._cells(hi))
        pos = np.minimum(np.searchsorted(self.cell_keys, keys), self.cell_keys.size - 1)
        found = self.cell_keys[pos] == keys
        owner, pos = owner[found], pos[found]
        which, slot = _expand(self.cell_start[pos], self.cell_count[pos])
        return seg[owner[which]], self.cell_tris[slot]

    def first_intersection(self, a: FloatArray, b: FloatArray) -> tuple[int | None, float]:
        """First segment ``a[i] -> b[i]`` crossing a triangle and the least parameter on it."""
        seg, tri = self.candidates(a, b)
        if seg.size == 0:
            return None, float("nan")
        hit, t = segment_hits(a[seg], b[seg] - a[seg], self.v0[tri], self.e1[tri], self.e2[tri])
        if not np.any(hit):
            return None, float("nan")
        seg, t = seg[hit], t[hit]
        first = int(seg.min())
        return first, float(t[seg == first].min())

    # -- distances ------------------------------------------------------------------------------
    def closest(self, points: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray,
                                                   np.ndarray]:
        """Distance, closest point, face and region of the closest feature for each point."""
        upper, _ = self.vertex_tree.query(points)
        reach = upper + self.face_radius.max() + self.pad
        lists = self.center_tree.query_ball_point(points, reach)
        counts = np.array([len(x) for x in lists], dtype=np.int64)
        owner = np.repeat(np.arange(len(points)), counts)
        face = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])
        q, region = closest_points(points[owner], self.v0[face], self.v0[face] + self.e1[face],
                                   self.v0[face] + self.e2[face])
        dist = np.linalg.norm(points[owner] - q, axis=1)
        order = np.lexsort((dist, owner))
        best = order[np.searchsorted(owner[order], np.arange(len(points)))]
        return dist[best], q[best], face[best], region[best]

    def pseudonormals(self, face: np.ndarray, region: np.ndarray) -> FloatArray:
        """Angle-weighted pseudonormal of the feature (face, edge, vertex) of closest points."""
        out = self.normals[face].copy()
        corner = {1: 0, 2: 1, 3: 2}
        for code, k in corner.items():
            m = region == code
            out[m] = self.vertex_normals[self.faces[face[m], k]]
        for code, (i, j) in {4: (0, 1), 5: (0, 2), 6: (1, 2)}.items():
            m = region == code
            p, q = self.faces[face[m], i], self.faces[face[m], j]
            key = np.minimum(p, q) * self.vertices.shape[0] + np.maximum(p, q)
            edge = self._edge_order[np.searchsorted(self._edge_key[self._edge_order], key)]
            out[m] = self.edge_normals[edge]
        return out

    def contains(self, points: FloatArray) -> np.ndarray:
        """Inside the closed surface: ``(p - q)·N < 0`` at the closest point ``q``."""
        _, q, face, region = self.closest(points)
        normal = self.pseudonormals(face, region)
        return np.einsum("ni,ni->n", points - q, normal) < 0.0

    def signed_distance(self, points: FloatArray) -> FloatArray:
        """Distance to the surface, negative inside (one closest-point query per point)."""
        dist, q, face, region = self.closest(points)
        normal = self.pseudonormals(face, region)
        inside = np.einsum("ni,ni->n", points - q, normal) < 0.0
        return np.where(inside, -dist, dist)
