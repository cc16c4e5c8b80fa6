"""The elastic fallback of the conic formulations (soft robust half-spaces when infeasible).

Checked against brute force: on infeasible instances the elastic input's total
violation is no more than the least total violation on a dense grid of the
decision set (its first stage minimises it); on feasible ones the elastic
problem has the hard problem's optimum (no violation is allowed); and a check point
violated whatever the input no longer dictates the input, as it does for the
max-clearance input.
"""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import Ball, Goodness, make_solver
from robust_myopic.errors import InvalidParameterError
from robust_myopic.studies.instances import InstanceSpec, random_problem

from .test_conic import build_problem_like

CONIC = ["box-socp", "ellipsoid-socp", "ellipsoid-sdp"]


def _violation(formulation, u):
    slack = formulation._compiled.pair_slack(u)
    return float(np.sum(np.maximum(0.0, -slack)))


def _grid(box, k=41):
    return box.grid(k) if box.dim <= 2 else box.grid(9)


def _infeasible(seed: int):
    """A random instance with an obstacle ball over its first check point (infeasible)."""
    problem = random_problem(seed, InstanceSpec(set_kind="box", path_samples=2))
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0, 2 * np.pi)
    radius = rng.uniform(2.0, 4.0)
    probe = build_problem_like(problem, problem.goodness)
    centre = probe.check_points.c0[0] + radius * np.array([np.cos(angle), np.sin(angle)])
    goodness = Goodness(list(problem.goodness.terms[:1]), horizon=problem.goodness.horizon,
                        obstacle=Ball(centre, radius + 0.3))
    return build_problem_like(problem, goodness)


@pytest.mark.parametrize("name", CONIC)
def test_elastic_input_has_the_least_total_violation(name):
    tested = 0
    for seed in range(6):
        problem = _infeasible(seed)
        formulation = make_solver(name)
        decision = formulation.solve(problem)
        if decision.status != "infeasible":
            continue
        assert decision.fallback == "elastic"
        grid = _grid(problem.decision_set)
        best = min(_violation(formulation, u) for u in grid)
        mine = _violation(formulation, decision.u)
        assert mine <= best + 1e-3 * (1.0 + best)
        u_mc = formulation._fallbacks.max_clearance(problem)
        assert mine <= _violation(formulation, u_mc) * (1 + 1e-4) + 1e-6  # to solver tolerance
        tested += 1
    assert tested >= 3


@pytest.mark.parametrize("name", ["box-socp", "ellipsoid-sdp"])
def test_elastic_problem_has_the_hard_optimum_when_feasible(name):
    compared = 0
    for seed in range(8):
        problem = random_problem(seed, InstanceSpec(set_kind="box", uncertain_velocity=True))
        formulation = make_solver(name, {"starts": 0, "passes": 1})
        decision = formulation.solve(problem)
        if decision.status != "optimal" or formulation._compiled.pairs is None:
            continue
        u_el = formulation._fallbacks.elastic_input(problem)  # same linearisation as the decision
        np.testing.assert_allclose(u_el, decision.u, atol=2e-5)
        compared += 1
    assert compared >= 3


def test_max_clearance_fallback_is_kept_as_an_option():
    problem = _infeasible(0)
    decision = make_solver("box-socp", {"fallback": "max_clearance"}).solve(problem)
    assert decision.status == "infeasible" and decision.fallback == "max_clearance"
    with pytest.raises(InvalidParameterError, match="fallback"):
        make_solver("box-socp", {"fallback": "nearest"})
