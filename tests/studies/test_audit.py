"""The audit: the truth against the certified sets, and ``delta_covers_error`` from the set
and the realised errors (not from labels)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from robust_myopic import (
    Bias,
    FirstOrderPredictor,
    Goodness,
    InputBox,
    MyopicController,
    ProbeDesign,
    TargetDistance,
)
from robust_myopic.errors import GuaranteeWarning
from robust_myopic.obstacles import Ball
from robust_myopic.sim.observation import UniformNoise
from robust_myopic.sim.plant import ControlAffineSystem
from robust_myopic.sim.plant.systems import DoubleIntegrator
from robust_myopic.sim.record import load_run
from robust_myopic.sim.simulate import run_closed_loop
from robust_myopic.studies.audit import audit_run, set_distance, set_distances
from robust_myopic.studies.scenarios.example1 import Example1Config, run_example1


def test_set_distance_matches_a_segment_and_a_disc():
    c, e = np.zeros(2), np.array([[2.0], [0.0]])  # the segment [-2, 2] x {0}
    assert set_distance(np.array([3.0, 4.0]), c, e, (1,)) == pytest.approx(np.hypot(1.0, 4.0))
    assert set_distance(np.array([1.0, -3.0]), c, e, (1,)) == pytest.approx(3.0)
    disc = np.eye(2) * 2.0  # a disc of radius 2 (one block of size 2)
    assert set_distance(np.array([3.0, 4.0]), c, disc, (2,)) == pytest.approx(3.0, abs=1e-6)
    assert set_distance(np.array([1.0, 1.0]), c, disc, (2,)) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("blocks", [(1, 1, 1), (2, 1), (3,)])
def test_the_batched_distances_equal_a_brute_force_and_the_exact_solver(blocks):
    """Points inside, near and far outside random zonotopes / ball products in the plane:
    the batch (a pseudo-inverse proof of inside, else the exact solver) against the exact
    solver per point and against the best of 20 000 sampled ``z`` (brute force, an upper bound
    within a few 1e-2 of the distance)."""
    rng = np.random.default_rng(3)
    P, K = 60, sum(blocks)
    centers = rng.normal(size=(P, 2))
    gens = rng.normal(size=(P, 2, K))
    # z drawn in the product of balls, scaled by 0.3 (inside) ... 3 (outside)
    z = rng.normal(size=(P, K))
    for s in [slice(0, blocks[0]), *[slice(sum(blocks[:i]), sum(blocks[:i + 1]))
                                      for i in range(1, len(blocks))]]:
        z[:, s] /= np.linalg.norm(z[:, s], axis=1, keepdims=True)
    scale = np.linspace(0.3, 3.0, P)[:, None]
    points = centers + np.einsum("ndk,nk->nd", gens, z * scale) + 0.2 * rng.normal(size=(P, 2))
    got = set_distances(points, centers, gens, blocks)
    exact = np.array([set_distance(p, c, g, blocks)
                      for p, c, g in zip(points, centers, gens, strict=True)])
    np.testing.assert_allclose(got, exact, atol=1e-6)
    samples = rng.uniform(-1.3, 1.3, size=(20000, K))  # mass on the faces and vertices
    for i, size in enumerate(blocks):
        s = slice(sum(blocks[:i]), sum(blocks[:i]) + size)
        norm = np.linalg.norm(samples[:, s], axis=1, keepdims=True)
        samples[:, s] /= np.maximum(norm, 1.0)
    brute = np.array([np.min(np.linalg.norm(c + samples @ g.T - p, axis=1))
                      for p, c, g in zip(points, centers, gens, strict=True)])
    assert np.all(got <= brute + 1e-9) and np.all(brute - got <= 0.05)
    assert 5 < np.sum(got == 0.0) < P - 5  # both branches were taken


def test_example1_audit_is_inside_with_radius_exactly_zero(tmp_path):
    rec = run_example1(Example1Config(cycles=12), controller="robust", error=1.0, delta=1.0,
                       formulation="box-socp")
    s = rec.summary()
    assert s["truth_inside"] is True and s["audit_cycles"] == 11
    assert s["audit_excursion_max_m"] < 1e-9 and s["audit_continuation_outside"] == 0
    assert all(c.certificate.model_error_bounded and np.all(c.certificate.model_radius == 0)
               for c in rec.cycles)
    assert s["delta_covers_error"] is True
    rec.save(tmp_path, "run")
    back = load_run(tmp_path, "run")
    again = audit_run(back, DoubleIntegrator(2)).summary()
    assert again == audit_run(rec, DoubleIntegrator(2)).summary()
    assert back.summary()["truth_inside"] is True


def test_a_bound_below_the_error_puts_the_truth_outside():
    """Δ = 0.5 against a constant 1.5 m error: the errors leave the set, so does the truth."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GuaranteeWarning)
        rec = run_example1(Example1Config(cycles=8), controller="robust", error=1.5,
                           delta=0.5, formulation="box-socp")
    s = rec.summary()
    assert s["delta_covers_error"] is False and s["audit_errors_outside_cycles"] == 8
    assert s["truth_inside"] is False and s["audit_excursion_max_m"] > 0.5


def unicycle() -> ControlAffineSystem:
    def f(x: np.ndarray) -> np.ndarray:
        return np.zeros(3)

    def G(x: np.ndarray) -> np.ndarray:
        return np.array([[np.cos(x[2]), 0.0], [np.sin(x[2]), 0.0], [0.0, 1.0]])

    return ControlAffineSystem(f, G, 3, 2)


def test_unicycle_with_iid_noise_and_a_bias_set_is_reported_outside():
    """A new user's unicycle: first-order predictor, iid position noise, a Bias set (a Box
    would freeze it). The set does not contain the errors: warned, ``delta_covers_error``
    False, and the audit finds the truth outside the certified sets."""
    goodness = Goodness([TargetDistance([4.0, 0.0])], horizon=1.0,
                        obstacle=Ball([2.0, 0.3], 0.5), margin=0.05)
    ctrl = MyopicController(goodness, InputBox([0.2, -1.0], [1.0, 1.0]),
                            ProbeDesign.simplex(2, 0.1), 0.2, FirstOrderPredictor([0, 1]),
                            formulation="box-socp", uncertainty=Bias([0.05, 0.05, 0.0]))
    with pytest.warns(GuaranteeWarning, match="Bias covers only a constant offset"):
        rec = run_closed_loop(unicycle(), ctrl, [0.0, 0.0, 0.0], 20, position_index=[0, 1],
                              target=[4.0, 0.0], obstacle=Ball([2.0, 0.3], 0.5),
                              observation=UniformNoise([0.05, 0.05, 0.0], seed=1))
    s = rec.summary()
    assert s["delta_covers_error"] is False
    assert not any(c.errors_in_set for c in rec.cycles)
    audit = audit_run(rec, unicycle()).summary()
    assert audit["truth_inside"] is False
    assert audit["audit_cycles_outside"] >= 0.8 * audit["audit_cycles"]
    assert audit["audit_model_error_bounded"] is False
