"""Hypothesis properties: learning exactness, conic conservativeness, robust half-spaces."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robust_myopic import ProbeDesign, learn, make_formulation
from robust_myopic.solvers import formulations_tagged
from robust_myopic.solvers.conic.parameters import HalfspaceBlock
from robust_myopic.solvers.exact.sampling import SamplingSolver
from robust_myopic.studies.instances import random_problem

from ..helpers import collect, constant_system

finite = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(m=st.integers(1, 3), n=st.integers(1, 5), size=st.floats(0.01, 1.0),
       eps=st.floats(0.01, 2.0), data=st.data())
def test_learning_is_exact_on_affine_systems(m, n, size, eps, data):
    F = data.draw(arrays(float, n, elements=finite))
    G = data.draw(arrays(float, (n, m), elements=finite))
    base = data.draw(arrays(float, m, elements=st.floats(-1, 1)))
    u = data.draw(arrays(float, m, elements=st.floats(-2, 2)))
    probes = ProbeDesign.simplex(m, size)
    W = probes.inputs(base)
    Y = collect(constant_system(F, G), np.zeros(n), W, eps)
    model = learn(Y, W, eps, probes)
    truth = F + G @ u
    assert np.allclose(model.derivative(u), truth, atol=1e-8 * (1 + np.abs(truth).max()))
    assert np.allclose(model.weights(u).sum(), 1.0)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), name=st.sampled_from(formulations_tagged("conic")))
def test_conic_values_are_conservative_and_safe(seed, name):
    problem = random_problem(seed)
    decision = make_formulation(name).solve(problem)
    assume(decision.status == "optimal")
    exact, _, _ = SamplingSolver().evaluate(problem, decision.u)
    assert np.isfinite(exact)  # no consistent trajectory collides
    assert decision.value <= exact + 1e-6 * max(1.0, abs(exact))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 6), K=st.integers(1, 5), m=st.integers(1, 3), data=st.data())
def test_robust_halfspace_counterpart_equals_vertex_enumeration(n, K, m, data):
    d = 2
    a = data.draw(arrays(float, (n, d), elements=finite))
    a /= np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-9)
    b = data.draw(arrays(float, n, elements=finite))
    c0 = data.draw(arrays(float, (n, d), elements=finite))
    C = data.draw(arrays(float, (n, d, m), elements=finite))
    E0 = data.draw(arrays(float, (n, d, K), elements=finite))
    E1 = data.draw(arrays(float, (n, d, K, m), elements=finite))
    u = data.draw(arrays(float, m, elements=st.floats(-1, 1)))
    block = HalfspaceBlock(n, K, m, (1,) * K)
    block.assign(a, b, c0, C, E0, E1)
    Z = np.array(list(itertools.product((-1.0, 1.0), repeat=K)))
    points = (c0 + C @ u)[:, None, :] + np.einsum("ndk,vk->nvd", E0 + E1 @ u, Z)
    enumerated = np.min(np.einsum("nvd,nd->nv", points, a), axis=1) - b
    assert np.allclose(block.evaluate(u), enumerated, atol=1e-9 * (1 + np.abs(enumerated).max()))
