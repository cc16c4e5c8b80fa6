"""The exact robust solver: vertex enumeration, exact safety, certificates, controllers."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import (
    Ball,
    Box,
    ConvexObstacle,
    Ellipsoid,
    Goodness,
    HalfBall,
    InputBox,
    MechanicalPredictor,
    ProbeDesign,
    TargetDistance,
    build_problem,
    learn,
    make_solver,
)
from robust_myopic.safety import SAFE, UNSAFE, exact_clearance, exact_piece_clearance, screen
from robust_myopic.worst_case import InnerMinimizer, max_norm_on_ball


def random_cycle(rng, n=4, m=2):
    probes = ProbeDesign.simplex(m, 0.3)
    W = probes.inputs(rng.uniform(-0.3, 0.3, m))
    Y = np.cumsum(rng.normal(size=(m + 2, n)), axis=0)
    return probes, W, Y


def build(goodness, probes, W, Y, uncertainty):
    model = learn(Y, W, 0.5, probes)
    return build_problem(model, MechanicalPredictor([0, 1], [2, 3]), goodness, probes,
                         InputBox.symmetric(1.0, 2), uncertainty)


@pytest.mark.parametrize("seed", range(6))
def test_vertex_enumeration_is_never_above_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    probes, W, Y = random_cycle(rng)
    radii = np.array([0.3, 0.2, 0.1, 0.05])
    goodness = Goodness([TargetDistance(rng.normal(size=2) * 3),
                         TargetDistance(rng.normal(size=2) * 3, weight=0.5, time=1.0)], horizon=2.0)
    problem = build(goodness, probes, W, Y, Box(radii))
    inner = InnerMinimizer(problem)
    assert inner.vertices_complete
    for u in rng.uniform(-0.6, 0.6, size=(4, 2)):
        res = inner.exact(u)
        assert res.exhaustive
        # independent brute force: learn from perturbed observations, evaluate nominally
        d = rng.uniform(-1, 1, size=(400, *Y.shape)) * radii
        d[:16] = np.sign(d[:16]) * radii  # some vertices too
        values = []
        for dk in d:
            nominal = build(goodness, probes, W, Y + dk, None)
            values.append(nominal.nominal_value(u[None])[0])
        assert res.value <= min(values) + 1e-9
        assert res.lower == pytest.approx(res.value, abs=1e-9)


def test_trust_region_maximum_matches_dense_boundary_sampling(rng):
    for _ in range(5):
        a = rng.normal(size=3)
        B = rng.normal(size=(3, 2))
        val, z = max_norm_on_ball(a, B)
        th = np.linspace(0, 2 * np.pi, 200001)
        Z = np.c_[np.cos(th), np.sin(th)]
        dense = np.max(np.sum((a + Z @ B.T) ** 2, axis=1))
        assert val == pytest.approx(dense, rel=1e-8)
        assert np.linalg.norm(z) == pytest.approx(1.0)
    # hard case: a orthogonal to the top eigenvector
    val, _ = max_norm_on_ball(np.array([0.0, 1.0]), np.diag([2.0, 0.5]))
    th = np.linspace(0, 2 * np.pi, 200001)
    dense = np.max((2 * np.cos(th)) ** 2 + (1 + 0.5 * np.sin(th)) ** 2)
    assert val == pytest.approx(dense, rel=1e-8)


def sample_box(rng, K, count):
    z = rng.uniform(-1, 1, size=(count, K))
    z[: min(count, 2**K)] = np.sign(rng.uniform(-1, 1, size=(min(count, 2**K), K)))
    return z


@pytest.mark.parametrize("seed", range(40))
def test_exact_safety_never_says_safe_when_a_sample_collides(seed):
    rng = np.random.default_rng(seed)
    dim = 2 if seed % 2 else 3
    K = int(rng.integers(1, 5))
    c = rng.normal(size=dim) * 2
    E = rng.normal(size=(dim, K))
    if seed % 3 == 0:
        piece: ConvexObstacle = Ball(np.zeros(dim), 1.0)
    else:
        normal = rng.normal(size=dim)
        piece = HalfBall(np.zeros(dim), 1.5, normal)
    rho = float(rng.uniform(0, 0.3))
    blocks = (1,) * K
    s_star, z_star, ok = exact_piece_clearance(c, E, piece, rho, blocks)
    assert ok
    Z = sample_box(rng, K, 20000)
    inside = piece.contains(c + Z @ E.T, inflate=rho)
    if inside.any():
        assert s_star <= 1e-7
    if s_star < -1e-6:
        assert np.all(np.abs(z_star) <= 1 + 1e-6)
        assert piece.contains(c + E @ z_star, inflate=rho + 1e-6)


@pytest.mark.parametrize("seed", range(10))
def test_exact_safety_with_ellipsoid_blocks(seed):
    rng = np.random.default_rng(100 + seed)
    c = rng.normal(size=2) * 1.5
    E = rng.normal(size=(2, 4)) * 0.7
    piece = Ball([0.0, 0.0], 1.0)
    s_star, _, ok = exact_piece_clearance(c, E, piece, 0.0, (2, 2))
    assert ok
    th = rng.uniform(0, 2 * np.pi, size=(20000, 2))
    r = np.sqrt(rng.uniform(0, 1, size=(20000, 2)))
    Z = np.c_[r[:, 0] * np.cos(th[:, 0]), r[:, 0] * np.sin(th[:, 0]),
              r[:, 1] * np.cos(th[:, 1]), r[:, 1] * np.sin(th[:, 1])]
    if piece.contains(c + Z @ E.T).any():
        assert s_star <= 1e-7


def test_screen_certificates_agree_with_the_exact_socp(rng):
    probes, W, Y = random_cycle(rng)
    Y[:, :2] = Y[:, :2] - Y[-1, :2] + np.array([3.0, 0.0])
    obstacle = HalfBall([0.0, 0.0], 2.0, [1.0, 0.3])
    goodness = Goodness([TargetDistance([6.0, 0.0])], horizon=2.0, obstacle=obstacle)
    problem = build(goodness, probes, W, Y, Box([0.4, 0.4, 0.05, 0.05]))
    U = problem.decision_set.grid(9)
    scr = screen(problem, U)
    for i, u in enumerate(U):
        exact = exact_clearance(problem, u)
        if scr.status[i] == SAFE:
            assert exact > 1e-7
        elif scr.status[i] == UNSAFE:
            assert exact <= 1e-7


def test_robust_value_is_never_above_nominal_and_nominal_equals_delta_zero(rng):
    probes, W, Y = random_cycle(rng)
    goodness = Goodness([TargetDistance([1.0, 2.0])], horizon=3.0,
                        obstacle=Ball(Y[-1, :2] + [2.0, 0.0], 1.0))
    nominal = make_solver("sampling").solve(build(goodness, probes, W, Y, None))
    zero = make_solver("sampling").solve(build(goodness, probes, W, Y, Box([0.0] * 4)))
    robust = make_solver("sampling").solve(build(goodness, probes, W, Y, Box([0.2] * 4)))
    np.testing.assert_allclose(zero.u, nominal.u)
    assert zero.value == nominal.value
    assert robust.value <= nominal.value + 1e-12
    assert robust.exhaustive["vertices"] and robust.exhaustive["safety"]


def test_ellipsoid_and_bias_sets_run_through_the_solver(rng):
    probes, W, Y = random_cycle(rng)
    goodness = Goodness([TargetDistance([1.0, 2.0])], horizon=3.0)
    for unc in (Ellipsoid.ball(0.2, 4, components=[0, 1]), Box([0.2, 0.2, 0, 0])):
        d = make_solver("sampling").solve(build(goodness, probes, W, Y, unc))
        assert d.status == "optimal" and np.isfinite(d.value)
