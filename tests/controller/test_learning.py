"""Learning: exact on constant f, g; O(eps) on Lipschitz systems; the λ map."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import ProbeDesign, learn
from robust_myopic.sim.plant import ControlAffineSystem

from ..helpers import collect, constant_system


@pytest.mark.parametrize("m,n", [(1, 2), (2, 4), (3, 6)])
def test_learning_exact_for_constant_f_and_g(rng, m, n):
    F = rng.normal(size=n)
    G = rng.normal(size=(n, m))
    plant = constant_system(F, G)
    probes = ProbeDesign.simplex(m, 0.3)
    base = rng.normal(size=m) * 0.5
    W = probes.inputs(base)
    Y = collect(plant, rng.normal(size=n), W, eps=0.2)
    model = learn(Y, W, 0.2, probes)
    for u in rng.normal(size=(10, m)):
        np.testing.assert_allclose(model.derivative(u), F + G @ u, atol=1e-9)
    np.testing.assert_allclose(model.V, G, atol=1e-9)
    np.testing.assert_allclose(model.v0, F, atol=1e-9)


def test_weights_sum_to_one_and_reproduce_u(rng):
    m = 3
    probes = ProbeDesign.simplex(m, 0.5, centered=False)
    base = np.array([0.2, -0.1, 0.4])
    W = probes.inputs(base)
    model = learn(np.zeros((m + 2, 2)), W, 1.0, probes)
    U = rng.normal(size=(25, m))
    lam = model.weights(U)
    np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(lam @ W, U, atol=1e-12)
    np.testing.assert_allclose(lam, model.lambda0 + U @ model.Lambda.T, atol=1e-15)
    # at the probe inputs the weights are unit vectors
    np.testing.assert_allclose(model.weights(W), np.eye(m + 1), atol=1e-12)


def pendulum() -> ControlAffineSystem:
    """A Lipschitz, non-constant control-affine system."""

    def f(x):
        return np.array([x[1], -np.sin(x[0]) - 0.1 * x[1]])

    def g(x):
        return np.array([[0.0], [1.0 + 0.2 * np.cos(x[0])]])

    return ControlAffineSystem(f, g, 2, 1)


def test_learning_error_is_first_order_in_eps():
    plant = pendulum()
    x0 = np.array([0.7, -0.3])
    probes = ProbeDesign.simplex(1, 0.2)
    errors = []
    for eps in (0.08, 0.04, 0.02, 0.01):
        W = probes.inputs(np.array([0.1]))
        Y = collect(plant, x0, W, eps)
        model = learn(Y, W, eps, probes)
        u = np.array([0.15])
        errors.append(np.linalg.norm(model.derivative(u) - plant.derivative(Y[-1], u)))
    errors = np.array(errors)
    ratios = errors[:-1] / errors[1:]
    # halving eps halves the error: first order
    assert np.all(ratios > 1.7) and np.all(ratios < 2.3), ratios


def test_sample_weights_match_perturbed_learning(rng):
    m, n = 2, 4
    probes = ProbeDesign.simplex(m, 0.2)
    W = probes.inputs(np.zeros(m))
    Y = rng.normal(size=(m + 2, n))
    d = rng.normal(size=(m + 2, n))
    base = learn(Y, W, 0.5, probes)
    pert = learn(Y + d, W, 0.5, probes)
    c0, C = base.sample_weights()
    for u in rng.normal(size=(5, m)):
        c = c0 + C @ u
        np.testing.assert_allclose(pert.derivative(u), base.derivative(u) + c @ d, atol=1e-10)
