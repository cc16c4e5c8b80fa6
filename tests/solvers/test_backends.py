"""Backends: every supported numerical solver gives the same decisions under its defaults.

The backends not installed here (MOSEK is commercial) are skipped with the reason.
"""

from __future__ import annotations

from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest

from robust_myopic import Ball, Goodness, make_formulation
from robust_myopic.errors import UnknownOptionError, UnknownSolverError
from robust_myopic.jobs.common import capture_problems
from robust_myopic.problem import Problem
from robust_myopic.solvers.conic import backends, base
from robust_myopic.solvers.conic.backends import (
    BACKENDS,
    DEFAULT_OPTIONS,
    backend_options,
    installed_backends,
)
from robust_myopic.solvers.conic.base import SOLVERS
from robust_myopic.solvers.conic.direct import solve_cvxpy
from robust_myopic.studies.instances import InstanceSpec, random_problem
from robust_myopic.studies.scenarios import Example1Config, run_example1

from .test_conic import build_problem_like

#: The agreement asked of two backends: max |Δu| over the decisions, in input bounds.
AGREE = 1e-3

def _absent(name: str) -> pytest.MarkDecorator:
    """Skip when backend ``name`` is not installed, saying so."""
    return pytest.mark.skipif(name not in cp.installed_solvers(), reason=(
        f"{name} is not installed (cvxpy solvers: {cp.installed_solvers()})"))


#: The backends compared with Clarabel (each skipped when not installed).
OTHERS = [pytest.param(name, marks=_absent(name), id=name) for name in ("SCS", "MOSEK")]


def _bound(problem: Problem) -> float:
    """The input bound of ``problem`` (largest half-width of its decision box)."""
    box = problem.decision_set
    return float(np.max((box.upper - box.lower) / 2.0))


def _max_du(problems: list[Problem], formulation: str, solver: str) -> float:
    """Largest |u_solver - u_Clarabel| / bound over ``problems`` (one formulation object per
    backend, decisions in sequence as a controller makes them)."""
    ref = make_formulation(formulation)
    other = make_formulation(formulation, None, solver)
    worst = 0.0
    for problem in problems:
        a, b = ref.solve(problem), other.solve(problem)
        assert (a.fallback is None) == (b.fallback is None)
        worst = max(worst, float(np.max(np.abs(a.u - b.u))) / _bound(problem))
    return worst


@pytest.fixture(scope="module")
def example1_problems() -> list[Problem]:
    """The first eight decision problems of Example 1's robust run at e = 2 (Δ = 3): where
    SCS at cvxpy's default tolerance (1e-5) moved decisions by up to 1.35 % of the bound."""
    cfg = replace(Example1Config(), cycles=8)
    return capture_problems(lambda keep: run_example1(
        cfg, controller="robust", error=2.0, delta=3.0, formulation="box-socp",
        on_cycle=keep, audit=False))


def test_the_supported_backends_are_stated_and_the_installed_ones_accepted():
    assert SOLVERS == tuple(BACKENDS) == ("CLARABEL", "SCS", "MOSEK", "CODEGEN")
    assert set(DEFAULT_OPTIONS) == {"CLARABEL", "SCS", "MOSEK"}
    installed = installed_backends()
    assert "CLARABEL" in installed and "CODEGEN" in installed
    for name in installed:
        if name != "CODEGEN":
            assert make_formulation("box-socp", None, name.lower()).solver == name


def test_solver_options_override_the_defaults_key_by_key():
    scs = backend_options("SCS", {"eps_abs": 1e-3, "verbose": False})
    assert scs == {**DEFAULT_OPTIONS["SCS"], "eps_abs": 1e-3, "verbose": False}
    assert backend_options("SCS") == DEFAULT_OPTIONS["SCS"]
    assert backend_options("CLARABEL", {"max_iter": 50}) == {"max_iter": 50}
    # a dictionary value (MOSEK's parameters) is merged one level down the same way
    mosek = backend_options("MOSEK", {"mosek_params": {"MSK_IPAR_NUM_THREADS": 1}})
    assert mosek["mosek_params"] == {**DEFAULT_OPTIONS["MOSEK"]["mosek_params"],
                                     "MSK_IPAR_NUM_THREADS": 1}
    assert "MSK_IPAR_NUM_THREADS" not in DEFAULT_OPTIONS["MOSEK"]["mosek_params"]  # no aliasing
    # the formulation calls its backend with them: main, fallback and cut programs alike
    # (all go through ConicFormulation.run with host_options)
    if "SCS" in cp.installed_solvers():
        f = make_formulation("cutting-set", {"solver_options": {"eps_rel": 1e-4}}, "SCS")
        assert f.host_options == {**DEFAULT_OPTIONS["SCS"], "eps_rel": 1e-4}


def test_every_program_of_a_decision_is_solved_with_the_defaults(monkeypatch):
    """The fallback programs go through the same ``run`` (the same options) as the main one:
    an obstacle over the whole reach makes the decision fall back, so every program runs."""
    if "SCS" not in cp.installed_solvers():
        pytest.skip("SCS (a cvxpy dependency) is not installed")
    seen: list[dict[str, object]] = []

    def spy(prob: cp.Problem, solver: str, options: dict[str, object]):
        seen.append(dict(options))
        return solve_cvxpy(prob, solver, options)

    monkeypatch.setattr(base, "solve_cvxpy", spy)
    problem = random_problem(3)
    goodness = Goodness(list(problem.goodness.terms[:1]), horizon=problem.goodness.horizon,
                        obstacle=Ball(problem.check_points.c0.mean(axis=0), 1e4))
    decision = make_formulation("box-socp", None, "SCS").solve(
        build_problem_like(problem, goodness))
    assert decision.fallback is not None
    assert len(seen) >= 3 and all(opts == DEFAULT_OPTIONS["SCS"] for opts in seen)


def test_an_unknown_backend_names_the_parameter_and_the_fix():
    with pytest.raises(UnknownSolverError, match=r"solver 'GUROBI'.*not a supported backend"
                       r".*valid solvers are .*pass one as solver="):
        make_formulation("box-socp", None, "GUROBI")
    if "MOSEK" not in cp.installed_solvers():
        with pytest.raises(UnknownSolverError, match=r"MOSEK is not installed.*pip install mosek"):
            make_formulation("box-socp", None, "MOSEK")
    with pytest.raises(UnknownOptionError, match=r"solver_options \['eps_abs'\] are not "
                       r"Clarabel settings.*tol_gap_abs"):
        make_formulation("box-socp", {"solver_options": {"eps_abs": 1e-9}})
    assert backends.check_backend(None, "x") == "CLARABEL"


@pytest.mark.parametrize(("formulation", "solver"), [
    pytest.param(f, name, marks=_absent(name), id=f"{f}-{name}")
    for f, name in (("box-socp", "SCS"), ("box-socp", "MOSEK"), ("cutting-set", "MOSEK"))])
def test_backends_agree_on_captured_example1_problems(solver, formulation, example1_problems):
    assert _max_du(example1_problems, formulation, solver) <= AGREE


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="SCS stops at max_iters (optimal_inaccurate) on most of "
                   "the cutting-set programs of these problems at every eps from 1e-6 to 1e-8: "
                   "decisions 1.9e-3 to 1.2e-2 of the bound from Clarabel's, ~150 s for 8")
def test_scs_on_captured_example1_cutting_set_problems(example1_problems):
    if "SCS" not in cp.installed_solvers():
        pytest.skip("SCS (a cvxpy dependency) is not installed")
    assert _max_du(example1_problems, "cutting-set", "SCS") <= AGREE


@pytest.mark.parametrize("solver", OTHERS)
@pytest.mark.parametrize("formulation", ["box-socp", "cutting-set"])
def test_backends_agree_on_random_instances(solver, formulation):
    problems = [random_problem(seed, InstanceSpec(set_kind=kind))
                for seed, kind in ((0, "box"), (1, "ellipsoid"), (2, "random"))]
    assert _max_du(problems, formulation, solver) <= AGREE


@pytest.mark.slow
@pytest.mark.parametrize("solver", OTHERS)
def test_backends_fly_fig_s2_alike(solver):
    """Fig. s2 (``example1 --errors 0.5 1 1.5 2 2.5 --formulation box-socp``), every run closed
    loop: the same inputs within 1e-3 of the bound and the same outcomes."""
    for error in (0.5, 1.0, 1.5, 2.0, 2.5):
        for controller in ("nominal", "robust"):
            delta = 1.5 * error if controller == "robust" else None
            runs = [run_example1(Example1Config(), controller=controller, error=error,
                                 delta=delta, formulation="box-socp", solver=s, audit=False)
                    for s in ("CLARABEL", solver)]
            ua, ub = (np.array([c.u for c in r.cycles]) for r in runs)
            assert ua.shape == ub.shape
            assert np.max(np.abs(ua - ub)) <= AGREE * Example1Config().u_max
            a, b = (r.summary() for r in runs)
            assert a["collided"] == b["collided"]
            assert a["final_distance"] == pytest.approx(b["final_distance"], abs=1e-3)
