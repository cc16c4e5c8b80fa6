"""Uncertainty sets: generators, vertices, support, bad input; Bias cancels in learning."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import (
    Bias,
    Box,
    DimensionError,
    Ellipsoid,
    FirstOrderPredictor,
    InvalidParameterError,
    NonFiniteError,
    ProbeDesign,
    Schedule,
    learn,
    predict_points,
)


def test_box_generator_vertices_and_support(rng):
    box = Box([0.0, 2.0, 0.5])
    gen = box.generator(3, 4)
    assert gen.n_uncertain == 8 and gen.is_box  # 2 non-zero radii x 4 samples
    V = box.vertices(3, 4)
    assert V.shape == (256, 12)
    d = V.reshape(256, 4, 3)
    assert np.all(d[..., 0] == 0) and np.all(np.abs(d[..., 1]) == 2.0)
    for a in rng.normal(size=(5, 12)):
        assert box.support(a, 3, 4) == pytest.approx(np.max(V @ a))
    assert box.contains(np.tile([0.0, 1.9, -0.5], (4, 1)))
    assert not box.contains(np.tile([0.1, 0.0, 0.0], (4, 1)))


def test_bias_is_one_offset_for_every_sample():
    bias = Bias([1.0, 0.0])
    V = bias.vertices(2, 3)
    assert V.shape == (2, 6)
    np.testing.assert_allclose(V, [[-1, 0, -1, 0, -1, 0], [1, 0, 1, 0, 1, 0]])
    assert bias.contains(np.array([[0.5, 0.0]] * 3))
    assert not bias.contains(np.array([[0.5, 0.0], [0.4, 0.0], [0.5, 0.0]]))


def test_ellipsoid_generator_spans_the_range_and_support(rng):
    L = rng.normal(size=(3, 2))
    P = L @ L.T  # rank 2
    ell = Ellipsoid(P)
    gen = ell.generator(3, 2)
    assert gen.blocks == (2, 2)
    for a in rng.normal(size=(5, 6)):
        # support of {P z : |z| <= 1} per sample is |P a_k|
        expected = sum(np.linalg.norm(P @ a[3 * k : 3 * k + 3]) for k in range(2))
        assert ell.support(a, 3, 2) == pytest.approx(expected)
    ball = Ellipsoid.ball(2.0, 4, components=[1])
    assert ball.generator(4, 3).blocks == (1, 1, 1)


@pytest.mark.parametrize(
    "make, error, match",
    [
        (lambda: Box([1.0, -0.5]), InvalidParameterError, "radii"),
        (lambda: Box([1.0, np.nan]), NonFiniteError, "radii"),
        (lambda: Bias([[1.0, 0.0]]), DimensionError, "radii"),
        (lambda: Ellipsoid([[1.0, 0.0], [0.0, -1.0]]), InvalidParameterError, "semidefinite"),
        (lambda: Ellipsoid([[1.0, 2.0], [0.0, 1.0]]), InvalidParameterError, "symmetric"),
        (lambda: Ellipsoid.ball(-1.0, 3), InvalidParameterError, "delta"),
        (lambda: Box([1.0, 2.0]).generator(3, 4), DimensionError, "state has 3"),
        (lambda: Ellipsoid(np.eye(2)).generator(4, 3), DimensionError, "state has 4"),
    ],
)
def test_bad_sets(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_bias_gives_exactly_the_same_learned_derivative(rng):
    m, n = 2, 3
    probes = ProbeDesign.simplex(m, 0.2)
    W = probes.inputs(np.zeros(m))
    Y = rng.normal(size=(m + 2, n))
    b = rng.normal(size=n)
    clean = learn(Y, W, 0.3, probes)
    biased = learn(Y + b, W, 0.3, probes)
    np.testing.assert_allclose(biased.v0, clean.v0, atol=1e-12)
    np.testing.assert_allclose(biased.V, clean.V, atol=1e-12)
    # in the affine structure a bias moves only the latest state: E does not depend on u
    pts = predict_points(clean, FirstOrderPredictor([0, 1, 2]), Schedule.constant(m, 2.0), [2.0])
    gen = Bias([1.0, 1.0, 1.0]).generator(n, m + 2)
    biased_pts = pts.with_generator(gen.T)
    np.testing.assert_allclose(biased_pts.E1, 0.0, atol=1e-12)
    np.testing.assert_allclose(biased_pts.E0[0], np.eye(3), atol=1e-12)


def test_covers_decides_containment_exactly():
    from robust_myopic.containment import covers

    n, k = 2, 4
    assert covers(Box([0.3, 0.0]), Box([0.3, 0.0]), n, k) is True
    assert covers(Box([0.3, 0.0]), Box([0.6, 0.0]), n, k) is False  # Box(0.3) vs 0.6 m noise
    assert covers(Bias([0.5, 0.5]), Box([0.1, 0.0]), n, k) is False  # iid noise is no bias
    assert covers(Bias([0.5, 0.5]), Bias([0.1, 0.5]), n, k) is True
    assert covers(Box([0.5, 0.5]), Bias([0.5, 0.2]), n, k) is True
    # a box inside a disc iff its corners are: radius 1 holds the box of half-side 0.7
    assert covers(Ellipsoid(np.eye(2)), Box([0.7, 0.7]), n, k) is True
    assert covers(Ellipsoid(np.eye(2)), Box([0.75, 0.7]), n, k) is False
