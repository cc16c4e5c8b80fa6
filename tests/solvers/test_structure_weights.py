"""A compiled conic problem holds the goodness weights as constants: reusing a formulation on
a problem with other weights must recompile, not optimise the last problem's objective."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robust_myopic.problem import Problem
from robust_myopic.solvers import make_formulation
from robust_myopic.solvers.conic.parameters import Structure
from robust_myopic.studies.instances import InstanceSpec, random_problem

SPEC = InstanceSpec(set_kind="box", uncertain_velocity=False)


def _weights(problem: Problem) -> tuple[float, ...]:
    return tuple(float(getattr(t, "tau", getattr(t, "weight", 1.0)))
                 for t in problem.goodness.terms)


def _pair() -> tuple[Problem, Problem]:
    """Two random problems of the same structure but for their weights (repulsion ``tau``)."""
    problems = [random_problem(seed, SPEC) for seed in range(40)]
    for a in problems:
        for b in problems:
            if a is not b and _weights(a) != _weights(b) and (
                    replace(Structure.of(a), weights=()) == replace(Structure.of(b), weights=())):
                return a, b
    pytest.skip("no two instances differing in their weights only")


@pytest.mark.parametrize("name", ["box-socp", "cutting-set"])
def test_a_reused_formulation_decides_like_a_fresh_one(name: str) -> None:
    first, second = _pair()
    reused = make_formulation(name)
    reused.solve(first)
    got = reused.solve(second)
    fresh = make_formulation(name).solve(second)
    assert got.value == pytest.approx(fresh.value, rel=1e-6, abs=1e-9)
    np.testing.assert_allclose(got.u, fresh.u, atol=1e-6)
