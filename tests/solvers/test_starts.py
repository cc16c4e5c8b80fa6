"""The start search and the pass test of a conic decision (``formulations/conic-common.md``,
"Nonconvex free space: passes and starts").

The independent judge is the exact reference (:class:`SamplingSolver`, no time limit): its
own grid, pattern search and polish, its exact inner worst case and exact safety test.
"""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic.errors import InvalidParameterError
from robust_myopic.goodness import ObstacleRepulsion
from robust_myopic.solvers import make_formulation
from robust_myopic.solvers.conic import passes
from robust_myopic.solvers.conic.passes import ACTIVE_TOL, PASS_GAIN_TOL, worth_another_pass
from robust_myopic.solvers.conic.starts import StartGrid, upper_bounds
from robust_myopic.solvers.exact import SAFE, screen
from robust_myopic.solvers.exact.sampling import SamplingSolver
from robust_myopic.studies.instances import InstanceSpec, random_problem, squashed_problem

BOX = InstanceSpec(set_kind="box", uncertain_velocity=False)
EXACT = SamplingSolver({"time_limit": None})

#: Problems with several basins: the issue's squashed-probe case, two model-error instances of
#: ``validate`` (indices 4 and 20 of seed 0) and two squashed-probe instances (13 and 36).
BASINS = {
    "squashed 33": lambda: squashed_problem(33, 33),
    "model-error 4": lambda: random_problem(100_004, InstanceSpec(side_information=True)),
    "squashed 13": lambda: squashed_problem(200_013, 13),
    "squashed 36": lambda: squashed_problem(200_036, 36),
    # the search's start ends 3.3 % below; the previous decision's chain, solved because the
    # bound at the previous decision beats that value, reaches the optimum
    "model-error 20": lambda: random_problem(100_020, InstanceSpec(side_information=True)),
    # the grid points nearest the optimum are ambiguous to the screen: the exact safety test
    # proves them safe (skipping them, the search's start ended 7.7 % below)
    "random 89": lambda: random_problem(89),
}

#: Cases whose previous decision's basin is the best one too.
PREVIOUS_IS_BEST = ("squashed 36", "model-error 20", "random 89")


@pytest.mark.parametrize("name", sorted(BASINS))
def test_the_start_search_finds_the_better_basin(name):
    problem = BASINS[name]()
    reference = EXACT.solve(problem).value
    decision = make_formulation("cutting-set").solve(problem)
    assert decision.status == "optimal"
    # the certified value (a lower bound of the exact worst case at u) within 1e-3 of the
    # exact reference's optimum, and the exact value at u no better than certified allows
    assert decision.value >= reference - 1e-3 * abs(reference)
    assert EXACT.evaluate(problem, decision.u)[0] >= decision.value - 1e-9
    previous_only = make_formulation("cutting-set", {"starts": 0}).solve(problem)
    if name not in PREVIOUS_IS_BEST:
        assert previous_only.value < reference - 0.05 * abs(reference)


def test_the_ambiguous_start_is_cutting_sets_alone_by_default():
    # random_problem(89): the best ambiguous candidate is proved safe and beats the certified
    # start, so it is a second start when asked for — and asked for by cutting-set only
    problem = random_problem(89)
    grid = StartGrid.of(problem, 1024)
    previous = problem.decision_set.clip(problem.reference_u)
    plain = grid.best(problem, previous, 1, ambiguous=False)
    both = grid.best(problem, previous, 1, ambiguous=True)
    assert len(plain) == 1 and len(both) == 2
    np.testing.assert_array_equal(both[0], plain[0])
    assert EXACT.evaluate(problem, both[1])[0] > EXACT.evaluate(problem, plain[0])[0]
    assert make_formulation("cutting-set").ambiguous_start
    assert not make_formulation("box-socp").ambiguous_start
    assert make_formulation("box-socp", {"ambiguous_start": True}).ambiguous_start
    with pytest.raises(InvalidParameterError, match="ambiguous_start must be True or False"):
        make_formulation("box-socp", {"ambiguous_start": "false"})

def test_a_safe_region_thinner_than_the_grid_is_found_about_the_previous_decision():
    # random_problem(174): the screen certifies no point of the coarse grid nor the previous
    # decision; the safe inputs form a sliver about 0.09 from the previous decision. The search
    # then looks at a finer grid about it (exact safety test) and the chain from there reaches
    # the exact reference's optimum; from the previous decision alone the decision falls back.
    problem = random_problem(174)
    grid = StartGrid.of(problem, 1024)
    previous = problem.decision_set.clip(problem.reference_u)
    candidates = np.vstack([grid.points, previous[None]])
    assert not np.any(screen(problem, candidates).status == SAFE)
    reference = EXACT.solve(problem).value
    decision = make_formulation("cutting-set").solve(problem)
    assert decision.status == "optimal"
    assert decision.value >= reference - 1e-3 * abs(reference)
    assert EXACT.evaluate(problem, decision.u)[0] >= decision.value - 1e-9
    assert make_formulation("cutting-set", {"starts": 0}).solve(problem).status != "optimal"


@pytest.mark.parametrize("seed", [1, 2, 6, 7])  # target-only, some grid point safe
def test_the_start_is_the_best_safe_candidate(seed):
    # target-only goodness on a box set: the bound is the exact worst case (the vertices), so
    # the search returns the exact argmax over the safe candidates — recomputed here point by
    # point with the exact reference's evaluation (-inf where its exact safety test fails)
    problem = random_problem(seed, BOX)
    assert not any(isinstance(t, ObstacleRepulsion) for t in problem.goodness.terms)
    grid = StartGrid.of(problem, 64)
    previous = problem.decision_set.clip(problem.reference_u)
    start = grid.best(problem, previous, 1)[0]
    candidates = np.vstack([grid.points, previous[None]])
    values = np.array([EXACT.evaluate(problem, u)[0] for u in candidates])
    best = float(values.max())
    assert np.isfinite(best)
    assert EXACT.evaluate(problem, start)[0] == pytest.approx(best, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("seed", [1, 2, 6, 7])
def test_a_search_for_more_starts_goes_on_where_the_last_stopped(seed):
    # cutting-set asks for the next start after a decision that ended next to a hard
    # constraint: the grid's second call returns what one call for two starts returns, with the
    # first search's exact checks not done again (the same count as that one call)
    problem = random_problem(seed, BOX)
    previous = problem.decision_set.clip(problem.reference_u)
    grid = StartGrid.of(problem, 64)
    first = grid.best(problem, previous, 1)
    second = grid.best(problem, previous, 2)
    fresh = StartGrid.of(problem, 64)
    alone = fresh.best(problem, previous, 2)
    assert len(second) == len(alone) and len(second) >= len(first)
    for a, b in zip(second, alone, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(second[0], first[0])
    key = (previous.tobytes(), True)
    assert (grid.rankings[key].stats.exact_evaluations
            == fresh.rankings[key].stats.exact_evaluations)


def test_upper_bounds_bound_the_exact_worst_case():
    # the least goodness over a few consistent perturbations is at least the worst case
    for seed in range(6):
        problem = random_problem(seed)
        grid = StartGrid.of(problem, 16).points[::3]
        bounds = upper_bounds(problem, grid)
        for u, bound in zip(grid, bounds, strict=True):
            value, lower, exhaustive = EXACT.evaluate(problem, u)
            assert lower <= bound  # the certified lower bound of the worst case, always
            if exhaustive:  # (seed 5 has a point the inner search does not finish)
                assert value <= bound + 1e-9 * (1 + abs(bound))
        assert np.all(bounds <= problem.nominal_value(grid) + 1e-12)


def test_the_pass_test():
    r, u = np.zeros(2), np.array([0.1, 0.0])
    assert not worth_another_pass(r, r + 1e-12, -1.0, 0.0, True)  # the same program
    assert worth_another_pass(r, u, -1.0, -1.0, True)  # a held row binds at u
    gain = 2.0 * PASS_GAIN_TOL * 2.0
    assert worth_another_pass(r, u, -1.0, -1.0 + gain, False)
    assert not worth_another_pass(r, u, -1.0, -1.0 + 0.4 * gain, False)
    assert worth_another_pass(r, u, -np.inf, -1.0, False)  # nothing certified before


def test_skipped_passes_lose_little(monkeypatch):
    # on random instances, wherever the test skips a pass, forcing every pass gives the same
    # status and a certified value better by at most 5e-3 relative (measured here: 1.2e-3 on
    # the 7 of 50 instances where a pass is skipped;
    # the test is a heuristic at u, not a proof: the repulsion directions move)
    problems = [random_problem(i) for i in range(25)]
    problems += [random_problem(i, BOX) for i in range(25)]
    skipping = make_formulation("box-socp", {"starts": 0})
    counts, decisions = [], []
    for problem in problems:
        before = skipping.solves
        decisions.append(skipping.solve(problem))
        counts.append(skipping.solves - before)
    monkeypatch.setattr(passes, "worth_another_pass", lambda *args: True)
    forced = make_formulation("box-socp", {"starts": 0})
    skipped = 0
    for problem, decision, count in zip(problems, decisions, counts, strict=True):
        before = forced.solves
        full = forced.solve(problem)
        assert decision.status == full.status
        if forced.solves - before > count:  # the test skipped a pass here
            skipped += 1
            assert decision.value >= full.value - 5e-3 * (1.0 + abs(full.value))
    assert skipped >= 3


@pytest.fixture(scope="module")
def guarded_landing_problems():
    """The first decision problems of the robust guarded landing (``bench``'s family): the
    glideslope guard's faces are the robust half-space rows that stop a pass."""
    from dataclasses import replace

    from robust_myopic.jobs.common import capture_problems
    from robust_myopic.studies.scenarios.asteroid import (
        AsteroidConfig,
        build_scene,
        run_asteroid,
    )

    config = replace(AsteroidConfig(), cycles=16, approach_guard=(2.0, 1.0, 4.0))
    scene = build_scene(config)
    return capture_problems(lambda keep: run_asteroid(
        config, scene=scene, controller="robust", error=2.0, delta=4.0, formulation="box-socp",
        on_cycle=keep))


def test_a_pass_stopped_by_an_unmoved_face_is_not_solved_again(monkeypatch,
                                                               guarded_landing_problems):
    # a held row active at the pass's solution that re-linearising chooses again unchanged
    # (a face of the guard) cannot let the next pass go further: skipping that pass decides
    # exactly as solving it (measured: the same inputs bit for bit on 30 cycles, 2.37 -> 1.73
    # solves per decision)
    moved: list[bool] = []
    real = passes.held_rows_moved

    def spy(comp, active, A, b):
        moved.append(real(comp, active, A, b))
        if active.size and not moved[-1]:  # the rows really are the same, slot by slot
            A_new, b_new = comp.pair_halfspaces
            np.testing.assert_allclose(A_new[active], A, rtol=1e-10, atol=1e-10)
            np.testing.assert_allclose(b_new[active], b, rtol=1e-10, atol=1e-10)
        return moved[-1]

    monkeypatch.setattr(passes, "held_rows_moved", spy)
    problems = guarded_landing_problems
    skipping = make_formulation("box-socp")
    decisions = [skipping.solve(problem) for problem in problems]
    monkeypatch.setattr(passes, "held_rows_moved", lambda comp, active, A, b: bool(active.size))
    forced = make_formulation("box-socp")
    full = [forced.solve(problem) for problem in problems]
    assert skipping.solves < forced.solves
    assert moved.count(False) >= 3
    for d, f in zip(decisions, full, strict=True):
        assert d.status == f.status
        np.testing.assert_allclose(d.u, f.u, rtol=0.0, atol=1e-6)
        assert d.value >= f.value - 1e-6 * (1.0 + abs(f.value))


def test_held_rows_moved_semantics(guarded_landing_problems):
    from robust_myopic.solvers.conic.passes import active_held_rows, held_rows_moved

    formulation = make_formulation("box-socp")
    problem = guarded_landing_problems[3]
    decision = formulation.solve(problem)
    comp = formulation._compiled
    assert comp is not None and comp.pair_index.size
    none = (np.zeros(0, dtype=int), np.zeros((0, 3)), np.zeros(0))
    assert not held_rows_moved(comp, *none)  # nothing was active
    row = int(comp.pair_index[0])
    A, b = comp.pair_halfspaces
    assert not held_rows_moved(comp, np.array([row]), A[[row]].copy(), b[[row]].copy())
    assert held_rows_moved(comp, np.array([row]), A[[row]] + 1e-6, b[[row]].copy())
    assert held_rows_moved(comp, np.array([row]), A[[row]].copy(), b[[row]] - 1e-6)
    unheld = np.setdiff1d(np.arange(b.size), comp.pair_index)
    if unheld.size:  # a slot no longer held moved
        assert held_rows_moved(comp, unheld[:1], A[unheld[:1]].copy(), b[unheld[:1]].copy())
    active, A_act, b_act = active_held_rows(comp, decision.u)
    slack = comp.pair_slack(decision.u)
    inactive = np.setdiff1d(comp.pair_index, active)
    assert np.all(slack[active] <= ACTIVE_TOL) and np.all(slack[inactive] > ACTIVE_TOL)
    np.testing.assert_array_equal(A_act, A[active])
    np.testing.assert_array_equal(b_act, b[active])


def test_rows_wait_for_a_pass_without_changing_a_decision(monkeypatch):
    # after a pass whose solution no held row binds, only the repulsion directions are
    # re-linearised to certify it again and test for another pass; the robust half-space
    # rows wait until a pass is solved. Re-linearising them every time (as before) decides
    # the same, with more row linearisations.
    from robust_myopic.solvers.conic import compiled

    calls = [0]
    real_rows = compiled.pair_rows

    def counted(*args, **kwargs):
        calls[0] += 1
        return real_rows(*args, **kwargs)

    monkeypatch.setattr(compiled, "pair_rows", counted)
    problems = [random_problem(i) for i in range(15)]
    problems += [random_problem(i, BOX) for i in range(15)]
    lazy = make_formulation("box-socp")
    decisions = [lazy.solve(problem) for problem in problems]
    lazy_calls = calls[0]

    real_repulsions = compiled.Compiled.assign_repulsions
    inside = [False]

    def full(self, problem, reference):  # the whole linearisation where the rows would wait
        if inside[0]:  # (assign itself writes the repulsions)
            return real_repulsions(self, problem, reference)
        inside[0] = True
        try:
            assert self.assign(problem, reference) == 0
        finally:
            inside[0] = False

    monkeypatch.setattr(compiled.Compiled, "assign_repulsions", full, raising=True)
    calls[0] = 0
    eager = make_formulation("box-socp")
    for problem, decision in zip(problems, decisions, strict=True):
        again = eager.solve(problem)
        assert again.status == decision.status
        np.testing.assert_array_equal(again.u, decision.u)
        assert again.value == decision.value
    assert lazy_calls < calls[0]
