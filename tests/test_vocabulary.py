"""One decision vocabulary: statuses, fallbacks and exhaustive keys shared by every solver."""

from __future__ import annotations

from dataclasses import replace
from typing import get_args

import numpy as np
import pytest

from robust_myopic import Decision, InvalidParameterError, available_formulations, make_solver
from robust_myopic.decision import EXHAUSTIVE_KEYS, Fallback, Status
from robust_myopic.sim.record import CycleRecord
from robust_myopic.studies.instances import InstanceSpec, random_problem
from robust_myopic.studies.scenarios import Example1Config, run_example1


@pytest.mark.parametrize("name", available_formulations())
def test_every_solver_reports_the_same_exhaustive_keys_and_a_known_status(name):
    options = {"grid_budget": 64, "refine_levels": 1} if name == "sampling" else None
    for seed in range(3):
        decision = make_solver(name, options).solve(random_problem(seed, InstanceSpec()))
        assert tuple(decision.exhaustive) == EXHAUSTIVE_KEYS
        assert decision.status in get_args(Status)
        assert decision.fallback is None or decision.fallback in get_args(Fallback)
    # what each key claims, per kind of solver
    if name == "sampling":
        assert decision.exhaustive["safety"] and not decision.exhaustive["outer"]
    else:
        assert decision.exhaustive["outer"] and not decision.exhaustive["safety"]


def test_unknown_statuses_fallbacks_and_keys_are_refused():
    u = np.zeros(2)
    with pytest.raises(InvalidParameterError, match="status"):
        Decision(u=u, value=0.0, lower_bound=0.0, status="fine", formulation="x")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="fallback"):
        Decision(u=u, value=0.0, lower_bound=0.0, status="optimal", formulation="x",
                 fallback="random")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="exhaustive"):
        Decision(u=u, value=0.0, lower_bound=0.0, status="optimal", formulation="x",
                 exhaustive={"outer": True})


def test_keep_previous_and_the_cycle_record_built_from_a_decision():
    previous = np.array([0.25, -0.5])
    d = Decision.keep_previous(previous, "box-socp", "observation_nan", "sensor fault", 0.01)
    previous[0] = 9.0  # the decision keeps its own copy
    assert d.u.tolist() == [0.25, -0.5] and d.fallback == "previous" and d.value == -np.inf
    assert d.details == {"error": "sensor fault"} and tuple(d.exhaustive) == EXHAUSTIVE_KEYS
    rec = CycleRecord.from_decision(d, 3.0, np.zeros((3, 2)), d.u)
    assert (rec.t, rec.status, rec.fallback, rec.wall_time_s) == (3.0, "observation_nan",
                                                                  "previous", 0.01)
    # every status a closed-loop run records is in the vocabulary
    run = run_example1(replace(Example1Config(), cycles=3), controller="robust", error=1.0,
                       delta=1.5, formulation="box-socp")
    assert {c.status for c in run.cycles} <= set(get_args(Status))
