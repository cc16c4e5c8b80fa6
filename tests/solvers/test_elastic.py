"""The elastic fallback of the conic formulations (soft robust half-spaces when infeasible).

Checked against brute force: on infeasible instances the elastic input's total
violation is no more than the least total violation on a dense grid of the
decision set (its first stage minimises it); on feasible ones the elastic
problem has the hard problem's optimum (no violation is allowed); and a check point
violated whatever the input no longer dictates the input, as it does for the
max-clearance input.
"""

from __future__ import annotations

import re
from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest

from robust_myopic import Ball, Goodness, make_formulation
from robust_myopic.errors import InvalidParameterError
from robust_myopic.solvers.conic import ConicFormulation
from robust_myopic.solvers.conic.fallback import (
    ADVISORY_HOLD,
    ADVISORY_TOL,
    Fallbacks,
    advisory_cap,
)
from robust_myopic.solvers.conic.reuse import Chain
from robust_myopic.solvers.conic.rows import SAFETY_TOL
from robust_myopic.studies.instances import InstanceSpec, random_problem
from robust_myopic.studies.scenarios.example1 import Example1Config, run_example1

from .test_conic import build_problem_like

CONIC = ["box-socp", "ellipsoid-socp", "ellipsoid-sdp"]


def _violation(formulation, u):
    slack = formulation.compiled.pair_slack(u)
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
        formulation = make_formulation(name)
        decision = formulation.solve(problem)
        if decision.status != "infeasible":
            continue
        assert decision.fallback == "elastic"
        grid = _grid(problem.decision_set)
        best = min(_violation(formulation, u) for u in grid)
        mine = _violation(formulation, decision.u)
        assert mine <= best + 1e-3 * (1.0 + best)
        u_mc = formulation.fallbacks.max_clearance(problem)
        assert mine <= _violation(formulation, u_mc) * (1 + 1e-4) + 1e-6  # to solver tolerance
        tested += 1
    assert tested >= 3


@pytest.mark.parametrize("name", ["box-socp", "ellipsoid-sdp"])
def test_elastic_problem_has_the_hard_optimum_when_feasible(name):
    compared = 0
    for seed in range(8):
        problem = random_problem(seed, InstanceSpec(set_kind="box", uncertain_velocity=True))
        formulation = make_formulation(name, {"starts": 0, "passes": 1})
        decision = formulation.solve(problem)
        if decision.status != "optimal" or formulation.compiled.pairs is None:
            continue
        u_el = formulation.fallbacks.elastic_input(problem)  # same linearisation as the decision
        np.testing.assert_allclose(u_el, decision.u, atol=2e-5)
        compared += 1
    assert compared >= 3


def test_max_clearance_fallback_is_kept_as_an_option():
    problem = _infeasible(0)
    decision = make_formulation("box-socp", {"fallback": "max_clearance"}).solve(problem)
    assert decision.status == "infeasible" and decision.fallback == "max_clearance"
    with pytest.raises(InvalidParameterError, match="fallback"):
        make_formulation("box-socp", {"fallback": "nearest"})


def _square(centre, half, advisory):
    from robust_myopic.obstacles import Polytope

    x, y = centre
    return Polytope([((1.0, 0.0), x - half), ((-1.0, 0.0), -(x + half)),
                     ((0.0, 1.0), y - half), ((0.0, -1.0), -(y + half))], advisory=advisory)


def test_advisory_rows_may_keep_the_previous_inputs_violation_the_others_may_not():
    """The elastic cap of advisory pieces (the approach guard's wedges): the larger of their
    violation at the least-violation input plus part of the previous input's excess
    (:func:`advisory_cap`); the other pieces' rows keep their violation at the
    least-violation input."""
    from robust_myopic.obstacles import Union

    tested = differs = 0
    for seed in range(6):
        base = _infeasible(seed)
        probe = build_problem_like(base, base.goodness)
        square = probe.check_points.c0[-1]
        decisions = {}
        for advisory in (True, False):
            obstacle = Union([base.goodness.obstacle, _square(square, 1.5, advisory)])
            goodness = Goodness(list(base.goodness.terms), horizon=base.goodness.horizon,
                                obstacle=obstacle)
            problem = build_problem_like(base, goodness)
            formulation = make_formulation("box-socp")
            decision = formulation.solve(problem)
            decisions[advisory] = decision
            if decision.status != "infeasible" or not advisory:
                continue
            assert decision.fallback == "elastic"
            comp = formulation.compiled
            st = comp.structure
            assert st.advisory == (1,)
            soft = np.arange(st.n_checks * st.pieces) // st.n_checks == 1

            def parts(u, comp=comp, soft=soft, problem=problem):
                v = np.maximum(0.0, -comp.pair_slack(problem.decision_set.clip(u)))
                return float(v[soft].sum()), float(v[~soft].sum())

            least = formulation.fallbacks.least
            soft_least, hard_least = parts(np.asarray(least.u.value, dtype=float))
            soft_prev, _ = parts(problem.reference_u)
            soft_u, hard_u = parts(decision.u)
            assert hard_u <= hard_least * (1 + 1e-5) + 1e-6
            cap = advisory_cap(soft_least, soft_prev)
            assert soft_u <= cap * (1 + 1e-5) + 1e-6
            tested += 1
        if decisions[True].status == "infeasible":
            differs += not np.allclose(decisions[True].u, decisions[False].u, atol=1e-6)
    assert tested >= 3 and differs >= 1


@pytest.mark.parametrize(("least", "before", "tol", "expected"), [
    (1.0, 3.0, 0.1, 2.0),      # large excess: half of it is kept
    (1.0, 1.05, 0.1, 1.05),    # excess under the tolerance: kept whole
    (1.0, 1.16, 0.1, 1.1),     # half (0.08) below the tolerance: the tolerance
    (1.0, 0.5, 0.1, 1.0),      # previous input better than the least: the least
    (1.0, 1.05, 0.0, 1.025),   # no tolerance (the grid's rule): half
    (0.0, 0.0, 0.1, 0.0),
])
def test_advisory_cap_keeps_half_the_excess_or_all_of_a_small_one(least, before, tol, expected):
    """The cap against the rule written out by hand: least + max(h·excess, min(excess, tol))."""
    assert ADVISORY_HOLD == 0.5 and ADVISORY_TOL == 0.1
    assert advisory_cap(least, before, tol=tol) == pytest.approx(expected, abs=1e-15)


def _chain(statuses, rejected=()):
    return Chain(statuses=list(statuses), rejected=list(rejected))


def test_fallback_outcome_follows_the_per_solve_statuses():
    problem = _infeasible(0)
    formulation = make_formulation("box-socp")
    assert isinstance(formulation, ConicFormulation)
    fallbacks = Fallbacks(formulation, formulation.compile_exact(problem))
    slack = "worst robust slack -9.6e-07 m below the certificate's -5e-07 m"
    status, reason = fallbacks.outcome([_chain(["optimal", "optimal"], [slack, slack]),
                                        _chain(["optimal_inaccurate"], [slack])])
    assert status == "uncertified" and reason.startswith("uncertified: every solve (3)")
    assert reason.count(slack) == 3
    status, reason = fallbacks.outcome([_chain(["infeasible"]), _chain(["optimal"], [slack])])
    assert status == "infeasible" and reason.startswith("infeasible; solved but uncertified")
    status, reason = fallbacks.outcome([_chain(["optimal", "solver_error: ValueError: x"],
                                               [slack])])
    assert status == "solver_error" and reason.startswith("solver_error: ValueError: x")
    assert fallbacks.outcome([]) == ("solver_error", "no solve")


def test_solutions_that_fail_the_certificate_make_an_uncertified_decision():
    """SCS, a first-order solver, at a loose tolerance (1e-2) returns "optimal" solutions that
    violate a robust half-space by centimetres on the fourth cycle of Example 1's robust run
    (the third before the start search): the decision is recorded as uncertified with the
    worst slack, not as a solver error whose reason is "optimal"."""
    if "SCS" not in cp.installed_solvers():
        pytest.skip("SCS (a cvxpy dependency) is not installed")
    kept = []
    run_example1(replace(Example1Config(), cycles=6), controller="robust", error=1.5,
                 delta=2.25, formulation="box-socp",
                 on_cycle=lambda ev: kept.append(ev.controller.last_problem))
    loose = {"solver_options": {"eps_abs": 1e-2, "eps_rel": 1e-2}}
    decisions = [make_formulation("box-socp", loose, "SCS").solve(problem) for problem in kept]
    uncertified = [d for d in decisions if d.status == "uncertified"]
    assert uncertified
    for d in uncertified:
        assert d.fallback == "elastic" and not np.isfinite(d.value)
        assert all(s in ("optimal", "optimal_inaccurate") for s in d.details["statuses"])
        worst = [float(x) for x in
                 re.findall(r"worst robust slack (\S+) m", d.details["fallback_reason"])]
        assert worst and max(worst) < -SAFETY_TOL / 2


def test_elastic_fallback_drops_the_repulsion_terms_when_they_make_it_infeasible(monkeypatch):
    # The unicycle scene with side probes of 0.5 m/s, e = 0.3 m (seed 2) and the plain model
    # window (its side information without the body-frame rotation, which narrows the model
    # so that this cycle is no longer infeasible): on its third cycle the set reaches the
    # disk's repulsion centre, so no input gives the repulsion term's robust distance its
    # floor and the elastic program is infeasible. The fallback used to be the max-clearance
    # input (1.11, 0.43) m/s, forward into the disk (the run collided); now the elastic
    # program without the repulsion terms gives the least violation.
    from robust_myopic.side_information import SideInformation
    from robust_myopic.solvers.conic.compiled import Compiled
    from robust_myopic.studies.scenarios import unicycle
    from robust_myopic.studies.scenarios.unicycle import UnicycleConfig, run_unicycle

    monkeypatch.setattr(unicycle, "UNICYCLE", SideInformation(
        0.0, [[0.0, 1.0], [0.0, 0.0]], blocks=[[0, 1], [2]], source="plain window"))
    captured = []
    run_unicycle(replace(UnicycleConfig(cycles=3), side_probe_size=0.5), error=0.3, delta=0.3,
                 seed=2, audit=False,
                 on_cycle=lambda ev: captured.append(ev.controller.last_problem))
    problem = captured[2]
    formulation = make_formulation("box-socp")
    decision = formulation.solve(problem)
    assert decision.status == "infeasible" and decision.fallback == "elastic"
    with_repulsion = Compiled(formulation, problem, formulation.compiled.pair_slots,
                              elastic=True)
    with_repulsion.copy_values_from(formulation.compiled)
    with_repulsion.box.assign(problem.fallback_box.lower, problem.fallback_box.upper)
    with_repulsion.cap.value = 1e6  # any violation allowed: still infeasible
    assert formulation.run(with_repulsion.program)[0] not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    best = min(_violation(formulation, u) for u in _grid(problem.decision_set))
    assert _violation(formulation, decision.u) <= best + 1e-3 * (1.0 + best)
    assert decision.u[0] < 0.1  # it stops instead of driving on
