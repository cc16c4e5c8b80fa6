"""Polytope pieces and the glideslope guard: exact projection, support, robust safety."""

from __future__ import annotations

import itertools

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import linprog

from robust_myopic.errors import DimensionError, InvalidParameterError
from robust_myopic.obstacles import (
    Polytope,
    glideslope_guard,
    glideslope_height,
    obstacle_from_dict,
)
from robust_myopic.solvers.exact import exact_piece_clearance, robust_halfspaces


def unit_cube() -> Polytope:
    return Polytope([(np.eye(3)[i], 0.0) for i in range(3)]
                    + [(-np.eye(3)[i], -1.0) for i in range(3)])


def random_polytope(rng: np.random.Generator) -> Polytope:
    """A random bounded polytope: tangent half-spaces of balls about a centre, in a box."""
    normals = rng.normal(size=(int(rng.integers(4, 10)), 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    center = rng.normal(size=3)
    box = [(s * np.eye(3)[i], float(s * center[i] - 2.5)) for i in range(3) for s in (1, -1)]
    return Polytope(box + [(-n, float(-n @ center - rng.uniform(0.5, 2.0))) for n in normals])


def clarabel_distance(p: np.ndarray, piece: Polytope) -> float:
    """Independent distance of ``p`` to the piece (the test's own cvxpy model, Clarabel)."""
    q = cp.Variable(3)
    prob = cp.Problem(cp.Minimize(cp.norm(p - q)),
                      [n @ q >= b for n, b in piece.halfspaces])
    prob.solve(solver="CLARABEL")
    return float(prob.value)


def test_cube_projection_is_the_clip_and_depth_is_the_nearest_face(rng):
    cube = unit_cube()
    assert cube.vertices.shape == (8, 3) and cube.edges.shape == (12, 2)
    pts = rng.uniform(-2.0, 3.0, size=(500, 3))
    np.testing.assert_allclose(cube.project(pts), np.clip(pts, 0.0, 1.0), atol=1e-12)
    inside = rng.uniform(0.0, 1.0, size=(200, 3))
    depth = np.minimum(inside, 1.0 - inside).min(axis=1)
    np.testing.assert_allclose(cube.signed_distance(inside), -depth, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_projection_distance_matches_an_independent_solver(seed):
    rng = np.random.default_rng(300 + seed)
    piece = random_polytope(rng)
    pts = rng.normal(size=(40, 3)) * 4.0
    q = piece.project(pts)
    assert np.all(piece.contains(q, inflate=1e-9))
    ref = np.array([clarabel_distance(p, piece) for p in pts])
    np.testing.assert_allclose(np.linalg.norm(pts - q, axis=1), ref, atol=1e-6)
    outside = ref > 1e-6
    np.testing.assert_allclose(piece.signed_distance(pts)[outside], ref[outside], atol=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_support_and_extreme_points_match_linear_programs(seed):
    rng = np.random.default_rng(400 + seed)
    piece = random_polytope(rng)
    N = np.array([n for n, _ in piece.halfspaces])
    b = np.array([o for _, o in piece.halfspaces])
    A = rng.normal(size=(10, 3))
    for a, y in zip(A, piece.extreme_point(A), strict=True):
        lp = linprog(-a, A_ub=-N, b_ub=-b, bounds=[(None, None)] * 3, method="highs")
        assert float(a @ y) == pytest.approx(-lp.fun, abs=1e-8)
    assert np.all(piece.contains(piece.extreme_point(A), inflate=1e-9))


def test_robust_safety_and_separators_on_a_polytope(rng):
    piece = unit_cube()
    for _ in range(20):
        c = rng.normal(size=3) * 2.0 + 0.5
        E = rng.normal(size=(3, 3)) * 0.3
        s_star, z_star, ok = exact_piece_clearance(c, E, piece, 0.1, (1, 1, 1))
        assert ok
        # dist(S, cube) - rho by vertex enumeration is an upper bound, attained within 1e-5 of
        # the SOCP at z*; the cube's distance is the clip's
        Z = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
        img = c + Z @ E.T
        d_img = np.linalg.norm(img - np.clip(img, 0.0, 1.0), axis=1).min() - 0.1
        assert s_star <= d_img + 1e-6
        at = c + E @ z_star
        assert np.linalg.norm(at - np.clip(at, 0.0, 1.0)) - 0.1 == pytest.approx(s_star, abs=1e-5)
    c = rng.normal(size=(30, 3)) * 3.0
    E = rng.normal(size=(30, 3, 2)) * 0.3
    a, b, slack = robust_halfspaces(piece, c, E, [slice(0, 1), slice(1, 2)], refine_below=10.0)
    corners = np.array(list(itertools.product((0.0, 1.0), repeat=3)))
    assert np.all(corners @ a.T <= b + 1e-9)  # every separator leaves the cube out
    # the slack is the exact robust slack of the returned half-space (vertex enumeration)
    Z = np.array(list(itertools.product((-1.0, 1.0), repeat=2)))
    images = c[:, None, :] + np.einsum("pdk,vk->pvd", E, Z)
    np.testing.assert_allclose(np.min(np.einsum("pvd,pd->pv", images, a), axis=1) - b, slack,
                               atol=1e-9)


def test_glideslope_guard_covers_the_region_below_the_profile_and_leaves_the_funnel(rng):
    site = np.array([3.0, -1.0, 2.0])
    normal = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    guard = glideslope_guard(site, normal, apex_radius=2.0, slope=1.0, height=4.0,
                             extent=40.0, sectors=12)
    assert len(guard.pieces) == 12
    e1 = np.cross(normal, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    ang = rng.uniform(0, 2 * np.pi, 4000)
    ell = rng.uniform(0.0, 45.0, 4000)
    h = rng.uniform(-2.0, 8.0, 4000)
    pts = site + (ell * np.cos(ang))[:, None] * e1 + (ell * np.sin(ang))[:, None] * e2 \
        + h[:, None] * normal
    inside = guard.contains(pts)
    top = glideslope_height(ell, 2.0, 1.0, 4.0)
    # inside the exact region (independent formula) wherever a wedge says so
    c = np.cos(np.pi / 12)
    assert np.all((h[inside] >= -1e-9) & (h[inside] <= top[inside] + 1e-9)
                  & (ell[inside] <= 40 / c + 1e-9))
    # and covering it except within the sector-edge widening of the apex and the outer rim
    c = np.cos(np.pi / 12)
    deep = (h >= 0.05) & (h <= glideslope_height(ell * c, 2.0, 1.0, 4.0) - 0.05) & (ell <= 40 * c)
    assert deep.sum() > 500 and np.all(inside[deep])
    # the funnel's axis and everything above the profile are free
    axis = site + np.outer(np.linspace(0.0, 30.0, 31), normal)
    assert not guard.contains(axis).any()
    assert not inside[h > top + 1e-9].any()
    rebuilt = obstacle_from_dict(guard.to_dict())
    np.testing.assert_array_equal(rebuilt.contains(pts), inside)


def test_glideslope_guard_and_polytope_reject_bad_input():
    site, normal = np.zeros(3), np.array([0.0, 0.0, 1.0])
    with pytest.raises(InvalidParameterError, match="far_slope"):
        glideslope_guard(site, normal, slope=1.0, far_slope=1.5)
    with pytest.raises(InvalidParameterError, match="extent"):
        glideslope_guard(site, normal, apex_radius=2.0, height=4.0, extent=5.0)
    with pytest.raises(InvalidParameterError, match="sectors"):
        glideslope_guard(site, normal, sectors=2)
    with pytest.raises(InvalidParameterError, match="apex_radius"):
        glideslope_guard(site, normal, apex_radius=-1.0)
    with pytest.raises(DimensionError, match="3-D"):
        glideslope_guard(np.zeros(2), np.array([0.0, 1.0]))
    with pytest.raises(InvalidParameterError, match="unbounded"):
        Polytope([(np.eye(3)[i], 0.0) for i in range(3)])
    with pytest.raises(InvalidParameterError, match="unbounded"):  # a square prism: r bounded
        Polytope([(np.eye(3)[0], 0.0), (-np.eye(3)[0], -1.0), (np.eye(3)[1], 0.0),
                  (-np.eye(3)[1], -1.0)])
    with pytest.raises(InvalidParameterError, match="interior"):
        Polytope([(np.eye(3)[0], 1.0), (-np.eye(3)[0], 0.0), (np.eye(3)[1], 0.0),
                  (-np.eye(3)[1], -1.0), (np.eye(3)[2], 0.0), (-np.eye(3)[2], -1.0)])


@pytest.mark.parametrize("seed", range(4))
def test_polytope_separators_attain_the_exact_clearance(seed):
    """The best separating half-space of an image from a polytope: its robust slack equals the
    exact distance (the SOCP) — the closest-points direction, not only a face's complement."""
    rng = np.random.default_rng(500 + seed)
    piece = random_polytope(rng)
    P, K = 12, 3
    centre = piece.vertices.mean(axis=0)
    c = centre + rng.normal(size=(P, 3)) * 6.0
    E = rng.normal(size=(P, 3, K)) * 0.5
    slices = [slice(k, k + 1) for k in range(K)]
    a, b, slack = robust_halfspaces(piece, c, E, slices, refine_below=100.0)
    assert np.all(piece.vertices @ a.T <= b + 1e-9)  # each leaves the polytope out
    for i in range(P):
        dist, _, ok = exact_piece_clearance(c[i], E[i], piece, 0.0, (1,) * K)
        assert ok
        if dist > 1e-6:
            assert slack[i] == pytest.approx(dist, abs=1e-4)
        assert slack[i] <= dist + 1e-6


def test_segment_polytope_closest_is_the_dense_minimum_of_the_signed_distance():
    """The exact nearest point of a segment (the robust half-space search with one
    uncertain scalar) against a dense scan of the segment, for every wedge of a guard."""
    from robust_myopic.solvers.exact.separation import segment_polytope_closest

    guard = glideslope_guard(np.zeros(3), np.array([0.0, 0.1, 1.0]))
    rng = np.random.default_rng(1)
    T = np.linspace(-1.0, 1.0, 2001)
    disjoint = 0
    for wedge in guard.pieces:
        c = rng.normal(size=(150, 3)) * np.array([12.0, 12.0, 4.0]) + np.array([0.0, 0.0, 4.0])
        e = rng.normal(size=(150, 3)) * rng.uniform(0.1, 5.0, size=(150, 1))
        x = segment_polytope_closest(wedge, c, e)
        t = np.einsum("pd,pd->p", x - c, e) / np.einsum("pd,pd->p", e, e)
        assert np.all(np.abs(t) <= 1.0 + 1e-12)  # on the segment
        np.testing.assert_allclose(x, c + t[:, None] * e, atol=1e-9)
        found = wedge.signed_distance(x)
        dense = np.min([wedge.signed_distance(c + s * e) for s in T], axis=0)
        miss = dense > 1e-9
        step = np.linalg.norm(e, axis=1) * (T[1] - T[0])
        assert np.all(found[miss] <= dense[miss] + 1e-9)  # never worse than the scan
        assert np.all(found[miss] >= dense[miss] - step[miss])  # the scan's resolution
        disjoint += int(miss.sum())
    assert disjoint > 1000
