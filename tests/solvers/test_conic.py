"""Conic formulations: robust counterparts, S-lemma exactness, DPP, fallback, reuse."""

from __future__ import annotations

import itertools

import cvxpy as cp
import numpy as np
import pytest

from robust_myopic import Ball, Goodness, TargetDistance, build_problem, learn, make_formulation
from robust_myopic.solvers import formulations_tagged
from robust_myopic.solvers.conic.base import SAFETY_TOL
from robust_myopic.solvers.conic.ellipsoid_sdp import EllipsoidSDP
from robust_myopic.solvers.conic.parameters import TargetBlock
from robust_myopic.solvers.exact.sampling import SamplingSolver
from robust_myopic.studies.instances import InstanceSpec, random_problem
from robust_myopic.studies.scenarios import Example1Config, run_example1

CONIC = formulations_tagged("conic")


@pytest.mark.parametrize("name", CONIC)
def test_robust_halfspace_counterpart_equals_vertex_enumeration(name):
    for seed in range(6):
        problem = random_problem(seed, InstanceSpec(set_kind="box", uncertain_velocity=True))
        solver = make_formulation(name)
        solver.solve(problem)
        comp = solver.compiled
        A, b = comp.pair_halfspaces
        pts = problem.check_points
        Q = A.shape[0] // pts.n_points
        rho = np.tile(problem.check_radius, Q)
        rng = np.random.default_rng(seed)
        Z = np.array(list(itertools.product((-1.0, 1.0), repeat=problem.n_uncertain)))
        for u in rng.uniform(problem.decision_set.lower, problem.decision_set.upper, (3, 2)):
            P = pts.points(u[None], Z)[0]  # (P, V, d)
            P = np.tile(P, (Q, 1, 1))
            enumerated = np.min(np.einsum("pvd,pd->pv", P, A), axis=1) - b
            np.testing.assert_allclose(comp.pair_slack(u), enumerated, atol=1e-9)
            # the problem holds the rows that may be active (the rest: 1 >= 0), and the cvxpy
            # expression has the same value
            n_held = comp.pair_index.size
            slots = comp.pairs.evaluate(u)
            np.testing.assert_allclose(slots[:n_held], enumerated[comp.pair_index], atol=1e-9)
            source = comp.pair_index[0] if n_held else 0  # unused slots: a loosened copy
            assert np.all(slots[n_held:] >= enumerated[source] + 1 - 1e-9)
            comp.u.value = u
            np.testing.assert_allclose(comp.pairs.slack(comp.u).value, slots, atol=1e-9)
            # a row left out holds on the whole decision set
            dropped = np.setdiff1d(np.arange(enumerated.size), comp.pair_index)
            assert np.all(enumerated[dropped] > 0)
        # every half-space (before its rho + tol shift) is disjoint from the obstacle piece
        piece = problem.goodness.obstacle.pieces[0]
        center, radius = piece.balls[0]
        inside = center + rng.uniform(-radius, radius, size=(5000, 2))
        inside = inside[piece.contains(inside)]
        b_geo = b - rho - SAFETY_TOL
        assert np.all(inside @ A.T <= b_geo + 1e-9)


def test_s_lemma_sdp_is_exact_for_a_single_ellipsoid(rng):
    formulation = EllipsoidSDP()
    for _ in range(5):
        d, K, m = 2, 2, 1
        block = TargetBlock(d, K, m)
        u = cp.Variable(m)
        bound, cons, _ = formulation.target_bound(block, u, (K,))
        a0 = rng.normal(size=d)
        E0 = rng.normal(size=(d, K))
        block.assign(a0, np.zeros((d, m)), E0, np.zeros((d, K, m)))
        prob = cp.Problem(cp.Minimize(bound), [*cons, u == 0])
        prob.solve(solver="CLARABEL")
        th = np.linspace(0, 2 * np.pi, 400001)
        Z = np.c_[np.cos(th), np.sin(th)]
        dense = np.max(np.sum((a0 + Z @ E0.T) ** 2, axis=1))
        assert prob.value == pytest.approx(dense, rel=1e-6)


@pytest.mark.parametrize("name", CONIC)
def test_problem_is_dpp_and_compiled_once_across_cycles(name):
    seen = []

    def keep(event):
        seen.append((event.controller.formulation_object.compiled_problem,
                     event.decision.compile_time_s, event.decision.details["compilations"]))

    from dataclasses import replace

    cfg = replace(Example1Config(), cycles=6)
    run_example1(cfg, controller="robust", error=1.0, delta=1.5, formulation=name, on_cycle=keep)
    problems = {id(p) for p, _, _ in seen}
    assert len(problems) == 1
    assert seen[0][0].is_dcp(dpp=True)
    assert seen[0][1] > 0 and all(t == 0.0 for _, t, _ in seen[1:])
    assert all(c == 1 for _, _, c in seen)


@pytest.mark.parametrize("name", CONIC)
def test_fallback_is_used_and_recorded_when_infeasible(name):
    problem = random_problem(3)
    # an obstacle covering every reachable point makes the robust step infeasible
    obstacle = Ball(problem.check_points.c0.mean(axis=0), 1e4)
    goodness = Goodness(list(problem.goodness.terms[:1]), horizon=problem.goodness.horizon,
                        obstacle=obstacle)
    infeasible = build_problem_like(problem, goodness)
    decision = make_formulation(name).solve(infeasible)
    assert decision.status == "infeasible"
    assert decision.fallback in ("elastic", "max_clearance", "previous")
    assert not decision.feasible and np.all(np.isfinite(decision.u))
    assert infeasible.decision_set.contains(decision.u)


def build_problem_like(problem, goodness, uncertainty="box"):
    """Rebuild a random instance's problem with another goodness."""
    from robust_myopic import MechanicalPredictor, ProbeDesign
    from robust_myopic.inputs import InputBox

    rng = np.random.default_rng(0)
    m = problem.n_inputs
    probes = ProbeDesign.simplex(m, 0.1)
    W = probes.inputs(np.zeros(m))
    Y = np.cumsum(rng.normal(size=(m + 2, 2 * m)), axis=0)
    model = learn(Y, W, 0.5, probes)
    from robust_myopic import Box

    unc = Box([0.1] * (2 * m)) if uncertainty == "box" else None
    return build_problem(model, MechanicalPredictor(list(range(m)), list(range(m, 2 * m))),
                         goodness, probes, InputBox.symmetric(1.0, m), unc)


@pytest.mark.parametrize("name", CONIC)
def test_certified_value_is_conservative_and_decisions_are_safe(name):
    exact = SamplingSolver()
    checked = 0
    for seed in range(12):
        problem = random_problem(100 + seed)
        decision = make_formulation(name).solve(problem)
        if decision.status != "optimal":
            continue
        value, _, _ = exact.evaluate(problem, decision.u)
        assert np.isfinite(value), "a consistent trajectory of the conic decision collides"
        assert decision.value <= value + 1e-6 * max(1.0, abs(value))
        checked += 1
    assert checked >= 6


def test_unknown_solver_and_options():
    from robust_myopic import UnknownFormulationError, UnknownOptionError

    with pytest.raises(UnknownFormulationError, match="CLARABEL"):
        make_formulation("box-socp", solver="GUROBI")
    with pytest.raises(UnknownOptionError, match="passes"):
        make_formulation("ellipsoid-sdp", {"pases": 3})


def test_nominal_conic_without_uncertainty(rng):
    # K = 0: every formulation reduces to the same nominal program
    problem = random_problem(5)
    nominal = build_problem_like(
        problem, Goodness([TargetDistance([1.0, 1.0])], horizon=2.0), uncertainty=None
    )
    values = [make_formulation(n).solve(nominal).value for n in CONIC]
    assert np.ptp(values) < 1e-6 * max(1.0, abs(values[0]))
