"""Robust half-space pruning of the conic formulations: the same decisions from fewer rows.

A row whose lower bound over the decision set is positive holds everywhere on
it, so leaving it out of the compiled problem leaves the feasible set — and the
decision — unchanged. Checked against brute force (the bound) and against the
unpruned problem (the decisions), on random instances and on glideslope-guarded
landing cycles (13 obstacle pieces: more rows than the slots).
"""

from __future__ import annotations

import numpy as np
import pytest

import robust_myopic.solvers.conic.base as conic_base
from robust_myopic import make_formulation
from robust_myopic.solvers import formulations_tagged
from robust_myopic.solvers.conic.parameters import HalfspaceRows
from robust_myopic.studies.instances import InstanceSpec, random_problem
from robust_myopic.studies.scenarios.asteroid import AsteroidConfig, run_asteroid
from robust_myopic.uncertainty import block_slices


@pytest.mark.parametrize("blocks", [(1, 1, 1), (2, 3), (3,)])
def test_lower_bound_is_below_every_sampled_slack(rng, blocks):
    K, m, n = sum(blocks), 3, 40
    rows = HalfspaceRows(rng.normal(size=n) * 3, rng.normal(size=(n, m)),
                         rng.normal(size=(n, K)), rng.normal(size=(n, K, m)))
    lower, upper = np.array([-1.0, 0.0, 0.5]), np.array([1.0, 0.3, 2.0])
    slices = block_slices(blocks)
    bound = rows.lower_bound(lower, upper, slices)
    u = rng.uniform(lower, upper, size=(4000, m))
    corners = np.array(np.meshgrid(*zip(lower, upper, strict=True))).reshape(m, -1).T
    sampled = np.array([rows.evaluate(x, slices) for x in np.vstack([u, corners])])
    assert np.all(bound <= sampled.min(axis=0) + 1e-12)
    # and it is exact where nothing depends on u through the support term
    flat = HalfspaceRows(rows.g0, rows.g1, rows.W0, np.zeros_like(rows.W1))
    exact = np.array([flat.evaluate(x, slices) for x in corners]).min(axis=0)
    np.testing.assert_allclose(flat.lower_bound(lower, upper, slices), exact, atol=1e-12)


def _landing_problems(cycles: int = 3) -> list:
    """Every decision problem of the first cycles of a guarded robust landing (default body)."""
    problems = []
    orig = conic_base.ConicFormulation.solve

    def keep(self, problem):
        problems.append(problem)
        return orig(self, problem)

    conic_base.ConicFormulation.solve = keep  # type: ignore[method-assign]
    try:
        run_asteroid(AsteroidConfig(cycles=cycles), controller="robust", error=4.0, delta=8.0,
                     formulation="box-socp")
    finally:
        conic_base.ConicFormulation.solve = orig  # type: ignore[method-assign]
    return problems


@pytest.fixture(scope="module")
def landing_problems():
    return _landing_problems()


def _obstacle_problems(seeds: int, landing_problems: list) -> list:
    """Random box problems with three obstacle pieces, then the first two landing cycles."""
    return [random_problem(seed, InstanceSpec(set_kind="box", obstacles=3))
            for seed in range(seeds)] + landing_problems[:2]


#: The SOCP formulations, without cutting-set: its pruned and unpruned values differ by up to
#: 2.1e-6 relative (measured: random_problem(1, box, uncertain velocity)), past the 1e-6 checked
#: here. The SDP (not tagged "socp") is not checked either: measured on random_problem(2, m=3,
#: box) its pruned and unpruned decisions differ by 1.8e-3 in u, the pruned value 3.4e-3
#: (relative) above the unpruned (three passes each; the SDP's solutions violate rows by up to
#: about 6e-7, so the passes' paths part).
PRUNED = tuple(f for f in formulations_tagged("socp") if f != "cutting-set")


@pytest.mark.parametrize("name", PRUNED)
def test_pruned_decisions_equal_unpruned_ones(name, landing_problems):
    specs = [InstanceSpec(set_kind="box", uncertain_velocity=True), InstanceSpec(set_kind="bias"),
             InstanceSpec(m=3, set_kind="box")]
    problems = [random_problem(seed, spec) for seed in range(4) for spec in specs]
    problems += landing_problems
    pruned, full = make_formulation(name), make_formulation(name, {"prune": False})
    fewer = 0
    for problem in problems:
        a, b = pruned.solve(problem), full.solve(problem)
        assert a.status == b.status
        if np.isfinite(b.value):
            assert a.value == pytest.approx(b.value, rel=1e-6, abs=1e-7)
            np.testing.assert_allclose(a.u, b.u, atol=1e-5)  # flat optima: u to solver tol
        comp = pruned.compiled
        if comp.pairs is not None and comp.pair_slots < comp.pair_rows.n:
            fewer += 1
    assert fewer >= len(landing_problems)  # the guarded landings held fewer rows than pairs


def test_slots_grow_with_one_recompilation(landing_problems, monkeypatch):
    problem = landing_problems[0]
    monkeypatch.setattr(conic_base, "MIN_SLOTS", 1)
    monkeypatch.setattr(conic_base, "SLOT_STEP", 1)
    formulation = make_formulation("box-socp")
    formulation.compile(problem, need=1)  # too few slots for this problem's active rows
    assert formulation.compiled.pair_slots == 2
    decision = formulation.solve(problem)
    assert decision.details["recompiled"] and formulation.compilations == 2
    comp = formulation.compiled
    assert comp.pair_slots >= comp.pair_index.size > 2
    reference = make_formulation("box-socp", {"prune": False}).solve(problem)
    np.testing.assert_allclose(decision.u, reference.u, atol=1e-6)
    # certification checks every row, also the ones the problem does not hold
    slack = comp.pair_slack(decision.u)
    assert slack.size == comp.pair_rows.n > comp.pair_slots and np.all(slack >= -1e-6)


def test_second_landing_pass_reuses_the_grid_start(landing_problems):
    # the same problem data at a new reference (what a second landing pass with an unchanged
    # landing time solved; the controller now skips that pass, a caller may still do it):
    # when the start search picks the same grid start, its passes are reused, not solved again
    from dataclasses import replace

    formulation = make_formulation("box-socp")
    first = landing_problems[0]
    before = formulation.solve(first)
    assert before.details["grid_starts"] == 1
    second = replace(first, reference_u=first.decision_set.lower)  # a corner: not the start
    solves = formulation.solves
    decision = formulation.solve(second)
    assert decision.details["reused_starts"] == 1 and decision.details["grid_starts"] == 1
    assert formulation.solves == solves  # nothing solved again
    fresh = make_formulation("box-socp").solve(second)
    np.testing.assert_allclose(decision.u, fresh.u, atol=1e-6)
    assert decision.value == pytest.approx(fresh.value, rel=1e-6)


def test_box_redundant_pairs_are_safe_for_every_input_and_the_screen_is_unchanged(
        landing_problems, monkeypatch):
    import importlib

    from robust_myopic.solvers.exact import exact_piece_clearance

    screen_mod = importlib.import_module("robust_myopic.solvers.exact.screen")
    problems = _obstacle_problems(4, landing_problems)
    rng = np.random.default_rng(0)
    marked = 0
    for problem in problems:
        mask = screen_mod.box_redundant(problem)
        pieces = problem.goodness.obstacle.pieces
        pts = problem.check_points
        box = problem.decision_set
        # brute force: the exact clearance (SOCP) of marked pairs at random inputs of the box
        for u in rng.uniform(box.lower, box.upper, size=(3, box.dim)):
            c, E = pts.center(u[None])[0], pts.generators(u[None])[0]
            for k, q in np.argwhere(mask)[:: max(1, int(mask.sum()) // 25)]:
                s_star, _, ok = exact_piece_clearance(c[k], E[k], pieces[q],
                                                      float(problem.check_radius[k]),
                                                      problem.blocks)
                assert ok and s_star > 0
                marked += 1
        grid = box.grid(5 if box.dim <= 2 else 3)
        pruned = screen_mod.screen(problem, grid)
        with monkeypatch.context() as m:
            m.setattr(screen_mod, "box_redundant",
                      lambda p: np.zeros((p.check_points.n_points,
                                          len(p.goodness.obstacle.pieces)), dtype=bool))
            full = screen_mod.screen(problem, grid)
        np.testing.assert_array_equal(pruned.status, full.status)
        assert np.all(pruned.pending <= full.pending)
        assert np.all((pruned.constituent < 0) == mask[None])
    assert marked > 50


def test_screen_per_pair_slack_is_the_padded_constituent_maximum(landing_problems):
    """The screen reduces each piece's own columns; the padded array of
    ``constituent_slacks`` (computed apart) gives the same slack, constituent and status."""
    import importlib

    screen_mod = importlib.import_module("robust_myopic.solvers.exact.screen")
    problems = _obstacle_problems(3, landing_problems)
    decided_unsafe = pending = 0
    for problem in problems:
        box = problem.decision_set
        grid = box.grid(5 if box.dim <= 2 else 3)
        mask = screen_mod.box_redundant(problem)
        assert screen_mod.box_redundant(problem) is mask and not mask.flags.writeable
        scr = screen_mod.screen(problem, grid)
        slack, deepest = screen_mod.constituent_slacks(problem, grid, mask)
        best = np.where(mask[None], np.inf, slack.max(axis=3))
        np.testing.assert_array_equal(scr.pair_slack, best)
        np.testing.assert_array_equal(scr.constituent,
                                      np.where(mask[None], -1, slack.argmax(axis=3)))
        # unsafe where some deepest point lies in the inflated piece of an open pair
        rho = np.broadcast_to(problem.check_radius[None, :], best.shape[:2])
        unsafe = np.zeros(best.shape, dtype=bool)
        for q, piece in enumerate(problem.goodness.obstacle.pieces):
            open_ = best[:, :, q] <= 0
            for p in deepest[q]:
                unsafe[:, :, q][open_] |= piece.contains(p[open_], inflate=rho[open_])
        np.testing.assert_array_equal(scr.pending, (best <= 0) & ~unsafe)
        decided_unsafe += int(unsafe.any(axis=(1, 2)).sum())
        pending += int(scr.pending.sum())
    assert decided_unsafe > 0 and pending > 0  # both branches of the screen were exercised


def test_pair_slacks_are_the_entries_of_the_padded_array(landing_problems):
    """The polish's per-pair slacks equal ``constituent_slacks``' entries, at random inputs."""
    import importlib

    screen_mod = importlib.import_module("robust_myopic.solvers.exact.screen")
    rng = np.random.default_rng(3)
    checked = 0
    for problem in [random_problem(seed, InstanceSpec(set_kind="box", obstacles=3))
                    for seed in range(2)] + landing_problems[:2]:
        box = problem.decision_set
        for u in rng.uniform(box.lower, box.upper, size=(3, box.dim)):
            full = screen_mod.constituent_slacks(problem, u[None])[0][0]
            pairs = np.argwhere(np.isfinite(full).any(axis=-1))
            pick = pairs[rng.choice(len(pairs), size=min(40, len(pairs)), replace=False)]
            cols = np.array([rng.choice(np.flatnonzero(np.isfinite(full[k, q])))
                             for k, q in pick])
            got = screen_mod.pair_slacks(problem, u, pick, cols)
            np.testing.assert_array_equal(got, full[pick[:, 0], pick[:, 1], cols])
            checked += len(pick)
    assert checked > 200


def test_own_halfspaces_holding_equals_each_candidate_bounded_alone(landing_problems):
    """The piece's own candidates and which hold on the whole box, as the screen returns them
    (its half-space part kept per problem), against each candidate of
    ``candidate_halfspaces(project=False)`` folded and bounded on its own, at two different
    references (the cached part must not depend on them)."""
    import importlib

    screen_mod = importlib.import_module("robust_myopic.solvers.exact.screen")
    problems = _obstacle_problems(3, landing_problems)
    rng = np.random.default_rng(3)
    held = 0
    for problem in problems:
        pts = problem.check_points
        box = problem.decision_set
        slices = problem.block_slices()
        margin = problem.check_radius + 1e-6
        for u in (box.center, rng.uniform(box.lower, box.upper)):
            refs = pts.center(u[None])[0]
            got = screen_mod.own_halfspaces_holding(problem, refs, margin)
            for piece, (a, b, holds) in zip(problem.goodness.obstacle.pieces, got, strict=True):
                want_a, want_b = piece.candidate_halfspaces(refs, project=False)
                np.testing.assert_array_equal(a, want_a)
                np.testing.assert_array_equal(b, want_b)
                for c in range(want_a.shape[0]):
                    for k in range(refs.shape[0]):
                        row = HalfspaceRows.fold(want_a[c, k][None], want_b[c, k:k + 1]
                                                 + margin[k], pts.c0[k][None], pts.C[k][None],
                                                 pts.E0[k][None], pts.E1[k][None])
                        alone = bool(row.lower_bound(box.lower, box.upper, slices)[0] > 0)
                        assert holds[c, k] == alone
                        held += alone
    assert held > 0
