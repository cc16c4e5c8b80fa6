"""Obstacles: exact signed distance, segment tests, separating half-spaces."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import Ball, HalfBall, HalfSpace, InvalidParameterError, Union
from robust_myopic.sim.simulate import path_clearance


def brute_halfdisk_distance(points):
    th = np.linspace(0, np.pi, 40001)
    arc = np.c_[50 + 15 * np.cos(th), 15 * np.sin(th)]
    flat = np.c_[np.linspace(35, 65, 40001), np.zeros(40001)]
    boundary = np.vstack([arc, flat])
    d = np.min(np.linalg.norm(points[:, None] - boundary[None], axis=-1), axis=1)
    inside = ((points[:, 0] - 50) ** 2 + points[:, 1] ** 2 <= 225) & (points[:, 1] >= 0)
    return np.where(inside, -d, d)


def test_halfdisk_signed_distance_matches_brute_force(rng):
    hb = HalfBall([50, 0], 15, [0, 1])
    pts = rng.uniform([20, -20], [80, 30], size=(400, 2))
    np.testing.assert_allclose(hb.signed_distance(pts), brute_halfdisk_distance(pts), atol=2e-5)


def test_ball_and_halfspace_distance():
    b = Ball([1.0, 2.0, 3.0], 2.0)
    assert np.isclose(b.signed_distance([1.0, 2.0, 8.0]), 3.0)
    assert np.isclose(b.signed_distance([1.0, 2.0, 3.5]), -1.5)
    h = HalfSpace([0.0, 2.0], 4.0)  # y >= 2
    assert np.isclose(h.signed_distance([5.0, -1.0]), 3.0)
    assert np.isclose(h.signed_distance([5.0, 3.0]), -1.0)


def test_segment_crossing_between_samples_is_detected():
    ball = Ball([0.0, 0.0], 1.0)
    # both samples are outside; the segment between them crosses the ball
    path = np.array([[-3.0, 0.5], [3.0, 0.5]])
    assert np.all(ball.signed_distance(path) > 0)
    clearance, hit = path_clearance(ball, path)
    assert hit == 0
    assert np.isclose(clearance, np.sqrt(0.25) - 1.0)
    hb = HalfBall([50, 0], 15, [0, 1])
    corner_cut = np.array([[65.2, 0.5], [64.5, -0.5]])
    assert np.all(hb.signed_distance(corner_cut) > 0)
    clearance, hit = path_clearance(hb, corner_cut)
    assert hit == 0 and clearance < 0


def test_union_takes_the_closest_piece():
    u = Union([Ball([0, 0], 1), Ball([10, 0], 2)])
    assert np.isclose(u.signed_distance([7.0, 0.0]), 1.0)
    assert u.contains(np.array([[0.5, 0.0], [5.0, 0.0]])).tolist() == [True, False]


def test_separating_halfspace_excludes_the_obstacle(rng):
    hb = HalfBall([50, 0], 15, [0, 1])
    inside = rng.uniform([35, 0], [65, 15], size=(4000, 2))
    inside = inside[hb.contains(inside)]
    for ref in ([50, 20], [70, -3], [66, 1], [40, -2], [50, 5]):
        a, b = hb.separating_halfspace(ref)
        assert np.all(inside @ a < b + 1e-9)
    a, b = Ball([0, 0], 2).separating_halfspace([3.0, 4.0])
    np.testing.assert_allclose(a, [0.6, 0.8])
    assert np.isclose(b, 2.0)


def test_bad_obstacles():
    with pytest.raises(InvalidParameterError, match="radius"):
        Ball([0, 0], -1.0)
    with pytest.raises(InvalidParameterError, match="radius"):
        Ball([0, 0], 0.0)
    with pytest.raises(InvalidParameterError, match="normal"):
        HalfBall([0, 0], 1.0, [0, 0])


def _piece_samples(piece, rng, count=200000):
    center, radius = piece.balls[0]
    pts = center + rng.uniform(-radius, radius, size=(count, center.size))
    return pts[piece.contains(pts)]


@pytest.mark.parametrize("seed", range(8))
def test_support_value_bounds_every_point_of_the_piece(seed):
    rng = np.random.default_rng(seed)
    dim = 2 + seed % 2
    center = rng.normal(size=dim) * 5
    normal = rng.normal(size=dim)
    piece = HalfBall(center, float(rng.uniform(0.5, 3)), normal) if seed % 4 else Ball(center, 2.0)
    inside = _piece_samples(piece, rng)
    A = rng.normal(size=(500, dim))
    if seed % 4:
        A = np.vstack([A, -piece.normal, piece.normal, -piece.normal + 1e-12])
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    support = piece.support_value(A)
    assert np.all((inside @ A.T).max(axis=0) <= support + 1e-9)
    # and it is attained: the extreme point lies in the piece
    assert np.all(piece.contains(piece.extreme_point(A), inflate=1e-9))


@pytest.mark.parametrize("seed", range(8))
def test_robust_separators_are_disjoint_from_the_piece(seed):
    from robust_myopic.solvers.exact import robust_halfspaces

    rng = np.random.default_rng(50 + seed)
    piece = HalfBall(rng.normal(size=2), float(rng.uniform(0.5, 2)), rng.normal(size=2))
    inside = _piece_samples(piece, rng)
    P, K = 60, 3
    c = rng.normal(size=(P, 2)) * 3
    E = rng.normal(size=(P, 2, K)) * 0.4
    slices = [slice(k, k + 1) for k in range(K)]
    a, b, slack = robust_halfspaces(piece, c, E, slices, refine_below=10.0)
    assert np.all(inside @ a.T <= b + 1e-9)
    # the slack is the exact robust slack of the returned half-space (vertex enumeration)
    import itertools

    Z = np.array(list(itertools.product((-1.0, 1.0), repeat=K)))
    images = c[:, None, :] + np.einsum("pdk,vk->pvd", E, Z)
    np.testing.assert_allclose(np.min(np.einsum("pvd,pd->pv", images, a), axis=1) - b, slack,
                               atol=1e-9)


def test_ring_of_balls_leaves_a_corridor_about_the_normal():
    from robust_myopic.obstacles import ring_of_balls

    center = np.array([1.0, -2.0, 3.0])
    normal = np.array([0.0, 0.6, 0.8])
    ring = ring_of_balls(center, normal, 25.0, 15.0, 10)
    assert len(ring.pieces) == 10
    for piece in ring.pieces:
        rel = piece.center - center
        assert abs(rel @ normal) < 1e-12 and np.linalg.norm(rel) == pytest.approx(25.0)
        assert piece.radius == 15.0
    # the axis is free (the corridor of radius 25 - 15 = 10), the plane at radius 25 is not
    axis = center + np.outer(np.linspace(0.0, 50.0, 11), normal)
    assert not ring.contains(axis).any()
    assert np.all(ring.signed_distance(axis) >= 10.0 - 1e-9)
    inplane = center + 25.0 * np.cross(normal, [1.0, 0.0, 0.0]) / np.linalg.norm(
        np.cross(normal, [1.0, 0.0, 0.0]))
    assert ring.contains(inplane[None])[0]
    with pytest.raises(InvalidParameterError, match="radius"):
        ring_of_balls(center, normal, 10.0, 12.0, 8)
    with pytest.raises(InvalidParameterError, match="count"):
        ring_of_balls(center, normal, 25.0, 15.0, 2)
