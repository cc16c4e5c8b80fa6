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
from robust_myopic.studies.audit import audit_run, set_distance
from robust_myopic.studies.scenarios.example1 import Example1Config, run_example1


def test_set_distance_matches_a_segment_and_a_disc():
    c, e = np.zeros(2), np.array([[2.0], [0.0]])  # the segment [-2, 2] x {0}
    assert set_distance(np.array([3.0, 4.0]), c, e, (1,)) == pytest.approx(np.hypot(1.0, 4.0))
    assert set_distance(np.array([1.0, -3.0]), c, e, (1,)) == pytest.approx(3.0)
    disc = np.eye(2) * 2.0  # a disc of radius 2 (one block of size 2)
    assert set_distance(np.array([3.0, 4.0]), c, disc, (2,)) == pytest.approx(3.0, abs=1e-6)
    assert set_distance(np.array([1.0, 1.0]), c, disc, (2,)) == pytest.approx(0.0, abs=1e-6)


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
