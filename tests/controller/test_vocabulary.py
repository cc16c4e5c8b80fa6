"""One decision vocabulary: statuses, fallbacks and exhaustive keys shared by every solver."""

from __future__ import annotations

from dataclasses import replace
from typing import get_args

import numpy as np
import pytest

from robust_myopic import (
    Box,
    Decision,
    Goodness,
    HalfBall,
    InputBox,
    InvalidParameterError,
    MechanicalPredictor,
    MyopicController,
    ObstacleRepulsion,
    ProbeDesign,
    TargetDistance,
    UnknownFormulationError,
    UnknownSolverError,
    available_formulations,
    make_formulation,
    make_solver,
    run_closed_loop,
)
from robust_myopic.decision import EXHAUSTIVE_KEYS, Fallback, Status
from robust_myopic.sim.plant import DoubleIntegrator
from robust_myopic.sim.record import CycleRecord
from robust_myopic.studies.instances import InstanceSpec, random_problem
from robust_myopic.studies.scenarios import Example1Config, run_example1


@pytest.mark.parametrize("name", available_formulations())
def test_every_solver_reports_the_same_exhaustive_keys_and_a_known_status(name):
    options = {"grid_budget": 64, "refine_levels": 1} if name == "sampling" else None
    for seed in range(3):
        decision = make_formulation(name, options).solve(random_problem(seed, InstanceSpec()))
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


def test_every_formulation_takes_the_default_solver_by_name():
    """A formulation is swapped by name alone: each accepts ``solver="CLARABEL"`` (the sampling
    formulation's exact safety test solves its SOCPs with Clarabel) and decides as with the
    default solver."""
    problem = random_problem(0, InstanceSpec())
    for name in available_formulations():
        options = {"grid_budget": 64, "refine_levels": 1} if name == "sampling" else None
        a = make_formulation(name, options, "CLARABEL").solve(problem)
        b = make_formulation(name, options).solve(problem)
        np.testing.assert_array_equal(a.u, b.u)
        assert a.formulation == name


def test_the_readme_controller_runs_with_the_exact_reference_and_clarabel():
    """The README's controller with its formulation swapped for the exact reference."""
    goodness = Goodness([TargetDistance([0.0, 0.0]), ObstacleRepulsion([50.0, 0.0], tau=150.0)],
                        horizon=8.0, obstacle=HalfBall([50.0, 0.0], 15.0, normal=[0.0, 1.0]),
                        continuation=6.5, margin=0.3)
    controller = MyopicController(
        goodness, InputBox.symmetric(1.0, 2), ProbeDesign.simplex(2, 0.1), eps=0.5,
        predictor=MechanicalPredictor(position=[0, 1], velocity=[2, 3]),
        formulation="sampling", solver="CLARABEL",
        formulation_options={"grid_budget": 64, "refine_levels": 1},
        uncertainty=Box([0.0, 2.25, 0.0, 0.0]))
    assert controller.formulation_object.name == "sampling"
    record = run_closed_loop(DoubleIntegrator(2), controller, [100.0, 30.0, 0.0, 0.0],
                             cycles=2, position_index=[0, 1], target=[0.0, 0.0],
                             obstacle=goodness.obstacle)
    assert len(record.cycles) == 2
    assert all(c.status in get_args(Status) for c in record.cycles)


def test_a_solver_a_formulation_cannot_use_is_refused_saying_which_it_can():
    with pytest.raises(UnknownSolverError, match=r"solver must be None or 'CLARABEL'"):
        make_formulation("sampling", None, "SCS")
    with pytest.raises(UnknownSolverError, match="valid solvers are"):
        make_formulation("box-socp", None, "GUROBI")
    # until 0.2 it is also the class 0.1.0 raised, and a ValueError
    assert issubclass(UnknownSolverError, UnknownFormulationError)
    assert issubclass(UnknownSolverError, ValueError)
    with pytest.raises(UnknownFormulationError, match="valid formulations"):
        make_formulation("qp")


def test_the_old_names_still_work_and_say_they_are_deprecated():
    with pytest.warns(DeprecationWarning, match="make_formulation"):
        old = make_solver("box-socp")
    assert type(old) is type(make_formulation("box-socp"))
    from robust_myopic.solvers import Formulation, Solver
    from robust_myopic.solvers.exact.sampling import SamplingSolver as New
    from robust_myopic.solvers.exact.sampling import SamplingSolver as Old

    assert Solver is Formulation and Old is New
