"""Map queries through the mesh index against brute force over every triangle.

The references here are written independently of the package: Möller–Trumbore
over all segment × triangle pairs, point–triangle distance as the least of the
plane projection (when it falls inside) and the three edge-segment distances,
and inside/outside as the winding number (total solid angle 4π).
"""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic.sim.plant import ShapeModel
from robust_myopic.sim.plant.mesh_index import MeshIndex

from ..helpers import body_model


@pytest.fixture(scope="module", params=["ellipsoid2", "ellipsoid3", "nolan"])
def body(request) -> ShapeModel:
    return body_model(request.param)


def brute_first_crossing(shape: ShapeModel, a: np.ndarray, b: np.ndarray):
    """First segment crossing any triangle and the least parameter on it (all pairs)."""
    tri = shape.triangles
    best = (None, float("nan"))
    for k in range(len(a)):
        d = b[k] - a[k]
        v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        pvec = np.cross(d, e2)
        det = (e1 * pvec).sum(axis=1)
        ok = np.abs(det) > 1e-14
        inv = 1.0 / np.where(ok, det, 1.0)
        tvec = a[k] - v0
        u = (tvec * pvec).sum(axis=1) * inv
        qvec = np.cross(tvec, e1)
        v = (qvec * d).sum(axis=1) * inv
        t = (qvec * e2).sum(axis=1) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
        if hit.any():
            return k, float(t[hit].min())
    return best


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) * ab).sum(axis=-1) / (ab * ab).sum(axis=-1), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def brute_distance(shape: ShapeModel, points: np.ndarray) -> np.ndarray:
    """Least over faces of: plane distance if the projection is inside, else the edges'."""
    tri = shape.triangles
    n = shape.face_normals
    out = []
    for p in points:
        h = ((p - tri[:, 0]) * n).sum(axis=1)
        proj = p - h[:, None] * n
        inside = np.ones(len(tri), dtype=bool)
        for i in range(3):
            e = tri[:, (i + 1) % 3] - tri[:, i]
            inside &= (np.cross(e, proj - tri[:, i]) * n).sum(axis=1) >= 0
        edges = np.min([segment_distance(p, tri[:, i], tri[:, (i + 1) % 3]) for i in range(3)],
                       axis=0)
        out.append(np.where(inside, np.abs(h), edges).min())
    return np.array(out)


def descending_paths(shape: ShapeModel, rng, count: int, segments: int = 240):
    """Quadratic paths from 10–300 m above random faces, falling towards (and often through)."""
    faces = rng.integers(0, shape.faces.shape[0], size=count)
    centers = shape.triangles[faces].mean(axis=1)
    n = shape.face_normals[faces]
    for k in range(count):
        p0 = centers[k] + rng.uniform(10, 300) * n[k]
        v0 = rng.normal(size=3) * 0.3 - 0.5 * n[k]
        acc = rng.normal(size=3) * 2e-3
        s = np.linspace(0.0, 300.0, segments + 1)[:, None]
        yield p0 + v0 * s + 0.5 * acc * s * s


def test_first_intersection_is_the_brute_force_first_crossing(body):
    rng = np.random.default_rng(11)
    found = 0
    for path in descending_paths(body, rng, 30):
        want = brute_first_crossing(body, path[:-1], path[1:])
        index, frac, point = body.first_intersection(path[:-1], path[1:])
        assert index == want[0]
        if index is not None:
            found += 1
            assert frac == pytest.approx(want[1], abs=1e-9)
            np.testing.assert_allclose(point, path[index] + frac * (path[index + 1] - path[index]))
    assert found >= 5  # the paths do cross


def test_short_and_long_segments_and_misses(body):
    rng = np.random.default_rng(12)
    scale = float(np.abs(body.vertices).max())
    # long random chords (split into pieces by the index), short random segments anywhere
    a = rng.normal(size=(40, 3)) * scale
    b = rng.normal(size=(40, 3)) * scale
    for k in range(40):
        want = brute_first_crossing(body, a[k : k + 1], b[k : k + 1])
        got = body.first_intersection(a[k : k + 1], b[k : k + 1])
        assert got[0] == want[0] and (got[0] is None or got[1] == pytest.approx(want[1], abs=1e-9))
    short = a[:, None] + rng.normal(size=(40, 8, 3))
    for k in range(40):
        want = brute_first_crossing(body, short[k, :-1], short[k, 1:])
        got = body.first_intersection(short[k, :-1], short[k, 1:])
        assert got[0] == want[0]
    far = np.full((3, 3), 10 * scale)
    assert body.first_intersection(far, far + 1.0) == (None, pytest.approx(np.nan, nan_ok=True),
                                                       None)


def test_segments_just_beside_vertices_and_edges_are_found(body):
    # 1 µm beside a vertex or an edge midpoint (exactly through one, either answer is rounding)
    rng = np.random.default_rng(13)
    verts = body.vertices[rng.integers(0, body.vertices.shape[0], 10)]
    edges = body.vertices[body.edges[rng.integers(0, body.edges.shape[0], 10)]].mean(axis=1)
    for target in np.concatenate([verts, edges]) + rng.normal(size=(20, 3)) * 1e-6:
        start, end = target * 1.2, target * 0.8
        want = brute_first_crossing(body, start[None], end[None])
        got = body.first_intersection(start[None], end[None])
        assert got[0] == want[0] == 0 and got[1] == pytest.approx(want[1], abs=1e-9)


def test_surface_distance_is_the_brute_force_distance(body):
    rng = np.random.default_rng(14)
    faces = rng.integers(0, body.faces.shape[0], size=40)
    base = body.triangles[faces].mean(axis=1)
    points = np.concatenate([
        base + rng.normal(size=(40, 3)) * 5.0,
        body.vertices[:10] * rng.uniform(0.5, 3.0, size=(10, 1)),
        rng.normal(size=(10, 3)) * 2e3,
        [[0.0, 0.0, 0.0]],
    ])
    np.testing.assert_allclose(body.surface_distance(points), brute_distance(body, points),
                               rtol=1e-9, atol=1e-9)


def test_contains_is_the_winding_number(body):
    rng = np.random.default_rng(15)
    faces = rng.integers(0, body.faces.shape[0], size=60)
    base = body.triangles[faces].mean(axis=1)
    near_vertex = body.vertices[rng.integers(0, body.vertices.shape[0], 40)]
    edge_mid = body.vertices[body.edges[rng.integers(0, body.edges.shape[0], 40)]].mean(axis=1)
    points = np.concatenate([
        base + rng.normal(size=(60, 3)) * 3.0,
        near_vertex + rng.normal(size=(40, 3)) * 0.5,  # closest feature: often a vertex
        edge_mid + rng.normal(size=(40, 3)) * 0.5,  # or an edge
        rng.normal(size=(20, 3)) * 300.0,
    ])
    winding = body.solid_angles(points).sum(axis=1) / (4 * np.pi)
    clear = np.abs(winding - np.round(winding)) < 1e-6  # no point on the surface itself
    assert clear.all()
    np.testing.assert_array_equal(body.contains(points), winding > 0.5)
    assert body.contains(points).any() and not body.contains(points).all()


def test_ray_surface_point_is_the_outermost_crossing(body):
    rng = np.random.default_rng(16)
    for direction in rng.normal(size=(10, 3)):
        point = body.ray_surface_point(direction)
        assert body.surface_distance(point[None])[0] < 1e-9
        u = direction / np.linalg.norm(direction)
        beyond = point + u * 1e-6
        far = point + u * 1e4
        assert brute_first_crossing(body, beyond[None], far[None])[0] is None


def test_a_small_mesh_and_explicit_cells():
    cube_v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    tetra = ShapeModel(cube_v[[0, 4, 2, 1]], [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    for cell in (0.05, 0.3, 10.0):
        index = MeshIndex(tetra.vertices, tetra.faces, tetra.edges, tetra.edge_faces, cell=cell)
        a = np.array([[0.2, 0.2, 2.0], [0.2, 0.2, 1.0]])
        b = np.array([[0.2, 0.2, 1.0], [0.2, 0.2, -1.0]])
        first, t = index.first_intersection(a, b)  # the slanted face x + y + z = 1 at z = 0.6
        assert first == 1 and t == pytest.approx(0.2)
        np.testing.assert_array_equal(index.contains(np.array([[0.1, 0.1, 0.1], [1, 1, 1.0]])),
                                      [True, False])
    # beside the sharp edge (1,0,0)-(0,1,0), whose faces' normals are 125° apart: closest to the
    # edge, and outside although each point is behind the plane of one of the two faces
    q = np.array([0.5, 0.5, 0.0])
    n_slant, n_bottom = np.ones(3) / np.sqrt(3.0), np.array([0.0, 0.0, -1.0])
    outside = q + 1e-2 * np.array([n_slant, n_bottom, (n_slant + n_bottom) / 2])
    inside = q + 1e-2 * np.array([-n_slant - n_bottom, [-1.0, -1.0, 0.5]])
    winding = tetra.solid_angles(np.concatenate([outside, inside])).sum(axis=1) / (4 * np.pi)
    np.testing.assert_allclose(winding, [0, 0, 0, 1, 1], atol=1e-9)
    np.testing.assert_array_equal(tetra.contains(outside), False)
    np.testing.assert_array_equal(tetra.contains(inside), True)


def test_signed_distance_is_the_distance_signed_by_the_inside_test():
    from robust_myopic.sim.plant import ellipsoid_mesh

    shape = ellipsoid_mesh((300.0, 250.0, 200.0), subdivisions=3)
    pts = np.random.default_rng(5).uniform(-400.0, 400.0, (300, 3))
    sd = shape.signed_distance(pts)
    dist, inside = shape.surface_distance(pts), shape.contains(pts)
    np.testing.assert_allclose(np.abs(sd), dist, rtol=0, atol=1e-12)
    assert np.array_equal(sd < 0, inside) and inside.any() and (~inside).any()
