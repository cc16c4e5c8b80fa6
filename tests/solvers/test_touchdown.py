"""Per-trajectory touchdown: each consistent trajectory's own surface crossing."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import (
    Bias,
    Box,
    Goodness,
    InputBox,
    MechanicalPredictor,
    ProbeDesign,
    build_problem,
    learn,
)
from robust_myopic.errors import InvalidParameterError
from robust_myopic.goodness import LandingTerm
from robust_myopic.sim.plant import DoubleIntegrator
from robust_myopic.solvers import formulations_tagged, make_formulation
from robust_myopic.solvers.exact.touchdown import (
    landing_worst_case,
    path_touchdown,
    touchdown_points,
)
from robust_myopic.solvers.exact.touchdown_bound import (
    BOUND_TOL_M,
    BOUND_TOL_REL,
    touchdown_bound,
)
from robust_myopic.studies.validation import touchdown_certified_value, touchdown_value

from ..helpers import collect

SITE = np.zeros(3)
UP = np.array([0.0, 0.0, 1.0])


def test_straight_and_curved_paths_cross_the_plane_where_the_closed_form_says():
    term = LandingTerm(SITE, UP, t_max=500.0)
    # straight descent: 50 m up, 1 m/s down, 2 m/s along x -> lands at s = 50, x = 0
    p, s = path_touchdown([100.0, 0.0, 50.0], [-2.0, 0.0, -1.0], [0.0, 0.0, 0.0], term)
    assert s == pytest.approx(50.0) and np.allclose(p, [0.0, 0.0, 0.0])
    # accelerating descent: 50 - s - 0.01 s² = 0
    p, s = path_touchdown([0.0, 0.0, 50.0], [1.0, 0.0, -1.0], [0.0, 0.0, -0.01], term)
    root = (-1.0 + np.sqrt(1.0 + 4 * 0.01 * 50.0)) / (2 * 0.01)
    assert s == pytest.approx(root) and p[0] == pytest.approx(root) and abs(p[2]) < 1e-9
    # climbing away: no descending crossing -> closest approach to the site on [t_min, t_max]
    p, s = path_touchdown([3.0, 4.0, 10.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], term)
    assert s == pytest.approx(term.t_min) and p[2] == pytest.approx(10.0 + term.t_min)


def cycle(uncertainty, rng, surface=None, x0=(240.0, -30.0, 60.0, -0.8, 0.1, -0.25)):
    plant = DoubleIntegrator(3)
    probes = ProbeDesign.simplex(3, 0.002)
    x0 = np.array(x0)
    W = probes.inputs(np.array([0.001, 0.0, -0.001]))
    Y = collect(plant, x0, W, 2.0)
    model = learn(Y, W, 2.0, probes)
    goodness = Goodness([LandingTerm(SITE, UP, t_max=600.0, t_min=16.0, surface=surface)],
                        horizon=16.0)
    return build_problem(model, MechanicalPredictor([0, 1, 2], [3, 4, 5]), goodness, probes,
                         InputBox.symmetric(0.02, 3), uncertainty), Y


def test_a_vertical_bias_moves_the_touchdown_along_the_arrival_direction(rng):
    delta = 4.0
    problem, Y = cycle(Bias([0.0, 0.0, delta, 0.0, 0.0, 0.0]), rng)
    u = np.array([0.0005, 0.0, 0.0])
    (lo, hi), _ = touchdown_points(problem, 0, u, np.array([[-1.0], [1.0]]))
    # independently: the bias shifts the whole path by ±delta in z (differences cancel in the
    # learned derivative); the path is p + v s + a s²/2 with the last observed state and u
    x, v = Y[-1, :3], Y[-1, 3:]
    a = u  # the double integrator's acceleration is the input
    for shift, got in ((-delta, lo), (delta, hi)):
        c = x[2] + shift
        s = (-v[2] - np.sqrt(v[2] ** 2 - 2 * a[2] * c)) / a[2] if a[2] else -c / v[2]
        expected = x + v * s + 0.5 * a * s * s + np.array([0.0, 0.0, shift])
        np.testing.assert_allclose(got, expected, atol=1e-6)
    # a shallow approach: the touchdown moves far more than delta along the surface
    assert np.linalg.norm(hi - lo) > 4 * delta


def test_the_worst_case_reports_fixed_time_and_per_trajectory_errors(rng):
    problem, _ = cycle(Box([0.0, 0.0, 2.0, 0.0, 0.0, 0.0]), rng)
    result = landing_worst_case(problem, np.array([0.0005, 0.0, 0.0]))
    assert not result.exhaustive
    assert result.error_m >= result.nominal_error_m
    # enumerated vertices: the worst is at least every single vertex's own touchdown error
    Z = np.array([[1.0] * problem.n_uncertain, [-1.0] * problem.n_uncertain])
    pts, _ = touchdown_points(problem, 0, np.array([0.0005, 0.0, 0.0]), Z)
    assert result.error_m >= np.linalg.norm(pts - SITE, axis=1).max() - 1e-9
    nominal, _ = cycle(None, rng)
    exact = landing_worst_case(nominal, np.array([0.0005, 0.0, 0.0]))
    assert exact.exhaustive and exact.error_m == pytest.approx(exact.nominal_error_m)


def brute_force_touchdown(problem, u, Z):
    """Largest touchdown distance over the perturbations ``Z`` (each its own crossing)."""
    pts, _ = touchdown_points(problem, 0, u, Z)
    return float(np.linalg.norm(pts - SITE, axis=1).max())


U_PROBE = np.array([0.0005, 0.0, 0.0])


def test_the_bound_holds_every_dense_perturbation_and_is_tight_for_a_vertical_box(rng):
    problem, _ = cycle(Box([0.0, 0.0, 4.0, 0.0, 0.0, 0.0]), rng)
    assert problem.n_uncertain == 1
    dense = brute_force_touchdown(problem, U_PROBE, np.linspace(-1.0, 1.0, 2001)[:, None])
    bound = touchdown_bound(problem, U_PROBE)
    assert bound is not None and bound.all_cross
    assert bound.lower_m <= dense + 1e-9 <= bound.error_m + 1e-9
    # branch and bound: within its stopping tolerance (+ one grid cell) of the true largest
    assert bound.error_m <= dense + BOUND_TOL_M + BOUND_TOL_REL * dense + 0.05
    assert bound.value == pytest.approx(-bound.error_m**2)


def test_the_bound_holds_a_two_dimensional_box_by_brute_force(rng):
    problem, _ = cycle(Box([3.0, 0.0, 4.0, 0.0, 0.0, 0.0]), rng)
    assert problem.n_uncertain == 2
    g = np.linspace(-1.0, 1.0, 61)
    Z = np.array([[a, b] for a in g for b in g])
    dense = brute_force_touchdown(problem, U_PROBE, Z)
    bound = touchdown_bound(problem, U_PROBE)
    assert bound is not None and dense <= bound.error_m + 1e-9
    assert bound.error_m <= dense + 0.25 + 0.05 * dense


def test_the_bound_over_a_map_surface_holds_the_polyline_crossings(rng):
    # a large sphere whose top is near the site: its mesh is the map of the term
    from robust_myopic.sim.plant import ShapeModel, ellipsoid_mesh

    ball = ellipsoid_mesh((800.0, 800.0, 800.0), subdivisions=4)
    sphere = ShapeModel(ball.vertices - [0.0, 0.0, 800.0], ball.faces)
    problem, _ = cycle(Box([0.0, 0.0, 4.0, 0.0, 0.0, 0.0]), rng, surface=sphere)
    dense = brute_force_touchdown(problem, U_PROBE, np.linspace(-1.0, 1.0, 401)[:, None])
    bound = touchdown_bound(problem, U_PROBE)
    assert bound is not None and bound.lower_m <= dense + 1e-9 <= bound.error_m + 1e-9
    assert bound.error_m <= dense + BOUND_TOL_M + BOUND_TOL_REL * dense + 0.05


def test_paths_that_may_not_cross_are_scored_at_a_closest_approach_bound(rng):
    # within the error of the plane: some consistent current positions are below it
    problem, _ = cycle(Box([0.0, 0.0, 4.0, 0.0, 0.0, 0.0]), rng,
                       x0=(40.0, 0.0, 2.0, -0.1, 0.0, 0.05))
    dense = brute_force_touchdown(problem, U_PROBE, np.linspace(-1.0, 1.0, 2001)[:, None])
    bound = touchdown_bound(problem, U_PROBE)
    assert bound is not None and not bound.all_cross
    assert dense <= bound.error_m + 1e-9


def test_a_nominal_problem_gets_its_own_touchdown_exactly(rng):
    problem, _ = cycle(None, rng)
    bound = touchdown_bound(problem, U_PROBE)
    exact = landing_worst_case(problem, U_PROBE)
    assert bound is not None and bound.error_m == pytest.approx(exact.error_m, abs=1e-12)
    with pytest.raises(InvalidParameterError, match="budget"):
        touchdown_bound(problem, U_PROBE, budget=0)


def test_a_map_without_signed_distance_gives_no_bound(rng):
    class Flat:
        def first_intersection(self, start, end):
            return None, float("nan"), None

    problem, _ = cycle(Box([0.0, 0.0, 4.0, 0.0, 0.0, 0.0]), rng, surface=Flat())
    assert touchdown_bound(problem, U_PROBE) is None


#: The conic formulations whose value is the sum of their per-term certificates; cutting-set's
#: is its joint worst case, which that sum only bounds from below.
PER_TERM = tuple(f for f in formulations_tagged("conic") if f != "cutting-set")


@pytest.mark.parametrize("name", PER_TERM)
def test_the_per_trajectory_certificate_of_a_conic_decision_is_conservative(rng, name):
    problem, _ = cycle(Box([0.0, 0.0, 4.0, 0.0, 0.0, 0.0]), rng)
    decision = make_formulation(name).solve(problem)
    assert decision.feasible
    terms = decision.details["certified_terms"]
    assert sum(terms) == pytest.approx(decision.value, rel=1e-12)
    from robust_myopic.solvers.exact.sampling import SamplingSolver

    exact, _, _ = SamplingSolver().evaluate(problem, decision.u)
    g_td, e_td = touchdown_value(problem, decision.u, float(exact))
    certified, bound = touchdown_certified_value(problem, decision.u, terms)
    dense = brute_force_touchdown(problem, decision.u, np.linspace(-1, 1, 2001)[:, None])
    assert e_td <= dense + 1e-9 <= bound + 1e-9
    assert certified <= g_td + 1e-9
    with pytest.raises(InvalidParameterError, match="certified_terms"):
        touchdown_certified_value(problem, decision.u, [*terms, 0.0])
