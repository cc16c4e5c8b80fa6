"""The sampling solver finds known maximisers (analytic and brute force)."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import (
    Ball,
    FirstOrderPredictor,
    Goodness,
    HalfSpace,
    InputBox,
    ObstacleRepulsion,
    ProbeDesign,
    TargetDistance,
    build_problem,
    learn,
    make_formulation,
)

from ..helpers import collect, constant_system

F = np.array([0.3, -0.2])
G = np.array([[1.0, 0.4], [-0.3, 0.8]])
S = 2.0


def make_problem(goodness, y0=(1.0, 2.0)):
    plant = constant_system(F, G)
    probes = ProbeDesign.simplex(2, 0.05)
    W = probes.inputs(np.zeros(2))
    Y = collect(plant, y0, W, 0.1)
    model = learn(Y, W, 0.1, probes)
    problem = build_problem(model, FirstOrderPredictor([0, 1]), goodness, probes,
                            InputBox.symmetric(2.0, 2))
    return problem, Y[-1]


def test_unconstrained_maximiser_is_found_exactly():
    target = np.array([2.0, 1.0])
    problem, y = make_problem(Goodness([TargetDistance(target)], horizon=S))
    decision = make_formulation("sampling").solve(problem)
    u_star = np.linalg.solve(G, (target - y) / S - F)
    assert problem.decision_set.contains(u_star)
    np.testing.assert_allclose(decision.u, u_star, atol=1e-6)
    assert decision.value == pytest.approx(0.0, abs=1e-10)
    assert decision.status == "optimal" and decision.exhaustive["inner"]


def test_constrained_maximiser_is_the_projection_on_the_obstacle_boundary():
    target = np.array([2.0, 1.0])
    n = np.array([1.0, 1.0]) / np.sqrt(2)
    b = float(n @ target) - 0.5  # the target is inside the obstacle n·p >= b
    goodness = Goodness([TargetDistance(target)], horizon=S, obstacle=HalfSpace(n, b),
                        path_check=False)
    problem, y = make_problem(goodness)
    decision = make_formulation("sampling").solve(problem)
    p_opt = target - 0.5 * n
    u_opt = np.linalg.solve(G, (p_opt - y) / S - F)
    np.testing.assert_allclose(decision.u, u_opt, atol=1e-5)
    assert decision.value == pytest.approx(-0.25, abs=1e-5)
    assert decision.value < -0.25 + 1e-12  # never inside the obstacle


def test_nonconvex_goodness_beats_a_dense_brute_force_grid():
    target = np.array([6.0, 3.0])
    ball = Ball([4.0, 3.0], 1.0)
    goodness = Goodness(
        [TargetDistance(target), ObstacleRepulsion(ball.center, 2.0)], horizon=S, obstacle=ball,
        path_check=False,
    )
    problem, y = make_problem(goodness)
    decision = make_formulation("sampling").solve(problem)
    # independent brute force: evaluate G on a 401 x 401 grid of the decision set
    box = problem.decision_set
    axes = [np.linspace(lo, hi, 401) for lo, hi in zip(box.lower, box.upper, strict=True)]
    U = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    p = y + S * (F + U @ G.T)
    value = -np.sum((p - target) ** 2, axis=1) - 2.0 / np.sum((p - ball.center) ** 2, axis=1)
    value[np.linalg.norm(p - ball.center, axis=1) <= 1.0] = -np.inf
    assert decision.value >= value.max() - 1e-9
    p_dec = y + S * (F + G @ decision.u)
    assert np.linalg.norm(p_dec - ball.center) > 1.0


def test_infeasible_problem_returns_max_clearance_fallback():
    # the obstacle covers every reachable look-ahead point
    goodness = Goodness([TargetDistance([0.0, 0.0])], horizon=S, obstacle=Ball([1.0, 2.0], 50.0),
                        path_check=False)
    problem, _ = make_problem(goodness)
    decision = make_formulation("sampling", {"fallback": "max_clearance"}).solve(problem)
    assert decision.status == "infeasible" and decision.fallback == "max_clearance"
    assert not decision.feasible and np.all(np.isfinite(decision.u))
    assert problem.decision_set.contains(decision.u)


@pytest.mark.parametrize("seed", [13, 15, 16, 19])
def test_lazy_branch_and_bound_finds_the_best_exact_candidate(seed):
    """``best_of`` screens only what its bound does not discard; its value is the
    brute-force maximum of the exact worst case over every candidate (each one screened
    and evaluated on its own by ``evaluate``)."""
    from robust_myopic.solvers.exact.inner import InnerMinimizer
    from robust_myopic.solvers.exact.search import SearchStats, best_of
    from robust_myopic.studies.instances import InstanceSpec, random_problem

    problem = random_problem(seed, InstanceSpec(set_kind="box", obstacles=3))
    solver = make_formulation("sampling")
    box = problem.decision_set
    U = np.vstack([box.grid(11 if box.dim <= 2 else 5),  # more than one screened block
                   np.random.default_rng(seed).uniform(box.lower, box.upper, (40, box.dim))])
    brute = np.array([solver.evaluate(problem, u)[0] for u in U])
    inner = InnerMinimizer(problem, solver.vertex_cap)
    # the candidates of largest bound are unsafe (seed 19: more than a screened block of them)
    assert not np.isfinite(brute[np.argmax(inner.upper(U))]) and np.isfinite(brute).any()
    i, value, _ = best_of(problem, inner, U, SearchStats(), -np.inf)
    assert i is not None and value == pytest.approx(brute.max(), rel=1e-9, abs=1e-12)
    assert brute[i] == pytest.approx(brute.max(), rel=1e-9, abs=1e-12)
    # with the best value as incumbent nothing beats it; with a lower one the best is found
    assert best_of(problem, inner, U, SearchStats(), float(brute.max()))[0] is None
    second = np.sort(np.unique(brute[np.isfinite(brute)]))
    if second.size > 1:
        j, v, _ = best_of(problem, inner, U, SearchStats(), float(second[-2]))
        assert j is not None and v == pytest.approx(brute.max(), rel=1e-9, abs=1e-12)


def test_elastic_fallback_is_the_best_worst_case_among_the_admissible_grid_points():
    """The elastic fallback (default): with every input uncertified (an advisory square holds every
    look-ahead point), the decision is the grid point of best exact worst case (brute force
    over every point) among those of least hard violation whose advisory violation keeps at
    most half of the previous input's excess."""
    from robust_myopic.obstacles import Polytope, Union
    from robust_myopic.solvers.conic.fallback import ADVISORY_HOLD
    from robust_myopic.solvers.exact import screen
    from robust_myopic.solvers.exact.inner import InnerMinimizer

    square = Polytope([([1.0, 0.0], -10.0), ([-1.0, 0.0], -10.0), ([0.0, 1.0], -10.0),
                       ([0.0, -1.0], -10.0)], advisory=True)
    goodness = Goodness([TargetDistance([0.0, 0.0])], horizon=S,
                        obstacle=Union([Ball([4.0, 1.0], 2.0), square]), path_check=False)
    problem, _ = make_problem(goodness)
    solver = make_formulation("sampling", {"grid_budget": 400})  # elastic by default
    decision = solver.solve(problem)
    assert decision.status == "infeasible" and decision.fallback == "elastic"
    box = problem.decision_set
    grid = np.vstack([box.grid(solver.points_per_axis(box.dim)), box.clip(problem.reference_u)])
    violation = np.maximum(0.0, -screen(problem, grid).pair_slack)
    hard, soft = violation[:, :, 0].sum(axis=1), violation[:, :, 1].sum(axis=1)
    ok = hard <= hard.min() * (1 + 1e-6) + 1e-9
    cap = soft[ok].min() + ADVISORY_HOLD * (soft[-1] - soft[ok].min())
    ok &= soft <= cap * (1 + 1e-6) + 1e-9
    assert 1 < ok.sum() < grid.shape[0]  # a real choice
    inner = InnerMinimizer(problem, solver.vertex_cap)
    values = np.array([inner.exact(u).value if keep else -np.inf
                       for u, keep in zip(grid, ok, strict=True)])
    assert values[np.flatnonzero(np.all(grid == decision.u, axis=1))[0]] == pytest.approx(
        values.max(), rel=1e-12)
    # the max-clearance option: another point here
    other = make_formulation("sampling", {"grid_budget": 400, "fallback": "max_clearance"}).solve(
        problem)
    assert other.fallback == "max_clearance" and not np.allclose(other.u, decision.u)
    with pytest.raises(ValueError, match="fallback"):
        make_formulation("sampling", {"fallback": "closest"})


def test_the_exact_reference_has_a_default_time_budget_and_keeps_a_certified_input():
    from robust_myopic.errors import RobustMyopicError
    from robust_myopic.solvers.exact.sampling import DEFAULT_TIME_LIMIT, SamplingSolver
    from robust_myopic.studies.instances import random_problem

    assert SamplingSolver().options()["time_limit"] == DEFAULT_TIME_LIMIT
    unlimited = SamplingSolver({"time_limit": None})
    assert unlimited.options()["time_limit"] is None
    stopped = 0
    for seed in range(6):
        problem = random_problem(500 + seed)
        full = unlimited.solve(problem)
        if full.status != "optimal":
            continue
        quick = SamplingSolver({"time_limit": 1e-9}).solve(problem)
        assert quick.status == "optimal" and quick.details["time_limited"]
        assert not quick.exhaustive["outer"] and not full.details["time_limited"]
        value, _, _ = unlimited.evaluate(problem, quick.u)  # certified: its own value
        assert value == pytest.approx(quick.value, rel=1e-9, abs=1e-12)
        assert quick.value <= full.value + 1e-12 * max(1.0, abs(full.value))
        stopped += 1
    assert stopped >= 3
    for bad in (0.0, -1.0, "soon"):
        with pytest.raises(RobustMyopicError, match="time_limit"):
            SamplingSolver({"time_limit": bad})
