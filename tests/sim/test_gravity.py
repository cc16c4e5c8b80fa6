"""The table-driven polyhedron gravity against independent evaluations.

* a reference copy of the per-edge / per-face Werner & Scheeres formula the
  package used before the dyads were tabled (kept here, not in the package);
* ESA's polyhedral-gravity (marked ``extras``; skips when it is not installed) —
  the package's only cross-check against it;
* single-point against batched evaluation and any chunk size.

Speed is measured by ``robust-myopic bench``, not here.
"""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic.sim.plant import (
    BENNU_GM,
    PolyhedronGravity,
    ShapeModel,
    ellipsoid_mesh,
)

from ..helpers import body_model


def reference_gravity(shape: ShapeModel, G_rho: float, x: np.ndarray):
    """``(U, ∇U, ∇²U)`` summed edge by edge and face by face (Werner & Scheeres 1997)."""
    V = shape.vertices
    i, j = shape.edges[:, 0], shape.edges[:, 1]
    n_f = shape.face_normals
    n_a, n_b = n_f[shape.edge_faces[:, 0]], n_f[shape.edge_faces[:, 1]]
    d = V[j] - V[i]
    e_a = np.cross(d, n_a)
    e_b = np.cross(-d, n_b)
    e_a /= np.linalg.norm(e_a, axis=1, keepdims=True)
    e_b /= np.linalg.norm(e_b, axis=1, keepdims=True)
    U, acc, lap = [], [], []
    for p in np.atleast_2d(x):
        r_e = V[i] - p
        a = np.linalg.norm(r_e, axis=1)
        b = np.linalg.norm(V[j] - p, axis=1)
        e = np.linalg.norm(d, axis=1)
        L = np.log1p(2.0 * e / (a + b - e))
        ra = np.einsum("ei,ei->e", r_e, n_a)
        rea = np.einsum("ei,ei->e", r_e, e_a)
        rb = np.einsum("ei,ei->e", r_e, n_b)
        reb = np.einsum("ei,ei->e", r_e, e_b)
        edge_quad = ((ra * rea + rb * reb) * L).sum()
        edge_vec = (n_a * (rea * L)[:, None] + n_b * (reb * L)[:, None]).sum(axis=0)
        r = shape.triangles - p
        r1, r2, r3 = r[:, 0], r[:, 1], r[:, 2]
        l1, l2, l3 = (np.linalg.norm(v, axis=1) for v in (r1, r2, r3))
        num = np.einsum("fi,fi->f", r1, np.cross(r2, r3))
        den = (l1 * l2 * l3 + l1 * np.einsum("fi,fi->f", r2, r3)
               + l2 * np.einsum("fi,fi->f", r3, r1) + l3 * np.einsum("fi,fi->f", r1, r2))
        omega = 2.0 * np.arctan2(num, den)
        rn = np.einsum("fi,fi->f", r1, n_f)
        U.append(0.5 * G_rho * (edge_quad - (rn * rn * omega).sum()))
        acc.append(-G_rho * edge_vec + G_rho * (n_f * (rn * omega)[:, None]).sum(axis=0))
        lap.append(-G_rho * omega.sum())
    return np.array(U), np.array(acc), np.array(lap)


def field_points(shape: ShapeModel, seed: int, far: tuple[float, ...] = (1e3,)) -> np.ndarray:
    """Points 1 mm to 300 m above random faces, some inside, and at the distances ``far``."""
    rng = np.random.default_rng(seed)
    faces = rng.integers(0, shape.faces.shape[0], size=60)
    centers = shape.triangles[faces].mean(axis=1)
    heights = np.concatenate([10.0 ** rng.uniform(-3, 0, 20), rng.uniform(1, 300, 30),
                              -rng.uniform(1, 20, 10)])
    near = centers + heights[:, None] * shape.face_normals[faces]
    d = rng.normal(size=(len(far), 3))
    away = d / np.linalg.norm(d, axis=1, keepdims=True) * np.array(far)[:, None]
    return np.concatenate([near, away, [[0.0, 0.0, 0.0], [10.0, -20.0, 30.0]]])


BODIES = ["ellipsoid2", "ellipsoid3", "nolan"]


@pytest.fixture(scope="module", params=BODIES)
def body(request) -> ShapeModel:
    return body_model(request.param)


def assert_close(U, A, L, U_ref, A_ref, L_ref, rtol, G_rho):
    """``U`` relative, ``∇U`` relative to its norm, ``∇²U`` relative to ``4πGρ``.

    The norm is floored at ``Gρ · 1 m`` (the field 1 m from the centre of a ball):
    the ellipsoid's acceleration at its centre is zero, rounding there is not.
    """
    np.testing.assert_allclose(U, U_ref, rtol=rtol)
    scale = np.maximum(np.linalg.norm(A_ref, axis=1, keepdims=True), G_rho * 1.0)
    assert np.all(np.abs(A - A_ref) <= rtol * scale), np.max(np.abs(A - A_ref) / scale)
    np.testing.assert_allclose(L, L_ref, rtol=0, atol=rtol * 4 * np.pi * G_rho)


def test_matches_the_edge_by_edge_formula(body):
    gravity = PolyhedronGravity(body, GM=BENNU_GM)
    X = field_points(body, 7, far=(1e3, 3e3, 1e4))
    U, A, L = gravity.evaluate(X)
    assert U.shape == (len(X),) and A.shape == (len(X), 3) and L.shape == (len(X),)
    assert_close(U, A, L, *reference_gravity(body, gravity.G_rho, X), 1e-10, gravity.G_rho)


def test_far_field_rounding_is_no_worse_than_the_edge_by_edge_formula(body):
    # both lose digits far away (edge and face sums cancel to GM/r); measured at 100 km:
    # 2e-9 between the two, 5e-8 to 7e-7 from polyhedral-gravity
    gravity = PolyhedronGravity(body, GM=BENNU_GM)
    d = np.random.default_rng(4).normal(size=(4, 3))
    X = d / np.linalg.norm(d, axis=1, keepdims=True) * 1e5
    assert_close(*gravity.evaluate(X), *reference_gravity(body, gravity.G_rho, X), 1e-8,
                 gravity.G_rho)


def test_single_points_chunks_and_batches_agree(body):
    X = field_points(body, 8)
    batched = PolyhedronGravity(body, GM=BENNU_GM).evaluate(X)
    G_rho = PolyhedronGravity(body, GM=BENNU_GM).G_rho
    for chunk in (1, 3, 1000):
        other = PolyhedronGravity(body, GM=BENNU_GM, chunk=chunk).evaluate(X)
        assert_close(*other, *batched, 1e-12, G_rho)
    gravity = PolyhedronGravity(body, GM=BENNU_GM)
    for k in (0, 25, len(X) - 1):
        single = gravity.evaluate(X[k])
        assert_close(*single, *(v[k : k + 1] for v in batched), 1e-12, G_rho)
        assert gravity.acceleration(X[k]).shape == (1, 3)
        assert gravity.potential(X[k]).shape == (1,) and gravity.laplacian(X[k]).shape == (1,)


def test_no_points_give_empty_arrays():
    gravity = PolyhedronGravity(ellipsoid_mesh(subdivisions=1), GM=BENNU_GM)
    U, A, L = gravity.evaluate(np.zeros((0, 3)))
    assert U.shape == (0,) and A.shape == (0, 3) and L.shape == (0,)


def test_density_and_gm_give_the_same_field():
    shape = ellipsoid_mesh(subdivisions=2)
    by_gm = PolyhedronGravity(shape, GM=BENNU_GM)
    by_rho = PolyhedronGravity(shape, density=by_gm.density)
    x = [[0.0, 0.0, 400.0]]
    np.testing.assert_allclose(by_rho.acceleration(x), by_gm.acceleration(x), rtol=1e-14)


def shell_points(n: int = 50, seed: int = 3) -> np.ndarray:
    """``n`` points in random directions 350 m to 2 km from the centre (where the lander flies)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * rng.uniform(350.0, 2000.0, size=(n, 1))


@pytest.mark.extras
def test_agrees_with_esa_polyhedral_gravity(body):
    """U, ∇U and ∇²U against ESA's polyhedral-gravity to 1e-10 (see ``assert_close``) at
    the field points (near the faces, inside, 1 km out, the centre) and on a 350 m – 2 km
    shell, where ∇U also agrees component by component to 1e-8."""
    pg = pytest.importorskip("polyhedral_gravity",
                             reason="the optional cross-check polyhedral-gravity (GPL-3, "
                             "test-time only) is not installed")
    gravity = PolyhedronGravity(body, GM=BENNU_GM)
    poly = pg.Polyhedron((body.vertices, body.faces), density=gravity.density,
                         integrity_check=pg.PolyhedronIntegrity.DISABLE)
    shell = shell_points()
    X = np.concatenate([field_points(body, 9), shell])
    ref = pg.evaluate(poly, X, parallel=False)
    U_ref = np.array([r[0] for r in ref])
    A_ref = np.array([r[1] for r in ref])
    L_ref = np.array([sum(r[2][:3]) for r in ref])  # trace of the gravity gradient
    U, A, L = gravity.evaluate(X)
    assert_close(U, A, L, U_ref, A_ref, L_ref, 1e-10, gravity.G_rho)
    on_shell = slice(len(X) - len(shell), None)
    np.testing.assert_allclose(A[on_shell], A_ref[on_shell], rtol=1e-8, atol=1e-20)
