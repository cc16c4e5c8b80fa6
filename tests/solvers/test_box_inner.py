"""The exact inner minimum over a box: branch and bound against brute force.

The reference values are computed here independently: a dense grid of the box,
then a bounded Nelder-Mead-free refinement (scipy ``minimize`` with L-BFGS-B and
numerical gradients) from the best grid points — nothing of the package's
bound or search is reused.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize

from robust_myopic.goodness import ObstacleRepulsion
from robust_myopic.solvers.exact.box_inner import RepulsionPart, box_minimum
from robust_myopic.solvers.exact.inner import InnerMinimizer
from robust_myopic.studies.instances import InstanceSpec, random_problem


def _goodness(b, A, reps):
    def G(z):
        z = np.atleast_2d(z)
        r = b[None] + z @ A.T
        out = -np.sum(r * r, axis=1)
        for q, E, tau in reps:
            d = q[None] + z @ E.T
            out = out - tau / np.sum(d * d, axis=1)
        return out

    return G


def _brute(G, K, points):
    axes = [np.linspace(-1.0, 1.0, points)] * K
    Z = np.array(list(itertools.product(*axes)))
    v = G(Z)
    best = float(v.min())
    for i in np.argsort(v)[:8]:
        res = minimize(lambda x: float(G(x)[0]), Z[i], method="L-BFGS-B",
                       bounds=[(-1, 1)] * K, options={"ftol": 1e-15, "gtol": 1e-12})
        best = min(best, float(G(np.clip(res.x, -1, 1))[0]))
    return best


def _random_case(seed, K, reps_n=1):
    rng = np.random.default_rng(seed)
    b = rng.normal(size=2)
    A = 0.5 * rng.normal(size=(2, K))
    reps = []
    for _ in range(reps_n):
        E = 0.6 * rng.normal(size=(2, K))
        q = rng.normal(size=2)
        q *= (float(np.abs(E).sum()) + rng.uniform(0.1, 1.0)) / np.linalg.norm(q)
        reps.append((q, E, float(rng.uniform(0.2, 3.0))))
    return b, A, reps


@pytest.mark.parametrize("seed", range(12))
def test_branch_and_bound_matches_brute_force(seed):
    K = 1 + seed % 3
    b, A, reps = _random_case(seed, K, reps_n=1 + seed % 2)
    found = box_minimum(b, A, [RepulsionPart(q, E, tau) for q, E, tau in reps])
    G = _goodness(b, A, reps)
    brute = _brute(G, K, {1: 4001, 2: 201, 3: 41}[K])
    assert found.proved
    assert found.lower <= found.value
    # the proof holds: the certified lower bound is below every brute-force value ...
    assert found.lower <= brute + 1e-12
    # ... and the value is attained (G at z) and no worse than brute force to the tolerance
    assert G(found.z)[0] == pytest.approx(found.value, abs=1e-12)
    assert found.value <= brute + 1e-9 * (1 + abs(brute))


def test_minimum_inside_an_edge_is_found_where_vertices_miss_it():
    """A repulsion centre facing the middle of an edge: the worst case is inside it."""
    b = np.zeros(1)
    A = np.zeros((1, 2))
    q = np.array([0.0, 2.0])  # the point is 2 away from the centre at z = 0
    E = np.array([[1.0, 0.0], [0.0, 0.5]])  # z_1 moves across, z_2 towards the centre
    found = box_minimum(b, A, [RepulsionPart(q, E, 1.0)])
    # closest consistent point: z = (0, -1), distance 1.5 — not a vertex
    assert found.proved
    assert found.value == pytest.approx(-1.0 / 1.5**2, rel=1e-9)
    assert found.z == pytest.approx([0.0, -1.0], abs=1e-4)
    vertices = np.array(list(itertools.product((-1.0, 1.0), repeat=2)))
    G = _goodness(b, A, [(q, E, 1.0)])
    assert G(vertices).min() > found.value + 0.05


def test_exact_inner_minimum_equals_brute_force_off_the_vertices_of_a_bias_set():
    """``random_problem(1001, bias)``: vertex enumeration was 1.1 % optimistic at this input."""
    problem = random_problem(1001, InstanceSpec(set_kind="bias"))
    u = np.array([-0.25469311, -0.95465918])  # the sampling solver's input before the fix
    res = InnerMinimizer(problem).exact(u)
    c = problem.term_points.center(u[None])[0]
    E = problem.term_points.generators(u[None])[0]
    terms = problem.goodness.terms
    b = np.concatenate([np.sqrt(t.weight) * (c[i] - t.target) for i, t in enumerate(terms)
                        if not isinstance(t, ObstacleRepulsion)])
    A = np.vstack([np.sqrt(t.weight) * E[i] for i, t in enumerate(terms)
                   if not isinstance(t, ObstacleRepulsion)])
    reps = [(c[i] - t.center, E[i], t.tau) for i, t in enumerate(terms)
            if isinstance(t, ObstacleRepulsion)]
    brute = _brute(_goodness(b, A, reps), problem.n_uncertain, 2001)
    assert brute == pytest.approx(-1.18811, abs=2e-5)  # the value the issue reports
    assert res.exhaustive
    assert res.value == pytest.approx(brute, abs=1e-9)
    assert res.z == pytest.approx([1.0, -0.148], abs=2e-3)


def test_sampling_solver_is_exact_on_the_bias_instance():
    from robust_myopic.solvers import make_formulation

    problem = random_problem(1001, InstanceSpec(set_kind="bias"))
    decision = make_formulation("sampling").solve(problem)
    assert decision.exhaustive["inner"]
    res = InnerMinimizer(problem).exact(decision.u)
    assert decision.value == pytest.approx(res.value, abs=1e-12)


def test_cutoff_stops_early_without_claiming_a_proof():
    b, A, reps = _random_case(3, 2)
    parts = [RepulsionPart(q, E, tau) for q, E, tau in reps]
    full = box_minimum(b, A, parts)
    cut = box_minimum(b, A, parts, cutoff=full.value + 1.0)
    assert cut.value <= full.value + 1.0
    assert cut.boxes <= full.boxes


@pytest.mark.parametrize("seed", range(6))
def test_low_rank_search_over_the_zonotope_matches_brute_force(seed):
    """K = 6 scalars seen through 2 or 4 coordinates: the search runs in the image space."""
    rng = np.random.default_rng(100 + seed)
    K = 6
    E = 0.5 * rng.normal(size=(2, K))
    shared = seed % 2 == 0  # target and repulsion at the same point (rank 2), else rank 4 (z-space)
    A = E.copy() if shared else 0.5 * rng.normal(size=(2, K))
    b = rng.normal(size=2)
    q = rng.normal(size=2)
    q *= (float(np.abs(E).sum()) * rng.uniform(0.3, 0.9) + 0.2) / np.linalg.norm(q)
    tau = float(rng.uniform(0.2, 2.0))
    G = _goodness(b, A, [(q, E, tau)])
    found = box_minimum(b, A, [RepulsionPart(q, E, tau)])
    brute = _brute(G, K, 9)
    assert found.proved
    if found.value == -np.inf:  # a consistent point at the centre (to 1e-9 of the scale)
        assert np.linalg.norm(q + E @ found.z) <= 1e-9 * (1 + np.linalg.norm(q) + np.abs(E).sum())
        assert brute < -1e3
        return
    assert found.lower <= brute + 1e-12
    assert G(found.z)[0] == pytest.approx(found.value, abs=1e-9 * (1 + abs(found.value)))
    assert found.value <= brute + 1e-9 * (1 + abs(brute))
    assert np.all(np.abs(found.z) <= 1.0)


def test_low_rank_minimum_on_a_zonotope_edge():
    """Five scalars moving one point: the closest consistent point to the centre lies inside a
    zonotope edge, not at the image of a box vertex."""
    E = np.array([[1.0, 0.5, 0.25, 0.0, 0.0], [0.0, 0.0, 0.0, 0.3, 0.2]])
    q = np.array([0.0, 1.0])  # the edge y = -0.5 runs from x = -1.75 to 1.75 and faces the centre
    found = box_minimum(np.zeros(2), np.zeros((2, 5)), [RepulsionPart(q, E, 1.0)])
    assert found.proved
    assert found.value == pytest.approx(-1.0 / 0.5**2, rel=1e-9)
    assert (q + E @ found.z) == pytest.approx([0.0, 0.5], abs=1e-6)
