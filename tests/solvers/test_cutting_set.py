"""The ``cutting-set`` formulation: joint worst case per perturbation, exact certified value.

Worst cases are checked against a dense brute-force grid of the uncertainty box written
here (no package bound or search reused), and against the issue's three instances.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from robust_myopic.errors import InvalidParameterError, UnknownOptionError
from robust_myopic.solvers import make_formulation
from robust_myopic.solvers.conic import cutting_set
from robust_myopic.solvers.exact.sampling import SamplingSolver
from robust_myopic.studies.instances import InstanceSpec, random_problem
from robust_myopic.studies.scenarios.asteroid import AsteroidConfig, build_scene, run_asteroid


def _brute_worst(problem, u, points=801):
    """Worst real-valued goodness at ``u`` over a dense grid of the box (K <= 2)."""
    K = problem.n_uncertain
    axes = [np.linspace(-1.0, 1.0, points)] * K
    Z = np.array(list(itertools.product(*axes)))
    pts = problem.term_points.points(np.asarray(u, dtype=float)[None], Z)  # (1, T, V, d)
    return float(problem.goodness.value(np.swapaxes(pts, 1, 2))[0].min())


@pytest.mark.parametrize("seed", [2, 7, 11, 21])
def test_certified_value_is_the_worst_case_at_the_returned_input(seed):
    problem = random_problem(seed)
    assert problem.is_box and problem.n_uncertain == 2
    d = make_formulation("cutting-set").solve(problem)
    assert d.status == "optimal"
    brute = _brute_worst(problem, d.u)
    # conservative: never above the true worst case (grid minimum >= true minimum) ...
    assert d.value <= brute + 1e-9 * (1 + abs(brute))
    # ... and exact: the grid (spacing 2.5e-3) is within 1e-4 relative of it
    assert d.value == pytest.approx(brute, rel=1e-4)
    exact, _, exhaustive = SamplingSolver().evaluate(problem, d.u)
    assert exhaustive and d.value == pytest.approx(exact, rel=1e-8)


def test_cutting_set_decision_is_within_one_percent_of_the_best_where_box_socp_is_not():
    """``random_problem(1017, m=3, box, one velocity sample)``: box-socp's gap was 1.21."""
    problem = random_problem(1017, InstanceSpec(m=3, set_kind="box", velocity_samples=1))
    ref = SamplingSolver()
    reference = ref.solve(problem)
    cut = make_formulation("cutting-set").solve(problem)
    box = make_formulation("box-socp").solve(problem)
    cut_exact = ref.evaluate(problem, cut.u)[0]
    box_exact = ref.evaluate(problem, box.u)[0]
    best = max(reference.value, cut_exact)
    assert (best - cut_exact) / abs(best) <= 0.01
    assert (best - box_exact) / abs(best) > 0.5  # the per-term bound's decision, for contrast


def test_cutting_set_finds_a_safe_input_where_box_socp_reports_infeasible():
    """``random_problem(1029, box, uncertain velocity)``: from the previous decision alone
    (``starts=0``) box-socp reports infeasible although a safe input of value -23.35 exists;
    cutting-set finds it (and so does box-socp from the start search's certified start)."""
    problem = random_problem(1029, InstanceSpec(set_kind="box", uncertain_velocity=True))
    box = make_formulation("box-socp", {"starts": 0}).solve(problem)
    assert box.status != "optimal"
    searched = make_formulation("box-socp").solve(problem)
    assert searched.status == "optimal"
    assert np.isfinite(SamplingSolver().evaluate(problem, searched.u)[0])
    d = make_formulation("cutting-set").solve(problem)
    assert d.status == "optimal"
    exact, _, exhaustive = SamplingSolver().evaluate(problem, d.u)
    assert np.isfinite(exact) and exhaustive  # safe: the exact test, not the half-spaces
    assert d.value <= exact + 1e-9 * abs(exact)
    assert exact >= -23.35 - 0.01 * 23.35


def test_reports_cuts_and_iterations():
    d = make_formulation("cutting-set", {"cuts": 4, "max_iterations": 3}).solve(random_problem(1))
    assert 1 <= d.details["cuts"] <= 4
    # two starts, and one more where the decision ends next to the hard constraint
    assert d.details["boundary_starts"] <= cutting_set.BOUNDARY_STARTS
    assert 1 <= d.details["cut_iterations"] <= 3 * (2 + d.details["boundary_starts"])


def test_bad_options_name_the_parameter():
    with pytest.raises(UnknownOptionError, match="cut_slots"):
        make_formulation("cutting-set", {"cut_slots": 4})
    with pytest.raises(InvalidParameterError, match="cuts"):
        make_formulation("cutting-set", {"cuts": 1})
    with pytest.raises(InvalidParameterError, match="cut_tol"):
        make_formulation("cutting-set", {"cut_tol": -1.0})
    with pytest.raises(ValueError, match="time_budget"):
        make_formulation("cutting-set", {"time_budget": 0.0})


def test_repair_moves_an_infeasible_solution_back_onto_the_rows():
    """A solution violating the robust half-space rows by solver tolerance is moved towards
    the (feasible) linearisation point just enough that every row holds; the exact safety
    test then agrees."""
    problem = random_problem(2)
    f = make_formulation("cutting-set")
    d = f.solve(problem)
    comp = f.compiled
    slack = comp.pair_slack(d.u)
    assert slack.size and slack.min() >= -1e-6
    ref = d.u
    # a point outside the rows: far along the direction that decreases the tightest row
    candidates = problem.decision_set.grid(9)
    worst = candidates[int(np.argmin([comp.pair_slack(c).min() for c in candidates]))]
    assert comp.pair_slack(worst).min() < 0
    fixed = f._repair(worst, ref)
    assert comp.pair_slack(fixed).min() >= 0.0
    assert np.isfinite(SamplingSolver().evaluate(problem, fixed)[0])  # exactly safe
    # as far along the segment as the rows allow: a little further violates one
    beyond = ref + (fixed - ref) * 1.01
    assert comp.pair_slack(beyond).min() < 0


def _landing_cycle(index: int, error: float = 2.0):
    """The problem of cycle ``index`` of ``validate``'s constant-error landing (box-socp
    drives, Δ = 2e), captured as :func:`robust_myopic.jobs.validate.asteroid_problems` does."""
    cfg = replace(AsteroidConfig(), cycles=index + 1)
    captured = []

    def keep(event):
        captured.append(event.controller.last_problem)

    run_asteroid(cfg, scene=build_scene(cfg), controller="robust", error=error,
                 delta=2.0 * error, formulation="box-socp", on_cycle=keep)
    return captured[index]


@pytest.mark.parametrize(("error", "index"), [(2.0, 37), (4.0, 23)])
def test_the_decision_does_not_depend_on_the_compiled_size(error, index):
    # landing cycle 37 (e = 2 m): the loop's stop was relative to 1 + |u| on inputs 1e-2 wide,
    # and the compiled size chose the decision (worst case -67.73 with 224 slots, -70.00 with
    # 256, -68.96 with 288: validate's cutting-set gap 0.018); cycle 23 of the e = 4 m landing
    # (validate's cycle 79): the loop stopped with the epigraph above the exact worst case when
    # the violated perturbation was already a cut (-951.25 with 192 slots, -953.61 with 256).
    # The stop is now relative to the decision box and needs no violated cut, so every size
    # gives the same input, no worse than the SDP's (an independent formulation) by the exact
    # reference's evaluation
    problem = _landing_cycle(index, error)
    judge = SamplingSolver({"time_limit": None})
    decisions = []
    for slots in (None, 256, 288, 512):
        f = make_formulation("cutting-set")
        if slots is not None:
            f.compile_exact(problem, slots)
        decisions.append(f.solve(problem))
    assert all(d.status == "optimal" for d in decisions)
    # the same input to the loop's own settle tolerance (MOVE_TOL of the box), the same value
    width = problem.decision_set.upper - problem.decision_set.lower
    for d in decisions[1:]:
        assert np.all(np.abs(d.u - decisions[0].u) <= cutting_set.MOVE_TOL * width)
        assert d.value == pytest.approx(decisions[0].value, rel=1e-7)
    value = judge.evaluate(problem, decisions[0].u)[0]
    sdp = judge.evaluate(problem, make_formulation("ellipsoid-sdp").solve(problem).u)[0]
    assert value >= sdp - 1e-6 * abs(sdp)


def test_a_decision_next_to_the_hard_constraint_tries_the_basin_across_it(monkeypatch):
    # cycle 45 of the e = 4 m landing (validate's landing source, index 101): the chain from the
    # previous decision ends on the safety boundary at -699.04 and the segment to the other
    # basin is unsafe; the exact reference finds -698.12 (gap 1.3e-3). The screen cannot
    # certify an input on the boundary, so the next searched start runs too and ends at -697.81
    problem = _landing_cycle(45, 4.0)
    judge = SamplingSolver({"time_limit": None})
    best = judge.solve(problem).value
    d = make_formulation("cutting-set").solve(problem)
    assert d.status == "optimal" and d.details["boundary_starts"] == 1
    exact = judge.evaluate(problem, d.u)[0]
    assert exact == pytest.approx(d.value, rel=1e-9)  # the value reported is the exact one
    assert exact >= best - 1e-3 * abs(best)
    # without the extra start the decision stays in the first basin, more than 1e-3 below
    monkeypatch.setattr(cutting_set, "BOUNDARY_STARTS", 0)
    alone = make_formulation("cutting-set").solve(problem)
    assert judge.evaluate(problem, alone.u)[0] < best - 1e-3 * abs(best)
