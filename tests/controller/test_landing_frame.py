"""The landing term's oblique frame (``LandingTerm(axis=...)``): the error axis and the plane."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import (
    Bias,
    Goodness,
    InputBox,
    MechanicalPredictor,
    ProbeDesign,
    build_problem,
    learn,
)
from robust_myopic.errors import DimensionError, InvalidParameterError
from robust_myopic.goodness import LandingTerm
from robust_myopic.sim.plant import DoubleIntegrator
from robust_myopic.solvers import make_formulation
from robust_myopic.solvers.exact.inner import InnerMinimizer

from ..helpers import collect

SITE = np.array([3.0, -2.0, 1.0])
NORMAL = np.array([-0.363, -0.106, 0.926]) / np.linalg.norm([-0.363, -0.106, 0.926])
Z_AXIS = np.array([0.0, 0.0, 1.0])


def oblique_parts(d, w, n):
    """``d = α w + q`` with ``q ⊥ n``, by a linear solve in the basis (w, e1, e2)."""
    e = np.linalg.svd(np.eye(3) - np.outer(n, n))[0][:, :2]
    coef = np.linalg.solve(np.column_stack([w, e]), d)
    return coef[0], e @ coef[1:]


def test_the_metric_is_the_in_plane_crossing_plus_the_distance_along_the_axis(rng):
    term = LandingTerm(SITE, NORMAL, t_max=100.0, axis=Z_AXIS)
    M = term.metric
    for _ in range(20):
        d = rng.normal(size=3) * 10
        alpha, q = oblique_parts(d, Z_AXIS, NORMAL)
        assert abs(q @ NORMAL) < 1e-12
        assert np.linalg.norm(M @ d) ** 2 == pytest.approx(q @ q + alpha**2, rel=1e-12)
        # a shift along the axis moves only alpha: the in-plane crossing is the same
        np.testing.assert_allclose(M @ (d + 2.5 * Z_AXIS) - M @ d, [0.0, 0.0, 2.5], atol=1e-12)
    # along the normal the frame is Euclidean; without an axis it is the identity
    along = LandingTerm(SITE, NORMAL, t_max=100.0, axis=-3 * NORMAL).metric
    np.testing.assert_allclose(along.T @ along, np.eye(3), atol=1e-12)
    np.testing.assert_array_equal(LandingTerm(SITE, NORMAL, t_max=100.0).metric, np.eye(3))
    # the axis is signed out of the surface
    np.testing.assert_allclose(LandingTerm(SITE, NORMAL, 100.0, axis=-Z_AXIS).axis, Z_AXIS)


def test_bad_axes_are_rejected_with_the_fix():
    with pytest.raises(InvalidParameterError, match="axis must be a non-zero"):
        LandingTerm(SITE, NORMAL, 100.0, axis=[0.0, 0.0, 0.0])
    in_plane = np.cross(NORMAL, Z_AXIS)
    with pytest.raises(InvalidParameterError, match="axis=None"):
        LandingTerm(SITE, NORMAL, 100.0, axis=in_plane)
    with pytest.raises(DimensionError, match="axis must have length 3"):
        LandingTerm(SITE, NORMAL, 100.0, axis=[0.0, 1.0])  # wrong dimension


def problem_pair(delta=6.0):
    """One decision with the Euclidean and with the oblique landing term (bias on z)."""
    plant = DoubleIntegrator(3)
    probes = ProbeDesign.simplex(3, 0.002)
    x0 = np.array([60.0, -20.0, 40.0, -0.4, 0.1, -0.3])
    W = probes.inputs(np.array([0.001, 0.0, -0.001]))
    Y = collect(plant, x0, W, 2.0)
    model = learn(Y, W, 2.0, probes)
    out = []
    for axis in (None, Z_AXIS):
        goodness = Goodness([LandingTerm(SITE, NORMAL, t_max=600.0, t_min=16.0, axis=axis)],
                            horizon=16.0)
        out.append(build_problem(model, MechanicalPredictor([0, 1, 2], [3, 4, 5]), goodness,
                                 probes, InputBox.symmetric(0.02, 3),
                                 Bias([0.0, 0.0, delta, 0.0, 0.0, 0.0])))
    return out


def test_the_problem_carries_the_term_points_in_the_oblique_frame(rng):
    raw, oblique = problem_pair()
    assert raw.metadata["term_times"] == oblique.metadata["term_times"]
    term = oblique.goodness.terms[0]
    U = rng.uniform(-0.015, 0.015, size=(5, 3))
    Z = rng.uniform(-1.0, 1.0, size=(7, oblique.n_uncertain))
    np.testing.assert_allclose(oblique.term_points.points(U, Z),
                               term.frame_points(raw.term_points.points(U, Z)), atol=1e-9)


def test_the_exact_worst_case_is_the_certain_crossing_and_the_axis_distance_plus_delta(rng):
    delta = 6.0
    raw, oblique = problem_pair(delta)
    inner = InnerMinimizer(oblique)
    for u in rng.uniform(-0.015, 0.015, size=(6, 3)):
        c = raw.term_points.center(u[None])[0, 0]
        g = raw.term_points.generators(u[None])[0, 0, :, 0]
        np.testing.assert_allclose(np.abs(g), [0.0, 0.0, delta], atol=1e-9)  # bias on z only
        alpha, q = oblique_parts(c - SITE, Z_AXIS, NORMAL)
        expected = -(q @ q + (abs(alpha) + delta) ** 2)
        result = inner.exact(u)
        assert result.exhaustive
        assert result.value == pytest.approx(expected, rel=1e-9)
    # and the exact solver's decision attains the best such value on the decision box
    decision = make_formulation("sampling").solve(oblique)
    assert decision.value == pytest.approx(inner.exact(decision.u).value, rel=1e-9)
