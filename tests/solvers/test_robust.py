"""The exact robust solver: vertex enumeration, exact safety, certificates, controllers."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from robust_myopic import (
    Ball,
    Bias,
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
    make_formulation,
)
from robust_myopic.solvers.exact import (
    SAFE,
    UNSAFE,
    exact_clearance,
    exact_piece_clearance,
    screen,
)
from robust_myopic.solvers.exact.inner import InnerMinimizer, max_norm_on_ball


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


def cvxpy_clearance(c, E, piece, rho, blocks):
    """Independent ``dist({c + E z}, piece) - rho`` (the test's own cvxpy model, SCS)."""
    z = cp.Variable(E.shape[1])
    q = cp.Variable(c.size)
    cons = [cp.norm(z[s : s + b], 2) <= 1 for s, b in zip(np.cumsum((0, *blocks[:-1])), blocks,
                                                          strict=True)]
    cons += [cp.norm(q - center) <= radius for center, radius in piece.balls]
    cons += [normal @ q >= offset for normal, offset in piece.halfspaces]
    prob = cp.Problem(cp.Minimize(cp.norm(c + E @ z - q)), cons)
    prob.solve(solver="SCS", eps_abs=1e-10, eps_rel=1e-10, max_iters=200_000)
    assert prob.status == cp.OPTIMAL
    return float(prob.value) - rho


def distance_to_piece(p, piece):
    """Independent ``dist(p, piece)`` (cvxpy projection, SCS)."""
    q = cp.Variable(p.size)
    cons = [cp.norm(q - center) <= radius for center, radius in piece.balls]
    cons += [normal @ q >= offset for normal, offset in piece.halfspaces]
    prob = cp.Problem(cp.Minimize(cp.norm(p - q)), cons)
    prob.solve(solver="SCS", eps_abs=1e-10, eps_rel=1e-10, max_iters=200_000)
    return float(prob.value)


@pytest.mark.parametrize("seed", range(40))
def test_exact_safety_equals_an_independent_distance_and_sampled_collisions(seed):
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
    # the value: dist(S, O) - rho from an independent model and solver
    assert s_star == pytest.approx(cvxpy_clearance(c, E, piece, rho, blocks), abs=1e-5)
    # the minimiser: a consistent perturbation whose point is that close to the piece
    assert np.all(np.abs(z_star) <= 1 + 1e-6)
    assert distance_to_piece(c + E @ z_star, piece) - rho == pytest.approx(s_star, abs=1e-5)
    # a sampled consistent point inside the inflated piece is never called safe
    Z = sample_box(rng, K, 20000)
    inside = piece.contains(c + Z @ E.T, inflate=rho)
    assert not inside.any() or s_star <= 1e-7


@pytest.mark.parametrize("seed", range(10))
def test_exact_safety_with_ellipsoid_blocks(seed):
    rng = np.random.default_rng(100 + seed)
    c = rng.normal(size=2) * 1.5
    E = rng.normal(size=(2, 4)) * 0.7
    piece = Ball([0.0, 0.0], 1.0)
    s_star, z_star, ok = exact_piece_clearance(c, E, piece, 0.0, (2, 2))
    assert ok
    assert s_star == pytest.approx(cvxpy_clearance(c, E, piece, 0.0, (2, 2)), abs=1e-5)
    assert np.linalg.norm(z_star[:2]) <= 1 + 1e-6 and np.linalg.norm(z_star[2:]) <= 1 + 1e-6
    th = rng.uniform(0, 2 * np.pi, size=(20000, 2))
    r = np.sqrt(rng.uniform(0, 1, size=(20000, 2)))
    Z = np.c_[r[:, 0] * np.cos(th[:, 0]), r[:, 0] * np.sin(th[:, 0]),
              r[:, 1] * np.cos(th[:, 1]), r[:, 1] * np.sin(th[:, 1])]
    # analytic distance of each sampled point to the unit ball: never below the exact minimum
    sampled = np.linalg.norm(c + Z @ E.T, axis=1) - 1.0
    assert s_star <= max(sampled.min(), 0.0) + 1e-7


def test_screen_certificates_agree_with_the_exact_socp(rng):
    probes, W, Y = random_cycle(rng)
    Y[:, :2] = Y[:, :2] - Y[-1, :2] + np.array([3.0, 0.0])
    obstacle = HalfBall([0.0, 0.0], 2.0, [1.0, 0.3])
    goodness = Goodness([TargetDistance([6.0, 0.0])], horizon=2.0, obstacle=obstacle)
    problem = build(goodness, probes, W, Y, Box([0.4, 0.4, 0.05, 0.05]))
    U = problem.decision_set.grid(9)
    scr = screen(problem, U)
    # both certificates occur on this grid, so both directions are checked
    assert np.sum(scr.status == SAFE) >= 5 and np.sum(scr.status == UNSAFE) >= 5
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
    nominal = make_formulation("sampling").solve(build(goodness, probes, W, Y, None))
    zero = make_formulation("sampling").solve(build(goodness, probes, W, Y, Box([0.0] * 4)))
    robust = make_formulation("sampling").solve(build(goodness, probes, W, Y, Box([0.2] * 4)))
    np.testing.assert_allclose(zero.u, nominal.u)
    assert zero.value == nominal.value
    assert robust.value <= nominal.value + 1e-12
    assert robust.exhaustive["vertices"] and robust.exhaustive["safety"]


def test_bias_and_ellipsoid_sets_match_independent_worst_cases(rng):
    """Bias: the worst case at the decision equals learning from each bias vertex (exact for a
    target term, whose negated squared distance is concave in the bias). Ellipsoid: never above
    learning from sampled perturbations of the ellipsoid."""
    probes, W, Y = random_cycle(rng)
    goodness = Goodness([TargetDistance([1.0, 2.0])], horizon=3.0)
    radii = np.array([0.2, 0.3, 0.0, 0.0])
    d = make_formulation("sampling").solve(build(goodness, probes, W, Y, Bias(radii)))
    assert d.status == "optimal" and d.exhaustive["vertices"]
    vertices = [np.array([sx * radii[0], sy * radii[1], 0.0, 0.0])
                for sx in (-1, 1) for sy in (-1, 1)]
    brute = min(build(goodness, probes, W, Y + b, None).nominal_value(d.u[None])[0]
                for b in vertices)
    assert d.value == pytest.approx(brute, rel=1e-9, abs=1e-9)

    ball = Ellipsoid.ball(0.2, 4, components=[0, 1])
    e = make_formulation("sampling").solve(build(goodness, probes, W, Y, ball))
    assert e.status == "optimal"
    samples = []
    for _ in range(300):
        dz = rng.normal(size=(Y.shape[0], 2))
        dz *= 0.2 * rng.uniform(0.9, 1.0, size=(Y.shape[0], 1)) / np.linalg.norm(
            dz, axis=1, keepdims=True)
        dY = np.zeros_like(Y)
        dY[:, :2] = dz
        samples.append(build(goodness, probes, W, Y + dY, None).nominal_value(e.u[None])[0])
    assert e.value <= min(samples) + 1e-9
    assert e.value < build(goodness, probes, W, Y, None).nominal_value(e.u[None])[0]
