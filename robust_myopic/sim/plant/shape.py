"""Closed triangle meshes of small bodies: loading, checks, geometry (truth side).

A :class:`ShapeModel` holds vertices in metres and 0-based triangular faces
with outward (counter-clockwise) winding. Construction checks that the mesh is
a closed, consistently wound, outward-oriented triangulated surface of genus 0
(``V - E + F = 2``) and raises :class:`~robust_myopic.errors.MeshError`
otherwise. :func:`load_obj` reads Wavefront OBJ files in km or m;
:func:`ellipsoid_mesh` generates the package's default body (a triaxial
ellipsoid with Bennu's size), so nothing third-party is needed to run.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..._validate import FloatArray, positive_float, positive_int
from ...errors import InvalidParameterError, MeshError
from .mesh_index import MeshIndex

__all__ = ["BENNU_SEMI_AXES_M", "ShapeModel", "ellipsoid_mesh", "load_obj"]

#: Semi-axes (m) of the default body: Bennu's mean extents (Nolan et al. 2013: 565 x 535 x 508 m).
BENNU_SEMI_AXES_M = (282.5, 267.5, 254.0)

_UNITS = {"km": 1000.0, "m": 1.0}


@dataclass(frozen=True, eq=False)
class ShapeModel:
    """A closed, outward-oriented triangle mesh (metres).

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
    faces : array_like of int, shape (F, 3)
        0-based vertex indices, counter-clockwise seen from outside.
    name : str, optional

    Raises
    ------
    MeshError
        If the faces are not triangles, indices are out of range, the surface
        is open or not genus 0, the winding is inconsistent, or the normals
        point inward.
    """

    vertices: FloatArray
    faces: np.ndarray
    name: str
    edges: np.ndarray
    edge_faces: np.ndarray

    def __init__(self, vertices: ArrayLike, faces: ArrayLike, name: str = "mesh") -> None:
        V = np.asarray(vertices, dtype=float)
        F = np.asarray(faces)
        if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] < 4:
            raise MeshError(f"vertices must have shape (V >= 4, 3), got {V.shape}")
        if not np.all(np.isfinite(V)):
            raise MeshError("mesh vertices contain NaN or inf")
        if F.ndim != 2 or F.shape[1] != 3:
            raise MeshError(
                f"faces must be triangles (shape (F, 3)), got shape {F.shape}; "
                "triangulate polygons before loading"
            )
        if not np.issubdtype(F.dtype, np.integer):
            raise MeshError("face indices must be integers")
        if F.min() < 0 or F.max() >= V.shape[0]:
            raise MeshError(
                f"face indices must lie in [0, {V.shape[0] - 1}], got [{F.min()}, {F.max()}]"
            )
        if np.any((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])):
            raise MeshError("a face repeats a vertex (degenerate triangle)")
        F = F.astype(np.int64)
        directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
        owner = np.concatenate([np.arange(F.shape[0])] * 3)
        key = directed[:, 0] * V.shape[0] + directed[:, 1]
        if np.unique(key).size != key.size:
            raise MeshError("inconsistent winding: a directed edge appears twice "
                            "(flip the offending faces so every edge is traversed both ways)")
        rev = directed[:, 1] * V.shape[0] + directed[:, 0]
        order = np.argsort(key)
        pos = np.searchsorted(key[order], rev)
        pos = np.minimum(pos, key.size - 1)
        match = key[order][pos] == rev
        if not np.all(match):
            raise MeshError(
                f"the mesh is open: {int((~match).sum())} directed edge(s) have no opposite "
                "edge (holes or boundary)"
            )
        lower = directed[:, 0] < directed[:, 1]
        edges = directed[lower]
        face_a = owner[lower]
        face_b = owner[order[pos[lower]]]
        n_v = np.unique(F).size
        chi = n_v - edges.shape[0] + F.shape[0]
        if chi != 2:
            raise MeshError(f"the mesh is not a closed genus-0 surface: V - E + F = {chi}, not 2")
        object.__setattr__(self, "vertices", V)
        object.__setattr__(self, "faces", F)
        object.__setattr__(self, "name", str(name))
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "edge_faces", np.stack([face_a, face_b], axis=1))
        if self.volume <= 0:
            raise MeshError(
                "face normals point inward (negative enclosed volume); reverse the winding"
            )

    # -- geometry -----------------------------------------------------------------------------
    @property
    def triangles(self) -> FloatArray:
        """Vertex coordinates of every face, shape ``(F, 3, 3)``."""
        return self.vertices[self.faces]

    @property
    def face_normals(self) -> FloatArray:
        """Outward unit normals, shape ``(F, 3)``."""
        t = self.triangles
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    @property
    def face_areas(self) -> FloatArray:
        """Face areas (m²)."""
        t = self.triangles
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    @property
    def volume(self) -> float:
        """Enclosed volume (m³), positive for outward normals."""
        t = self.triangles
        return float(np.einsum("fi,fi->f", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)

    @property
    def centroid(self) -> FloatArray:
        """Centre of the enclosed volume (constant density)."""
        t = self.triangles
        vol = np.einsum("fi,fi->f", t[:, 0], np.cross(t[:, 1], t[:, 2])) / 6.0
        return (vol[:, None] * t.sum(axis=1) / 4.0).sum(axis=0) / vol.sum()

    def solid_angles(self, points: ArrayLike) -> FloatArray:
        """Signed solid angle of every face seen from each point, shape ``(N, F)``."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        r = self.triangles[None, :, :, :] - p[:, None, None, :]  # (N, F, 3, 3)
        r1, r2, r3 = r[:, :, 0], r[:, :, 1], r[:, :, 2]
        n1, n2, n3 = (np.linalg.norm(x, axis=-1) for x in (r1, r2, r3))
        num = np.einsum("nfi,nfi->nf", r1, np.cross(r2, r3))
        den = (n1 * n2 * n3 + n1 * np.einsum("nfi,nfi->nf", r2, r3)
               + n2 * np.einsum("nfi,nfi->nf", r3, r1) + n3 * np.einsum("nfi,nfi->nf", r1, r2))
        return 2.0 * np.arctan2(num, den)

    @cached_property
    def index(self) -> MeshIndex:
        """The mesh's spatial index (uniform grid and k-d trees), built on first use."""
        return MeshIndex(self.vertices, self.faces, self.edges, self.edge_faces)

    def contains(self, points: ArrayLike, chunk: int = 256) -> np.ndarray:
        """Is each point inside the body.

        The sign of ``(p - q)·N`` at the closest surface point ``q`` with the
        angle-weighted pseudonormal ``N`` there (equal to the winding-number
        test, total solid angle 4π, for this closed outward mesh); ``chunk``
        points at a time.
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.zeros(p.shape[0], dtype=bool)
        for s in range(0, p.shape[0], max(1, chunk)):
            out[s : s + chunk] = self.index.contains(p[s : s + chunk])
        return out

    def surface_distance(self, points: ArrayLike, chunk: int = 64) -> FloatArray:
        """Unsigned distance of each point to the surface (exact point–triangle distance).

        Only the faces that can be nearest are tested (:class:`MeshIndex`);
        ``chunk`` points at a time.
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty(p.shape[0])
        for s in range(0, p.shape[0], max(1, chunk)):
            out[s : s + chunk] = self.index.closest(p[s : s + chunk])[0]
        return out

    def signed_distance(self, points: ArrayLike, chunk: int = 256) -> FloatArray:
        """Distance of each point to the surface, negative inside (:meth:`surface_distance`
        signed as :meth:`contains` decides, one closest-point query per point)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty(p.shape[0])
        for s in range(0, p.shape[0], max(1, chunk)):
            out[s : s + chunk] = self.index.signed_distance(p[s : s + chunk])
        return out

    def first_intersection(
        self, start: ArrayLike, end: ArrayLike, chunk: int = 256
    ) -> tuple[int | None, float, FloatArray | None]:
        """First segment of a polyline ``start[i] -> end[i]`` that crosses the surface.

        Returns ``(segment index, parameter in [0, 1], point)`` or ``(None, nan, None)``.
        Möller–Trumbore on the segment–triangle pairs that share a cell of the
        index's grid (the same first segment and parameter as testing every
        triangle); ``chunk`` segments at a time, stopping at the first crossing.
        """
        a = np.atleast_2d(np.asarray(start, dtype=float))
        b = np.atleast_2d(np.asarray(end, dtype=float))
        step = max(1, chunk)
        for s in range(0, a.shape[0], step):
            index, param = self.index.first_intersection(a[s : s + step], b[s : s + step])
            if index is not None:
                return s + index, param, a[s + index] + param * (b[s + index] - a[s + index])
        return None, float("nan"), None

    def ray_surface_point(
        self, direction: ArrayLike, origin: ArrayLike | None = None
    ) -> FloatArray:
        """Outermost intersection of the ray ``origin + t·direction`` (t > 0) with the surface."""
        o = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
        d = np.asarray(direction, dtype=float)
        d = d / np.linalg.norm(d)
        far = o + d * 10.0 * float(np.abs(self.vertices).max() + np.linalg.norm(o))
        index, _, point = self.first_intersection(far[None], o[None])
        if index is None or point is None:
            raise MeshError("the ray from the origin does not meet the surface")
        return point

    def local_normal(self, point: ArrayLike, radius: float = 10.0) -> FloatArray:
        """Area-weighted outward normal of the faces within ``radius`` of ``point``."""
        p = np.asarray(point, dtype=float)
        centers = self.triangles.mean(axis=1)
        near = np.linalg.norm(centers - p, axis=1) <= positive_float(radius, "radius")
        if not np.any(near):
            near = np.zeros(centers.shape[0], dtype=bool)
            near[np.argmin(np.linalg.norm(centers - p, axis=1))] = True
        n = (self.face_normals[near] * self.face_areas[near, None]).sum(axis=0)
        return n / np.linalg.norm(n)


def load_obj(path: str | os.PathLike[str], units: str) -> ShapeModel:
    """Load a Wavefront OBJ triangle mesh.

    Parameters
    ----------
    path : path-like
        The ``.obj`` file (``v x y z`` and ``f i j k`` lines, 1-based indices;
        ``i/j/k``-style face entries are accepted, texture/normal indices ignored).
    units : {"km", "m"}
        Units of the vertex coordinates (stated by the caller).

    Raises
    ------
    InvalidParameterError
        Unknown ``units``.
    MeshError
        Unreadable file, malformed lines, non-triangular faces, or a mesh that
        fails :class:`ShapeModel`'s checks.
    """
    if units not in _UNITS:
        raise InvalidParameterError(f"unknown shape units {units!r}; valid units are ['km', 'm']")
    file = Path(path)
    try:
        text = file.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise MeshError(f"cannot read shape file {str(file)!r}: {exc}") from exc
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            if parts[0] == "v":
                verts.append([float(x) for x in parts[1:4]])
                if len(parts) < 4:
                    raise ValueError("a vertex needs three coordinates")
            elif parts[0] == "f":
                idx = [int(x.split("/")[0]) for x in parts[1:]]
                if len(idx) != 3:
                    raise MeshError(
                        f"{file.name}:{number}: face with {len(idx)} vertices; only triangles "
                        "are supported (triangulate the mesh)"
                    )
                faces.append(idx)
        except ValueError as exc:
            raise MeshError(f"{file.name}:{number}: malformed line {line!r} ({exc})") from exc
    if not verts or not faces:
        raise MeshError(f"{file.name}: no vertices or no faces found")
    F = np.array(faces, dtype=np.int64)
    if F.min() < 1:
        raise MeshError(f"{file.name}: OBJ face indices are 1-based; found index {F.min()}")
    return ShapeModel(np.array(verts) * _UNITS[units], F - 1, name=file.stem)


def _midpoint(V: list[FloatArray], cache: dict[tuple[int, int], int], i: int, j: int) -> int:
    """Index of the unit-sphere midpoint of edge (i, j), created once."""
    key = (min(i, j), max(i, j))
    if key not in cache:
        m = V[i] + V[j]
        V.append(m / np.linalg.norm(m))
        cache[key] = len(V) - 1
    return cache[key]


def ellipsoid_mesh(
    semi_axes: tuple[float, float, float] = BENNU_SEMI_AXES_M, subdivisions: int = 4,
    name: str = "ellipsoid",
) -> ShapeModel:
    """A triaxial ellipsoid mesh from a subdivided icosahedron (outward winding).

    ``subdivisions = 4`` gives 2562 vertices and 5120 faces; 3 gives 642 and 1280.
    """
    axes = np.array([positive_float(a, "semi_axes") for a in semi_axes])
    levels = positive_int(subdivisions, "subdivisions", minimum=0)
    t = (1.0 + np.sqrt(5.0)) / 2.0
    verts = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
             [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    faces = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
             [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
             [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    V = [np.array(v, dtype=float) / np.linalg.norm(v) for v in verts]
    for _ in range(levels):
        cache: dict[tuple[int, int], int] = {}
        new = []
        for a, b, c in faces:
            ab, bc, ca = (_midpoint(V, cache, i, j) for i, j in ((a, b), (b, c), (c, a)))
            new += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = new
    return ShapeModel(np.array(V) * axes, np.array(faces, dtype=np.int64), name=name)
